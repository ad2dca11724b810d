import numpy as np
import pytest

from hydrodrive_ros.parameters import ParameterError
from hydrodrive_ros.sim import profiles
from hydrodrive_ros.sim.setpoint_schedule import SetpointSchedule

NAMES = ("wheel_1", "wheel_2", "wheel_3", "wheel_4")


def test_schedule_is_the_profile_for_every_wheel():
    schedule = SetpointSchedule.from_profile("paper_ramp_step", 0.1, NAMES)
    profile = profiles.load("paper_ramp_step", 0.1)
    assert schedule.values.shape == (len(profile), 4)
    assert schedule.duration_s == pytest.approx(130.0)
    for j in range(4):
        np.testing.assert_array_equal(schedule.values[:, j], profile)


def test_zero_order_hold_and_clipping():
    schedule = SetpointSchedule(values=np.array([[0.0], [1.0], [2.0]]), dt=0.1, names=("w",))
    assert schedule.at(0.0)[0] == 0.0
    assert schedule.at(0.0999)[0] == 0.0
    assert schedule.at(0.1 - 1e-9)[0] == 1.0  # float jitter of a sim clock at the sample instant
    assert schedule.at(0.15)[0] == 1.0
    assert schedule.at(-1.0)[0] == 0.0
    assert schedule.at(7.0)[0] == 2.0
    np.testing.assert_array_equal(schedule.at(np.array([0.05, 0.25])).ravel(), [0.0, 2.0])
    assert not schedule.finished(0.19) and schedule.finished(0.2)


def test_duration_cuts_the_profile():
    schedule = SetpointSchedule.from_profile("paper_ramp_step", 0.1, NAMES, duration_s=20.0)
    assert schedule.duration_s == pytest.approx(20.0)
    assert len(schedule.values) == 201
    with pytest.raises(ParameterError, match="duration"):
        SetpointSchedule.from_profile("paper_ramp_step", 0.1, NAMES, duration_s=0.0)
