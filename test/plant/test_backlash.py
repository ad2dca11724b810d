import numpy as np
import pytest

from hydrodrive_ros.plant.backlash import play, play_step


def test_play_by_hand():
    # backlash 0.7: the sensor stays put while the wheel is within +-0.35 m of it
    positions = np.array([0.2, 0.5, 0.3, -0.3])
    np.testing.assert_allclose(play(positions, 0.7, 0.0), [0.0, 0.15, 0.15, 0.05])


def test_gap_closes_after_backlash_travel_after_reversal():
    up = np.linspace(0.0, 1.0, 101)
    down = np.linspace(1.0, -1.0, 201)[1:]
    sensor = play(np.concatenate([up, down]), 0.7, 0.0)
    at_top = sensor[100]
    assert at_top == pytest.approx(0.65)
    moved = np.flatnonzero(np.abs(sensor[101:] - at_top) > 1e-12)
    travelled = 1.0 - down[moved[0]]
    assert travelled == pytest.approx(0.71, abs=0.011)  # first sample past the 0.7 m gap


def test_partial_gap_then_back_does_not_move_sensor():
    path = np.concatenate([np.linspace(0, 1, 11), np.linspace(1, 0.7, 4)[1:], np.linspace(0.7, 1.0, 4)[1:]])
    sensor = play(path, 0.7, 0.0)
    assert np.ptp(sensor[10:]) == pytest.approx(0.0)


def test_oscillation_smaller_than_gap_is_invisible():
    t = np.linspace(0, 10, 500)
    sensor = play(0.3 * np.sin(t), 0.7, 0.0)
    assert np.ptp(sensor) == pytest.approx(0.0)


def test_zero_backlash_is_identity_and_vectorised():
    p = np.random.default_rng(0).normal(size=(20, 3)).cumsum(axis=0)
    np.testing.assert_allclose(play(p, np.zeros(3), np.zeros(3)), p)
    assert play_step(np.array([0.0, 1.0]), np.array([1.0, 1.0]), np.array([0.5, 0.5])).tolist() == [0.75, 1.0]
