"""Issue 13's odometry targets in the core closed loop (no ROS): twist profile -> kinematics ->
controller + pulse-level plant -> WheelOdometry from the controller's speed estimates and gap
report, against the true pose integrated from the true wheel speeds.

The same chain as ``./run demo --cmd-vel`` without DDS and tick jitter. field_pass is the issue's
profile; orchard_rows (held out) and other noise seeds are cases the correction was not tuned on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrodrive_ros.kinematics.layouts import Twist, make_layout
from hydrodrive_ros.kinematics.limits import reachable
from hydrodrive_ros.kinematics.odometry import GapReading, Pose2D, WheelOdometry, true_pose_step
from hydrodrive_ros.parameters import load_kinematics, load_system
from hydrodrive_ros.sim.closed_loop import simulate_closed_loop
from hydrodrive_ros.sim.twist_schedule import twist_schedule

ENGINE_RPM = 1500.0  # as the demo
SUBSTEPS = 10  # plant at 0.01 s, as plant_sim's internal_step


def drive(profile: str, variant: str, seed: int) -> dict[str, float]:
    system = load_system()
    kinematics, params = load_kinematics()
    layout = make_layout(kinematics)
    wheels = [system.wheels[name] for name in layout.wheel_names]
    dt = system.sample_time
    twists = twist_schedule(profile, dt)
    steering, speeds, steers = np.zeros(len(layout.steering_names)), [], []
    for vx, vy, wz in twists.values:
        command = reachable(layout, Twist(vx, vy, wz), kinematics.max_wheel_speed_m_s, steering).command
        steering = command.steering
        speeds.append(command.speeds)
        steers.append(steering.copy())
    run = simulate_closed_loop(np.array(speeds), ENGINE_RPM / 60.0, wheels, system.control, dt=dt,
                               variant=variant, encoder=system.encoder, seed=seed, substeps=SUBSTEPS,
                               gap_aware=system.gap_aware)
    backlash = np.array([w.backlash for w in wheels])
    odometry = {flag: WheelOdometry(layout, params, backlash, correct_gap=flag) for flag in (True, False)}
    truth = Pose2D()
    for k in range(1, len(run.t)):
        # sample k: speeds measured over (t[k-1], t[k]], driven by the setpoint and steering of k-1
        direction = np.where(run.r[k - 1] != 0.0, np.sign(run.r[k - 1]), np.sign(run.u[k - 1]))
        gap = GapReading(run.gap_open[k], run.gap_travel[k])
        for odo in odometry.values():
            odo.update(run.speed[k], steers[k - 1], dt, gap, direction)
        truth = true_pose_step(layout, truth, run.v[k], steers[k - 1], dt)
    out = {}
    for flag, odo in odometry.items():
        s = odo.state
        key = "corrected" if flag else "uncorrected"
        out[key] = 100.0 * math.hypot(s.pose.x - truth.x, s.pose.y - truth.y) / s.distance_m
        out[key + "_heading"] = abs(math.degrees(s.pose.yaw - truth.yaw))
    return out


@pytest.mark.parametrize(("profile", "variant", "seed"), [
    ("field_pass", "gap_aware", 0), ("field_pass", "gap_aware", 7), ("field_pass", "three_mode", 3),
    ("orchard_rows", "gap_aware", 11), ("orchard_rows", "three_mode", 5),
])
def test_odometry_meets_the_targets_in_the_core_loop(profile, variant, seed):
    """<= 0.5 % of the distance and <= 2 deg at the end (the issue's field_pass targets), with a
    margin for the demo's tick jitter: measured 0.04-0.15 % / 0.0-0.7 deg here (0.87 % and 2.3 deg
    with gap_aware before the contact tick's hidden travel was added back)."""
    e = drive(profile, variant, seed)
    assert e["corrected"] <= 0.3 and e["corrected_heading"] <= 1.2, e
    assert e["uncorrected"] > 3 * e["corrected"], e  # what the correction buys
