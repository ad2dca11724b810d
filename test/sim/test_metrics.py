import numpy as np
import pytest

from hydrodrive_ros.sim import metrics


def test_iae_sign_changes_mode_switches():
    assert metrics.iae(np.ones((10, 1)), np.zeros((10, 1)), 0.1)[0] == pytest.approx(1.0)
    assert metrics.sign_changes(np.array([0.1, 0.0, 0.2, -0.1, 0.0, -0.3, 0.4]))[0] == 2
    assert metrics.mode_switches(np.array([[0], [0], [1], [1], [0]]))[0] == 2


def test_limit_cycle_detector():
    t = np.arange(0, 40, 0.1)
    r = np.full_like(t, 1.5)
    oscillating = 1.5 + 0.4 * np.sin(2.0 * t)
    settled = 1.5 + 0.5 * np.exp(-t) + 0.02 * np.random.default_rng(0).normal(size=t.size)
    found = metrics.limit_cycle(np.c_[r, r], np.c_[oscillating, settled], 0.1)
    assert found.tolist() == [True, False]


def test_decaying_transient_and_zero_holds():
    t = np.arange(0, 40, 0.1)
    decaying = 1.0 + 0.6 * np.exp(-t / 5) * np.sin(2.0 * t)
    r = np.ones_like(t)
    assert not metrics.limit_cycle(r, decaying, 0.1, settle_s=0.0)[0]
    around_zero = 0.3 * np.sin(2.0 * t)
    assert not metrics.limit_cycle(0 * r, around_zero, 0.1)[0]
    assert metrics.limit_cycle(0 * r, around_zero, 0.1, include_zero=True)[0]


def test_step_overshoot_by_hand():
    r = np.array([0.0, 1.0, 1.0, 1.0, 1.0, 0.3, 0.3, 0.3, -1.0, -1.0, -1.0, 0.0, 0.0])
    v = np.array([0.0, 0.4, 1.3, 1.1, 1.0, 0.8, 0.2, 0.3, 0.0, -1.6, -1.0, -0.3, 0.2])
    # 0 -> 1: 30 %; 1 -> 0.3 (a step down of 0.7): 0.1 / 0.7; 0.3 -> -1: 0.6 / 1.3 = 46 %; -> 0: not counted
    assert metrics.step_overshoot(r, v)[0] == pytest.approx(0.6 / 1.3)
    assert metrics.step_overshoot(r[:8], v[:8])[0] == pytest.approx(0.3)
    small = np.array([0.0, 0.4, 0.4, 0.4])  # below 0.5 m/s: not a step
    assert metrics.step_overshoot(small, np.array([0.0, 0.9, 0.9, 0.4]))[0] == 0.0


def test_acceleration_limited_step_counts_to_its_final_value():
    r = np.array([2.0, 2.0, 1.0, 0.0, -0.5, -0.5, -0.5, -0.5])  # 2 -> -0.5 at 10 m/s^2, last sample 0.5
    v = np.array([2.0, 2.0, 1.5, 0.5, -0.3, -1.0, -0.6, -0.5])
    assert metrics.step_overshoot(r, v)[0] == pytest.approx(0.5 / 2.5)
    ramp = np.r_[np.zeros(3), 0.6, 1.2, np.linspace(1.22, 2.0, 40)]  # a step, then a slow ramp: not merged on
    # the step takes the first ramp sample as its (possibly partial) last one, and no more
    assert metrics.step_overshoot(ramp, np.r_[ramp[:5], ramp[5:] + 0.1])[0] == pytest.approx(0.1 / 1.22)
