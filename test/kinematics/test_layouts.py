"""Kinematics of each layout by hand: straight, pure rotation where possible, a turn of known radius,
and the least-squares inverse of the forward map."""

import math
from dataclasses import replace

import numpy as np
import pytest

from hydrodrive_ros.kinematics.layouts import Ackermann, Articulated, FourWheelSteering, Twist, make_layout
from hydrodrive_ros.parameters import KinematicsParams, ParameterError

GEOMETRY = KinematicsParams(wheelbase_m=2.8, track_front_m=2.0, track_rear_m=2.0, front_length_m=1.4,
                            rear_length_m=1.4)


def close(twist: Twist, expected: tuple[float, float, float]) -> bool:
    return np.allclose(twist.as_array(), expected, atol=1e-9)


# --- four-wheel steering (wheels at (+-1.4, +-1.0) m) -------------------------------------------

def test_4ws_straight_all_wheels_equal_and_straight():
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(2.0, 0.0, 0.0))
    assert cmd.speeds == pytest.approx([2.0] * 4)
    assert cmd.steering == pytest.approx([0.0] * 4)


def test_4ws_reversing_is_negative_speed_with_straight_wheels():
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(-1.5, 0.0, 0.0))
    assert cmd.speeds == pytest.approx([-1.5] * 4)
    assert cmd.steering == pytest.approx([0.0] * 4)


def test_4ws_pure_rotation_by_hand():
    # wz = 1 rad/s: FL at (1.4, 1.0) moves at (-1.0, 1.4): rearwards -> wheel at atan(1.4/1) - 180 deg, backwards.
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(0.0, 0.0, 1.0))
    radius = math.hypot(1.4, 1.0)
    assert cmd.speeds == pytest.approx([-radius, radius, -radius, radius])
    tilt = math.atan2(1.4, 1.0)  # 54.46 deg
    assert cmd.steering == pytest.approx([-tilt, tilt, tilt, -tilt])


def test_4ws_turn_of_known_radius():
    # R = 5 m about the centre (vx 1 m/s, wz 0.2 rad/s): each wheel runs at wz * distance to (0, 5).
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(1.0, 0.0, 0.2))
    inner, outer = 0.2 * math.hypot(1.4, 4.0), 0.2 * math.hypot(1.4, 6.0)
    assert cmd.speeds == pytest.approx([inner, outer, inner, outer])
    assert cmd.steering == pytest.approx([math.atan2(1.4, 4.0), math.atan2(1.4, 6.0),
                                          -math.atan2(1.4, 4.0), -math.atan2(1.4, 6.0)])


def test_4ws_crab_all_wheels_parallel():
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(1.0, 0.5, 0.0))
    assert cmd.speeds == pytest.approx([math.hypot(1.0, 0.5)] * 4)
    assert cmd.steering == pytest.approx([math.atan2(0.5, 1.0)] * 4)


def test_4ws_standing_wheel_keeps_its_angle():
    previous = np.array([0.1, 0.2, 0.3, 0.4])
    cmd = FourWheelSteering(GEOMETRY).forward(Twist(), previous)
    assert cmd.steering == pytest.approx(previous) and cmd.speeds == pytest.approx([0.0] * 4)


# --- Ackermann (base_link at the rear axle centre, wheelbase 2.8 m, track 2.0 m) -------------------

def test_ackermann_straight():
    cmd = Ackermann(GEOMETRY).forward(Twist(1.5, 0.0, 0.0))
    assert cmd.speeds == pytest.approx([1.5] * 4) and cmd.steering == pytest.approx([0.0, 0.0])


def test_ackermann_turn_of_known_radius():
    # R = 5 m: inner front angle atan(L / (R - t/2)), outer atan(L / (R + t/2)); rear wheels wz (R -+ t/2).
    cmd = Ackermann(GEOMETRY).forward(Twist(1.0, 0.0, 0.2))
    assert cmd.steering == pytest.approx([math.atan(2.8 / 4.0), math.atan(2.8 / 6.0)])
    assert cmd.speeds == pytest.approx([0.2 * math.hypot(2.8, 4.0), 0.2 * math.hypot(2.8, 6.0), 0.8, 1.2])


def test_ackermann_drops_lateral_velocity():
    cmd = Ackermann(GEOMETRY).forward(Twist(1.0, 0.7, 0.0))
    assert cmd.twist == Twist(1.0, 0.0, 0.0)
    assert cmd.speeds == pytest.approx([1.0] * 4)


# --- articulated (joint 1.4 m behind the front axle, 1.4 m before the rear axle) -----------------

