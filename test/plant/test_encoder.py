import numpy as np
import pytest

from hydrodrive_ros.parameters import EncoderParams
from hydrodrive_ros.plant.encoder import Encoder, noisy_travel, speed_from_pulses


def test_eq3_by_hand():
    assert noisy_travel(np.array(0.01), 0.039, np.array(1.0)) == pytest.approx(0.01039)
    assert noisy_travel(np.array(0.01), 0.039, np.array(-1.0)) == pytest.approx(0.00961)
    assert noisy_travel(np.array(0.01), 0.039, np.array(-30.0)) == 0.0  # never counts backwards


def test_pulse_count_and_speed():
    enc = Encoder(EncoderParams(), 1)
    # 0.01 m = 5.32 pulses of 1.88 mm -> 5 pulses, the fraction carries over
    assert enc.step(np.array([0.01]), 0.0, np.zeros(1))[0] == 5
    assert enc.step(np.array([0.01]), 0.0, np.zeros(1))[0] == 10
    assert speed_from_pulses(5, 0.1, EncoderParams()) == pytest.approx(5 * 0.00188 / 0.1)


def test_run_matches_step():
    rng = np.random.default_rng(3)
    travel, w = rng.uniform(0, 0.02, size=(30, 2)), rng.normal(size=(30, 2))
    a, b = Encoder(EncoderParams(), 2), Encoder(EncoderParams(), 2)
    stepped = np.array([a.step(travel[k], 0.039, w[k]) for k in range(30)])
    np.testing.assert_array_equal(b.run(travel, 0.039, w), stepped)
