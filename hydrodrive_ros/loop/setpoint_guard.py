"""Setpoint guard: what the controller does with the wheel-speed setpoints it receives.

Every received value (m/s) goes through ``offer``: NaN or infinite values are rejected (the
previous target is kept), values beyond ``max_speed`` are clamped. Once per tick ``step``
moves the setpoint the controller uses towards the target at no more than ``max_accel``
(m/s²). When a wheel has had no setpoint for ``setpoint_timeout`` s its target becomes 0 and
the setpoint ramps there at ``timeout_decel`` (m/s²), so a dead setpoint source stops the
vehicle gently instead of holding the last speed or braking hard.

Times are seconds on the caller's clock (the node clock, which is ROS sim time under
``use_sim_time``); nothing here reads a clock itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import ClassVar

import numpy as np

from hydrodrive_ros.parameters import Bound, Validated


@dataclass(frozen=True)
class GuardParams(Validated):
    """Limits on setpoints: max_speed (m/s), max_accel and timeout_decel (m/s²), setpoint_timeout (s)."""

    max_speed: float = 4.0
    max_accel: float = 10.0
    setpoint_timeout: float = 0.5
    timeout_decel: float = 1.0

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "max_speed": Bound(0.0, 50.0, open_lo=True),
        "max_accel": Bound(0.0, 1000.0, open_lo=True),
        "setpoint_timeout": Bound(0.0, 60.0, open_lo=True),
        "timeout_decel": Bound(0.0, 1000.0, open_lo=True),
    }


class Verdict(Enum):
    ACCEPTED = "accepted"
    CLAMPED = "clamped"
    REJECTED = "rejected"


@dataclass(frozen=True)
class SetpointEvent:
    """What ``offer`` did with one value: verdict, wheel index, value received, target now held (m/s)."""

    verdict: Verdict
    wheel: int
    received: float
    target: float

    def describe(self, wheel_name: str) -> str:
        if self.verdict is Verdict.REJECTED:
            return f"{wheel_name}: setpoint {self.received} rejected (not finite), keeping {self.target:g} m/s"
        if self.verdict is Verdict.CLAMPED:
            return f"{wheel_name}: setpoint {self.received:g} m/s clamped to {self.target:g} m/s (max_speed)"
        return f"{wheel_name}: setpoint {self.target:g} m/s"


@dataclass
class GuardStep:
    """One tick: setpoint r used by the controller (m/s), target, and which wheels timed out."""

    r: np.ndarray
    target: np.ndarray
    timed_out: np.ndarray  # no setpoint for setpoint_timeout (or never received)
    never_received: np.ndarray


class SetpointGuard:
    """Setpoint handling for ``n`` wheels; ``max_step`` (s) caps the time one tick may ramp over."""

    def __init__(self, n: int, params: GuardParams, max_step: float) -> None:
        self.n, self.params, self.max_step = n, params, max_step
        self.clear()

    def clear(self) -> None:
        """Forget every setpoint: target and setpoint 0, nothing received yet."""
        self.target = np.zeros(self.n)
        self.r = np.zeros(self.n)
        self.received_at = np.full(self.n, -math.inf)
        self.last_step: float | None = None

    def expire(self, now: float) -> None:
        """Treat every wheel as timed out from ``now`` (s): its target ramps to 0 at timeout_decel
        until a new setpoint for it arrives (used when the setpoint source changes)."""
        self.received_at = np.minimum(self.received_at, now - self.params.setpoint_timeout - 1e-9)

    def offer(self, wheel: int, value: float, now: float) -> SetpointEvent:
        """A setpoint value (m/s) for wheel index ``wheel`` arrived at time ``now`` (s)."""
        value = float(value)
        if not math.isfinite(value):
            # A broken source must not refresh the timeout either: it is not a setpoint.
            return SetpointEvent(Verdict.REJECTED, wheel, value, float(self.target[wheel]))
        limit = self.params.max_speed
        target = min(max(value, -limit), limit)
        self.target[wheel] = target
        self.received_at[wheel] = now
        verdict = Verdict.CLAMPED if target != value else Verdict.ACCEPTED
        return SetpointEvent(verdict, wheel, value, target)

    def step(self, now: float) -> GuardStep:
        """Setpoints for the tick at ``now`` (s): timeout check, then the rate-limited move."""
        dt = self.max_step if self.last_step is None else min(max(now - self.last_step, 0.0), self.max_step)
        self.last_step = now
        never = np.isinf(self.received_at)
        timed_out = (now - self.received_at) > self.params.setpoint_timeout
        self.target = np.where(timed_out, 0.0, self.target)
        # A limit lowered at run time applies to the held targets too.
        self.target = np.clip(self.target, -self.params.max_speed, self.params.max_speed)
        rate = np.where(timed_out, self.params.timeout_decel, self.params.max_accel)
        self.r = self.r + np.clip(self.target - self.r, -rate * dt, rate * dt)
        return GuardStep(self.r.copy(), self.target.copy(), timed_out, never)


def guard_profile(setpoint: np.ndarray, dt: float, params: GuardParams) -> np.ndarray:
    """The setpoint the controller actually uses when ``setpoint`` (m/s, one row per tick of dt s,
    columns = wheels or 1-D) is published once per tick: clamped and acceleration-limited.

    For reference simulations that must see the same setpoint as the node does.
    """
    r = np.asarray(setpoint, dtype=float)
    columns = r.reshape(len(r), -1)
    guard = SetpointGuard(columns.shape[1], params, dt)
    out = np.empty_like(columns)
    for k, row in enumerate(columns):
        now = k * dt
        for i, value in enumerate(row):
            guard.offer(i, value, now)
        out[k] = guard.step(now).r
    return out.reshape(r.shape)
