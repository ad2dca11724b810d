import numpy as np
import pytest

from hydrodrive_ros.control.gain_correction import GainCorrection
from hydrodrive_ros.parameters import GapAwareParams

PARAMS = GapAwareParams()


def test_converges_slowly_to_the_steady_ratio():
    gain = GainCorrection(1, PARAMS)
    rng = np.random.default_rng(0)
    history = []
    for _ in range(400):  # 40 s of steady driving at 1.5 m/s on a plant 20 % stiffer, eq. 3 noise
        model = np.array([1.5])
        measured = 1.2 * model * (1.0 + 0.039 * rng.standard_normal())
        history.append(gain.update(measured, model, np.array([True]))[0])
    assert history[9] < 1.05  # not faster than its time constant (5 s)
    assert history[-1] == pytest.approx(1.2, abs=0.02)


def test_only_usable_fast_samples_count_and_bounds_hold():
    gain = GainCorrection(3, PARAMS)
    for _ in range(500):
        gain.update(np.array([5.0, 5.0, np.nan]), np.array([1.0, 0.1, 1.0]), np.array([True, True, True]))
        gain.update(np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0]), np.array([False, False, False]))
    assert gain.value == pytest.approx([1.5, 1.0, 1.0], abs=1e-3)  # bound; below gain_min_speed; NaN ignored
    assert gain.value.max() <= 1.5
    gain.reset()
    assert gain.value.tolist() == [1.0, 1.0, 1.0]


def test_steady_means_small_relative_change():
    gain = GainCorrection(2, PARAMS)
    assert gain.steady(np.array([1.0, 1.0]), np.array([1.01, 1.5])).tolist() == [True, False]
