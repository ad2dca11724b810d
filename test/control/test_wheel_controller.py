import numpy as np
import pytest

from hydrodrive_ros.control.switching import Mode
from hydrodrive_ros.control.wheel_controller import WheelSpeedController
from hydrodrive_ros.parameters import ControlParams, WheelParams

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.719)
OMEGA = 745 / 60


def run(ctrl, r_values, y=1.0):
    return [ctrl.step(r, y, OMEGA) for r in r_values]


def test_soft_after_sign_change_then_stiff_once_beta_exceeds_one():
    ctrl = WheelSpeedController([WHEEL], ControlParams(), 0.1)
    ticks = run(ctrl, [1.0] * 20)
    modes = [int(t.mode[0]) for t in ticks]
    betas = [float(t.beta[0]) for t in ticks]
    first_stiff = modes.index(Mode.STIFF_FORWARD)
    assert all(m == Mode.SOFT for m in modes[:first_stiff])
    assert betas[first_stiff] > 1.0 >= betas[first_stiff - 1]
    back = ctrl.step(-1.0, 1.0, OMEGA)
    assert back.mode[0] == Mode.SOFT and back.beta[0] == 0.0


def test_stiff_modes_never_cross_zero():
    rng = np.random.default_rng(0)
    ctrl = WheelSpeedController([WHEEL] * 50, ControlParams(), 0.1)
    r = np.where(rng.random(50) < 0.5, -1.5, 1.5)
    for _ in range(300):
        tick = ctrl.step(r, rng.uniform(0, 4, 50), OMEGA)  # wild measurements
        fwd, rev = tick.mode == Mode.STIFF_FORWARD, tick.mode == Mode.STIFF_REVERSE
        assert np.all(tick.u[fwd] >= 0.005) and np.all(tick.u[rev] <= -0.005)
    assert np.any(fwd) and np.any(rev)


def test_zero_setpoint_is_neutral():
    ctrl = WheelSpeedController([WHEEL], ControlParams(), 0.1)
    run(ctrl, [1.0] * 5)
    held = ctrl.law.integral.copy()
    tick = ctrl.step(0.0, 0.5, OMEGA)
    assert tick.u[0] == 0.0 and ctrl.law.integral[0] == held[0]


def test_signed_estimate_uses_eq2():
    ctrl = WheelSpeedController([WHEEL], ControlParams(), 0.1)
    run(ctrl, [-1.0] * 3)
    assert ctrl.step(-1.0, 0.8, OMEGA).speed[0] == pytest.approx(-0.8)


def test_single_mode_variants_use_full_range_and_their_gain():
    for variant, gain in (("stiff", 0.16), ("soft", 0.04)):
        ctrl = WheelSpeedController([WHEEL], ControlParams(), 0.1, variant)
        a = ctrl.step(1.0, 0.0, OMEGA).u[0]
        b = ctrl.step(1.0, 0.0, OMEGA).u[0]
        assert b - a == pytest.approx(gain * 1.0)  # one integrator step of k_i e at omega_ref


def test_reset_mask_restarts_in_soft():
    ctrl = WheelSpeedController([WHEEL, WHEEL], ControlParams(), 0.1)
    for _ in range(20):
        tick = ctrl.step(np.array([1.0, 1.0]), np.ones(2), OMEGA)
    assert tick.mode.tolist() == [Mode.STIFF_FORWARD] * 2
    ctrl.reset(np.array([True, False]))
    tick = ctrl.step(np.array([1.0, 1.0]), np.ones(2), OMEGA)
    assert tick.mode.tolist() == [Mode.SOFT, Mode.STIFF_FORWARD]


def test_unknown_variant():
    with pytest.raises(ValueError, match="variant"):
        WheelSpeedController([WHEEL], ControlParams(), 0.1, "fuzzy")


def test_set_control_applies_next_step_and_keeps_state():
    ctrl = WheelSpeedController([WHEEL], ControlParams(), 0.1, "soft")
    ctrl.step(1.0, 0.0, OMEGA)
    held = ctrl.law.integral.copy()
    ctrl.set_control(ControlParams(k_i_soft=0.2, schedule_rpm=2 * 745))
    assert ctrl.law.integral[0] == held[0]
    a = ctrl.step(1.0, 0.0, OMEGA).u[0]
    b = ctrl.step(1.0, 0.0, OMEGA).u[0]
    assert b - a == pytest.approx(2 * 0.2)  # new gain, feedback scaled by the new schedule_rpm / rpm
