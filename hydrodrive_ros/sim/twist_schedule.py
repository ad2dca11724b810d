"""A twist profile as a schedule for the demo's /cmd_vel player, and the wheel speeds the
kinematics make of it (the per-wheel reference of the demo's table and consistency figure)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.kinematics.layouts import Layout, Twist
from hydrodrive_ros.kinematics.limits import reachable
from hydrodrive_ros.parameters import KinematicsParams, ParameterError
from hydrodrive_ros.sim import profiles
from hydrodrive_ros.sim.setpoint_schedule import SetpointSchedule

TWIST_NAMES = ("vx", "vy", "wz")


def twist_schedule(name: str, dt: float, duration_s: float | None = None) -> SetpointSchedule:
    """The named twist profile as a zero-order-hold schedule with columns vx, vy (m/s), wz (rad/s)."""
    values = profiles.load_twist(name, dt)
    if duration_s is not None:
        if duration_s <= 0:
            raise ParameterError(f"duration must be > 0 s, got {duration_s}")
        values = values[: int(round(duration_s / dt)) + 1]
    return SetpointSchedule(values=values, dt=dt, names=TWIST_NAMES)


def wheel_schedule(twists: SetpointSchedule, layout: Layout, kinematics: KinematicsParams) -> SetpointSchedule:
    """Kinematic wheel speeds (m/s, layout wheel order) of every twist sample, within the limits."""
    steering = np.zeros(len(layout.steering_names))
    rows = []
    for vx, vy, wz in twists.values:
        command = reachable(layout, Twist(vx, vy, wz), kinematics.max_wheel_speed_m_s, steering).command
        steering = command.steering
        rows.append(command.speeds)
    return SetpointSchedule(values=np.array(rows), dt=twists.dt, names=tuple(layout.wheel_names))


@dataclass(frozen=True)
class SteadyTurn:
    """A stretch of the profile with a constant non-zero yaw rate: sample indices [start, stop)."""

    start: int
    stop: int
    wz: float


def steady_turns(twists: SetpointSchedule, settle_s: float, min_s: float) -> list[SteadyTurn]:
    """Constant-twist turns (wz != 0) lasting at least ``min_s`` after the first ``settle_s`` s."""
    values, dt = twists.values, twists.dt
    turns, start = [], 0
    for k in range(1, len(values) + 1):
        if k == len(values) or not np.allclose(values[k], values[start], atol=1e-9):
            first = start + int(round(settle_s / dt))
            if values[start, 2] != 0.0 and (k - first) * dt >= min_s:
                turns.append(SteadyTurn(first, k, float(values[start, 2])))
            start = k
    return turns
