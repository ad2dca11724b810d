import numpy as np
import pytest

from hydrodrive_ros.plant.drive import DelayLine, FirstOrderLag, pole_at


def test_eq1_by_hand():
    # K = 0.162, a = 0.724, x = omega * u = 12.5: v1 = 0.162 * 0.276 * 12.5, v2 = a v1 + the same
    lag = FirstOrderLag(0.162, 0.724, 1)
    v1 = lag.step(np.array([12.5]))[0]
    v2 = lag.step(np.array([12.5]))[0]
    assert v1 == pytest.approx(0.55890)
    assert v2 == pytest.approx(0.724 * 0.55890 + 0.55890)


def test_run_matches_step_per_channel_poles():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(50, 3))
    stepped = FirstOrderLag([0.16, 0.17, 0.2], [0.7, 0.77, 0.7], 3)
    batch = FirstOrderLag([0.16, 0.17, 0.2], [0.7, 0.77, 0.7], 3)
    expected = np.array([stepped.step(row) for row in x])
    np.testing.assert_allclose(np.concatenate([batch.run(x[:20]), batch.run(x[20:])]), expected, rtol=1e-12)


def test_dc_gain_is_K():
    lag = FirstOrderLag(0.162, 0.724, 1)
    assert lag.run(np.ones((400, 1)))[-1, 0] == pytest.approx(0.162)


def test_pole_keeps_time_constant():
    assert pole_at(0.724, 0.01, 0.1) ** 10 == pytest.approx(0.724)


def test_delay_line_per_channel_and_continuation():
    line = DelayLine([0, 2], 2)
    x = np.arange(10, dtype=float).reshape(5, 2)
    first = line.run(x[:3])
    np.testing.assert_array_equal(first[:, 0], x[:3, 0])
    np.testing.assert_array_equal(first[:, 1], [0, 0, 1])
    np.testing.assert_array_equal(line.step(x[3]), [6, 3])
    np.testing.assert_array_equal(line.run(x[4:]), [[8, 5]])
