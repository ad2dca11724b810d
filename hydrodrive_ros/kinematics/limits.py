"""Reachable setpoints: a twist the drive cannot follow is scaled down as a whole, never clipped
wheel by wheel, so the four wheels always realise one rigid-body motion.

1. turn radius: if a steering joint would pass its limit (wheel angle, articulation angle; for
   Ackermann and the articulated frame also a turn on the spot), the turning part (vy, wz) is
   scaled by the largest lambda in [0, 1] that keeps every joint within it (bisection; lambda = 0
   drives straight, always reachable): the tightest reachable turn at the commanded vx.
2. speed: if the fastest wheel would exceed max_wheel_speed_m_s, the whole twist is scaled by
   max_wheel_speed / that speed: the same path, slower.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.kinematics.layouts import Layout, Twist, WheelCommand

BISECTION_STEPS = 30  # lambda to 1e-9
ANGLE_SLACK_RAD = 1e-9


@dataclass(frozen=True)
class Reachable:
    """The command sent, the twist it realises, and the scale factors applied (1 = not limited)."""

    command: WheelCommand
    requested: Twist
    turn_scale: float
    speed_scale: float

    @property
    def limited(self) -> str:
        """'' if the twist was reachable, else which limit acted ('turn radius', 'speed' or both)."""
        parts = [name for name, scale in (("turn radius", self.turn_scale), ("speed", self.speed_scale))
                 if scale < 1.0]
        return " and ".join(parts)


def _steering_ok(layout: Layout, twist: Twist, previous: np.ndarray | None) -> bool:
    command = layout.forward(twist, previous)
    if not layout.turns_on_the_spot and twist.vx == 0.0 and twist.wz != 0.0:
        return False
    return bool(np.all(np.abs(command.steering) <= layout.steering_limit + ANGLE_SLACK_RAD))


def turn_scale(layout: Layout, twist: Twist, previous: np.ndarray | None = None) -> float:
    """Largest lambda in [0, 1] whose twist (vx, lambda vy, lambda wz) keeps the steering within its limit."""
    if _steering_ok(layout, twist, previous):
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        if _steering_ok(layout, twist.turn_scaled(mid), previous):
            lo = mid
        else:
            hi = mid
    return lo


def reachable(layout: Layout, twist: Twist, max_wheel_speed: float,
              previous: np.ndarray | None = None) -> Reachable:
    """The wheel command for ``twist`` (m/s, rad/s) within the steering and wheel-speed (m/s) limits."""
    requested = layout.admissible(twist)
    turn = turn_scale(layout, requested, previous)
    shaped = requested.turn_scaled(turn)
    peak = float(np.max(np.abs(layout.forward(shaped, previous).speeds)))
    speed = 1.0 if peak <= max_wheel_speed else max_wheel_speed / peak
    command = layout.forward(shaped.scaled(speed), previous)
    return Reachable(command, twist, turn, speed)
