import numpy as np
import pytest

from hydrodrive_ros.control.observer import BacklashObserver
from hydrodrive_ros.parameters import WheelParams

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.719)


def test_eq4_by_hand():
    obs = BacklashObserver([WHEEL], 0.1)
    omega = np.array([12.5])
    assert obs.update(np.array([1.0]), np.array([0.0]), omega)[0] == 0.0  # sgn r changed 0 -> +: t0 = t
    step = 0.162 * 1.0 * 12.5 * 0.1 / 0.719
    assert obs.update(np.array([1.0]), np.array([1.0]), omega)[0] == pytest.approx(step)
    assert obs.update(np.array([2.0]), np.array([-1.0]), omega)[0] == pytest.approx(2 * step)  # |u|


def test_reset_on_setpoint_sign_change_only():
    obs = BacklashObserver([WHEEL], 0.1)
    omega = np.array([12.5])
    for _ in range(10):
        beta = obs.update(np.array([1.0]), np.array([0.5]), omega)[0]
    assert beta > 1.0
    assert obs.update(np.array([-1.0]), np.array([0.5]), omega)[0] == 0.0
    assert obs.update(np.array([0.0]), np.array([0.5]), omega)[0] == 0.0  # sgn 0 differs too


def test_zero_backlash_closes_on_motion():
    obs = BacklashObserver([WheelParams(K=0.16, a=0.7, backlash=0.0)], 0.1)
    obs.update(np.array([1.0]), np.array([0.0]), np.array([10.0]))
    assert obs.update(np.array([1.0]), np.array([0.2]), np.array([10.0]))[0] == np.inf
