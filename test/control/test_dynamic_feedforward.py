import numpy as np
import pytest

from hydrodrive_ros.control.dynamic_feedforward import DynamicFeedforward, follow_pole, ramp_lead
from hydrodrive_ros.parameters import GapAwareParams, WheelParams

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.7)
OMEGA = np.array([1500 / 60])
ONE, LO, HI = np.ones(1), np.array([0.005]), np.array([1.0])


def run(ff, setpoints, lo=LO, hi=HI):
    out = []
    for r in setpoints:
        u = ff.command(np.array([r]), OMEGA, ONE, lo, hi, np.array([r != 0.0]))
        out.append((u[0], ff.model.speed[0], ff.expected[0], ff.slope[0]))
    return out


def test_ramp_slope_is_known_and_leads_the_model():
    ff = DynamicFeedforward([WHEEL], GapAwareParams(), 0.1)
    r = 0.02 * np.arange(1, 60)  # 0.2 m/s^2
    out = run(ff, r)
    assert out[0][3] == 0.0 and out[-1][3] == pytest.approx(0.2)
    assert out[-1][1] == pytest.approx(r[-1] + 1.5 * 0.2 * 0.1, abs=1e-6)  # at t + dt: r(t + 1.5 dt)
    assert out[-1][2] == pytest.approx(r[-1] + 0.2 * 0.1, abs=2e-3)  # its mean over the next sample: r[k+1]
    assert ramp_lead(follow_pole(0.0, 0.1), 0.1) == pytest.approx(0.15)  # deadbeat: 1.5 dt


def test_steps_are_not_extrapolated_and_steep_changes_are_steps():
    ff = DynamicFeedforward([WHEEL], GapAwareParams(), 0.1)
    out = run(ff, [1.0] * 20 + [1.5, 2.0, 2.5] + [2.5] * 20)  # 5 m/s^2 > ramp_slope_max
    assert all(o[3] == 0.0 for o in out)
    assert out[-1][1] == pytest.approx(2.5, abs=1e-6)  # no overshoot of the model


def test_deadbeat_inversion_reaches_a_step_in_one_sample():
    ff = DynamicFeedforward([WHEEL], GapAwareParams(ff_time_constant=0.0), 0.1)
    out = run(ff, [1.0, 1.0, 1.0])
    assert out[0][0] == pytest.approx(1.0 / ((1 - 0.724) * 0.162 * 25.0))
    assert out[0][1] == pytest.approx(1.0) and out[1][0] == pytest.approx(1.0 / (0.162 * 25.0))


def test_limits_hold_and_saturation_is_remembered():
    ff = DynamicFeedforward([WHEEL], GapAwareParams(ff_time_constant=0.0), 0.1)
    out = run(ff, [2.0] * 10 + [0.5] * 10)  # down-step: the inversion wants u < 0, eq. 5 keeps eps
    assert all(LO[0] <= o[0] <= HI[0] for o in out)
    assert out[10][0] == pytest.approx(LO[0])
    assert out[10][1] > 0.5  # the model knows it could not follow
    up = DynamicFeedforward([WHEEL], GapAwareParams(), 0.1)
    first = run(up, [4.0])[0]
    assert first[0] == 1.0 and first[1] < 4.0
