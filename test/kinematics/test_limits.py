"""Unreachable setpoints are scaled down as a whole: speed limit (same path, slower) and turn-radius
limit (tightest reachable turn), never clipped wheel by wheel."""

import math

import numpy as np
import pytest

from hydrodrive_ros.kinematics.layouts import Ackermann, Articulated, FourWheelSteering, Twist
from hydrodrive_ros.kinematics.limits import reachable
from hydrodrive_ros.parameters import KinematicsParams

GEOMETRY = KinematicsParams(wheelbase_m=2.8, track_front_m=2.0, track_rear_m=2.0, max_steering_angle_rad=0.6,
                            max_joint_angle_rad=0.7, front_length_m=1.4, rear_length_m=1.4)


def test_within_limits_unchanged():
    layout = FourWheelSteering(GEOMETRY)
    result = reachable(layout, Twist(1.0, 0.0, 0.2), 3.5)
    assert (result.turn_scale, result.speed_scale, result.limited) == (1.0, 1.0, "")
    assert result.command.speeds == pytest.approx(layout.forward(Twist(1.0, 0.0, 0.2)).speeds)


def test_speed_limit_scales_every_wheel_by_the_same_factor():
    layout = FourWheelSteering(GEOMETRY)
    wanted = layout.forward(Twist(4.0, 0.0, 0.5))  # outer wheels above 3.5 m/s
    result = reachable(layout, Twist(4.0, 0.0, 0.5), 3.5)
    assert np.max(np.abs(result.command.speeds)) == pytest.approx(3.5)
    factor = 3.5 / np.max(np.abs(wanted.speeds))
    assert result.speed_scale == pytest.approx(factor) and result.limited == "speed"
    assert result.command.speeds == pytest.approx(wanted.speeds * factor)  # ratios kept: consistent wheels
    assert result.command.steering == pytest.approx(wanted.steering)  # same path
    assert result.command.twist.as_array() == pytest.approx(np.array([4.0, 0.0, 0.5]) * factor)
    # A per-wheel clip would have left the inner wheels at full speed: that is not what happens.
    assert not np.allclose(result.command.speeds, np.clip(wanted.speeds, -3.5, 3.5))


def test_speed_limit_reversing():
    result = reachable(FourWheelSteering(GEOMETRY), Twist(-5.0, 0.0, 0.0), 3.5)
    assert result.command.speeds == pytest.approx([-3.5] * 4)


def test_ackermann_turn_radius_limit_gives_the_tightest_reachable_turn():
    # Inner front wheel at most 0.6 rad: R_min = t/2 + L / tan(0.6) about the rear axle centre.
    r_min = 1.0 + 2.8 / math.tan(0.6)
    result = reachable(Ackermann(GEOMETRY), Twist(1.0, 0.0, 1.0 / 2.0), 3.5)  # asks for R = 2 m
    assert result.command.twist.vx == pytest.approx(1.0)
    assert 1.0 / result.command.twist.wz == pytest.approx(r_min, rel=1e-6)
    assert np.max(np.abs(result.command.steering)) == pytest.approx(0.6, abs=1e-6)
    assert result.limited == "turn radius"


def test_ackermann_cannot_turn_on_the_spot():
    result = reachable(Ackermann(GEOMETRY), Twist(0.0, 0.0, 0.5), 3.5)
    assert result.turn_scale == 0.0 and result.command.speeds == pytest.approx([0.0] * 4)


def test_articulated_joint_limit():
    # gamma = 2 atan(k L) for equal frames: gamma_max 0.7 rad -> k_max = tan(0.35) / 1.4.
    result = reachable(Articulated(GEOMETRY), Twist(1.0, 0.0, 0.5), 3.5)
    assert result.command.twist.wz / result.command.twist.vx == pytest.approx(math.tan(0.35) / 1.4, rel=1e-6)
    assert result.command.steering == pytest.approx([0.7], abs=1e-6)


def test_4ws_steering_limit_scales_the_turn_not_one_wheel():
    # Pure rotation needs 54 deg wheels; the limit is 0.6 rad: with vx 0 no lambda > 0 helps -> stand still.
    assert reachable(FourWheelSteering(GEOMETRY), Twist(0.0, 0.0, 1.0), 3.5).command.speeds == pytest.approx([0] * 4)
    # A tight turn at speed: wz reduced until the inner front wheel is at 0.6 rad; the set stays rigid.
    layout = FourWheelSteering(GEOMETRY)
    result = reachable(layout, Twist(1.0, 0.0, 0.8), 3.5)
    assert 0.0 < result.turn_scale < 1.0
    assert np.max(np.abs(result.command.steering)) == pytest.approx(0.6, abs=1e-6)
    back = layout.inverse(result.command.speeds, result.command.steering)
    assert back.as_array() == pytest.approx(result.command.twist.as_array())


def test_both_limits_together():
    result = reachable(Ackermann(GEOMETRY), Twist(6.0, 0.0, 3.0), 3.5)
    assert result.limited == "turn radius and speed"
    assert np.max(np.abs(result.command.speeds)) == pytest.approx(3.5)
    assert np.max(np.abs(result.command.steering)) <= 0.6 + 1e-6
