"""Closed loop (core simulation) while the engine speed swings between 750 and 2050 rpm: the gain
schedule (feedforward r / (K omega) and feedback scaled by schedule_rpm / rpm, both on the current
engine speed) and the observer's use of the engine speed *held* with the previous command (eq. 4:
the wheel travelled K |u(k-1)| omega(k-1) dt since the last tick) are exercised here.

Held-out case: the engine profile, setpoints and seeds are this test's own, not the paper's.
"""

import numpy as np
import pytest

from hydrodrive_ros.control.switching import Mode
from hydrodrive_ros.sim.closed_loop import simulate_closed_loop

DT = 0.1
STEPS = 600  # 60 s
SETPOINT = np.r_[np.full(150, 1.0), np.full(150, -1.0), np.full(150, 0.6), np.full(150, -0.8)]  # m/s


def engine_rev_s(steps: int = STEPS) -> np.ndarray:
    """750..2050 rpm, period 1.7 s: up to 30 % change from one tick to the next."""
    t = np.arange(steps) * DT
    return (1400.0 + 650.0 * np.sin(2 * np.pi * t / 1.7)) / 60.0


@pytest.fixture(scope="module")
def run(system):
    return simulate_closed_loop(SETPOINT, engine_rev_s(), system.wheel_list, system.control, seed=11)


def observer_beta(result, wheels) -> np.ndarray:
    """eq. 4 recomputed from the recorded commands: travel since the last setpoint sign change,
    each tick adding K |u(k-1)| omega(k-1) dt (command and engine speed held over the interval)."""
    omega = engine_rev_s()
    K = np.array([w.K for w in wheels])
    alpha = np.array([w.backlash for w in wheels])
    travel = np.zeros(len(wheels))
    beta = np.zeros_like(result.u)
    sign = np.sign(result.r)
    for k in range(len(result.u)):
        changed = sign[k] != (sign[k - 1] if k else np.zeros(len(wheels)))
        step = K * np.abs(result.u[k - 1]) * omega[k - 1] * DT if k else 0.0
        travel = np.where(changed, 0.0, travel + step)
        beta[k] = travel / alpha
    return beta


def test_observer_integrates_the_held_engine_speed(run, system):
    expected = observer_beta(run, system.wheel_list)
    np.testing.assert_allclose(run.beta, expected, rtol=1e-12, atol=1e-12)


def test_stiff_mode_of_the_new_direction_once_the_model_says_the_gap_is_closed(run, system):
    expected = observer_beta(run, system.wheel_list)
    for start, stop in ((150, 300), (300, 450), (450, 600)):
        want = Mode.STIFF_FORWARD if SETPOINT[start] > 0 else Mode.STIFF_REVERSE
        for j in range(run.u.shape[1]):
            first = start + int(np.argmax(expected[start:stop, j] > 1.0))
            assert expected[first, j] > 1.0, f"wheel {j}: the gap never closed after t = {start * DT} s"
            modes = run.mode[start:stop, j]
            assert np.all(modes[: first - start] == Mode.SOFT) and modes[first - start] == want


def test_gain_schedule_keeps_the_flow_steady_while_the_engine_swings(run, system):
    K = np.array([w.K for w in system.wheel_list])
    omega = engine_rev_s()
    flow = K * run.u * omega[:, None]  # m/s the static model says the pump delivers
    for start, stop in ((100, 150), (250, 300), (400, 450), (550, 600)):  # the last 5 s of each setpoint
        r = SETPOINT[start]
        v = run.v[start:stop].mean(axis=0)
        assert np.all(np.abs(v - r) < 0.05 * abs(r) + 0.01), f"t {start * DT}-{stop * DT} s: mean speed {v}, r {r}"
        # u swings against omega (u = r / (K omega) + ...), so the flow is steady
        assert np.all(flow[start:stop].std(axis=0) < 0.12 * abs(r)), flow[start:stop].std(axis=0)
        assert np.all(run.u[start:stop].std(axis=0) > 0.2 * np.abs(run.u[start:stop].mean(axis=0)))