def test_articulated_straight():
    layout = Articulated(GEOMETRY)
    cmd = layout.forward(Twist(2.0, 0.0, 0.0))
    assert cmd.steering == pytest.approx([0.0]) and cmd.speeds == pytest.approx([2.0] * 4)
    assert layout.rigid(cmd.steering).positions[2:] == pytest.approx(np.array([[-2.8, 1.0], [-2.8, -1.0]]))


def test_articulated_turn_of_known_radius_equal_frames():
    # Equal frame lengths: gamma = 2 atan(L / R) and both axles run on the same radius.
    cmd = Articulated(GEOMETRY).forward(Twist(1.0, 0.0, 0.2))
    assert cmd.steering == pytest.approx([2.0 * math.atan(1.4 / 5.0)])
    assert cmd.speeds == pytest.approx([0.8, 1.2, 0.8, 1.2])


def test_articulated_joint_angle_unequal_frames_satisfies_radius_equation():
    layout = Articulated(KinematicsParams(front_length_m=1.0, rear_length_m=2.0))
    gamma = layout.joint_angle(1 / 6.0)
    assert (1.0 * math.cos(gamma) + 2.0) / math.sin(gamma) == pytest.approx(6.0)


def test_articulated_reversing_mirrors_forward():
    layout = Articulated(GEOMETRY)
    ahead, back = layout.forward(Twist(1.0, 0.0, 0.2)), layout.forward(Twist(-1.0, 0.0, -0.2))
    assert back.steering == pytest.approx(ahead.steering)
    assert back.speeds == pytest.approx(-ahead.speeds)


# --- inverse of forward, every layout ------------------------------------------------------------

@pytest.mark.parametrize("name", ["four_wheel_steering", "ackermann", "articulated"])
def test_inverse_of_forward_is_the_twist(name):
    layout = make_layout(KinematicsParams(layout=name))
    rng = np.random.default_rng(3)
    for _ in range(50):
        vx, vy, wz = rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3)
        cmd = layout.forward(Twist(vx, vy, wz))
        assert close(layout.inverse(cmd.speeds, cmd.steering), tuple(cmd.twist.as_array()))


def test_inverse_is_least_squares_for_inconsistent_wheels():
    layout = FourWheelSteering(GEOMETRY)
    speeds = np.array([2.0, 2.0, 2.0, 2.2])  # one wheel 10 % fast on a straight run
    twist = layout.inverse(speeds, np.zeros(4))
    assert twist.vx == pytest.approx(2.05) and twist.vy == pytest.approx(0.0)
    # Normal equation of wz: rolling rows weigh -y_i (+-1 m), no-side-slip rows x_i (+-1.4 m):
    # wz = sum(-y_i s_i) / (4 * 1^2 + 4 * 1.4^2) = 0.2 / 11.84.
    assert twist.wz == pytest.approx(0.2 / 11.84)


def test_params_reject_unknown_layout_and_bad_corners():
    with pytest.raises(ParameterError, match="layout"):
        KinematicsParams.from_mapping({"layout": "tracked"})
    with pytest.raises(ParameterError, match="corner_wheels"):
        KinematicsParams.from_mapping({"corner_wheels": ["a", "a", "b", "c"]})
    with pytest.raises(ParameterError, match="wheelbase_m"):
        KinematicsParams.from_mapping({"wheelbase_m": -1.0})


def test_side_slip_weight_makes_the_heading_follow_the_steering():
    layout = make_layout(KinematicsParams(side_slip_weight=100.0))
    twist = layout.inverse(np.array([2.0, 2.0, 2.0, 2.2]), np.zeros(4))
    # wz = 0.2 / (4 + 100^2 * 4 * 1.4^2): the fast wheel slips lengthwise instead of turning the vehicle
    assert twist.wz == pytest.approx(0.2 / (4 + 1e4 * 4 * 1.96))
    assert twist.vx == pytest.approx(2.05)
    cmd = layout.forward(Twist(1.0, 0.0, 0.2))
    assert close(layout.inverse(cmd.speeds, cmd.steering), (1.0, 0.0, 0.2))  # consistent wheels: unchanged


@pytest.mark.parametrize("kind", ["four_wheel_steering", "ackermann", "articulated"])
def test_twist_matrix_is_the_inverse(kind):
    """plant_sim's cached matrix gives the same twist as ``inverse`` (least squares)."""
    layout = make_layout(replace(KinematicsParams(), layout=kind))
    steering = np.linspace(0.1, 0.3, len(layout.steering_names))
    speeds = np.array([1.0, 1.3, 0.9, 1.2])
    expected = layout.inverse(speeds, steering)
    assert layout.twist_matrix(steering) @ speeds == pytest.approx([expected.vx, expected.vy, expected.wz])
