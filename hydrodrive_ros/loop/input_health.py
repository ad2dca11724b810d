"""Input health: is the controller's latest data good enough to drive a wheel?

A wheel may be driven only while its encoder speed is fresh (younger than ``encoder_timeout``,
0.3 s) and a valid engine speed is known (finite, not negative, younger than
``engine_timeout``): without the first the loop is blind, without the second neither the
feedforward r / (K omega) nor the observer (eq. 4) can be computed. Otherwise the wheel is
commanded neutral (u = 0). When its data returns the wheel is reported as ``recovered`` for
one tick; the controller then restarts that wheel from soft mode with the observer reset,
because nothing is known about the backlash gap after a blind interval.

Times are seconds on the caller's clock (node clock; ROS sim time under ``use_sim_time``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from hydrodrive_ros.parameters import Bound, Validated


@dataclass(frozen=True)
class HealthParams(Validated):
    """Largest age (s) of encoder and engine-speed data the controller still acts on."""

    encoder_timeout: float = 0.3
    engine_timeout: float = 0.3

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "encoder_timeout": Bound(0.0, 10.0, open_lo=True),
        "engine_timeout": Bound(0.0, 10.0, open_lo=True),
    }


def data_time(stamp: float, received: float) -> float:
    """Time (s) the data is taken to be from: its header stamp, unless that is unset (0) or
    lies after its reception (a publisher on another clock), then the reception time.

    Taking the earlier of the two never makes data look younger than it is.
    """
    if stamp <= 0.0 or not math.isfinite(stamp):
        return received
    return min(stamp, received)


@dataclass
class HealthStep:
    """Health at one tick, per wheel unless noted. Ages in s (inf = never received)."""

    speed: np.ndarray  # latest unsigned speed, m/s (nan where stale)
    encoder_age: np.ndarray
    encoder_stale: np.ndarray
    omega: float  # engine speed, rev/s (nan when not valid)
    engine_age: float
    engine_problem: str  # "" when valid
    neutral: np.ndarray  # wheels that must be commanded u = 0 this tick
    recovered: np.ndarray  # wheels whose data just returned: restart soft, observer reset

    @property
    def engine_valid(self) -> bool:
        return not self.engine_problem


class InputHealth:
    """Latest measurements of ``n`` wheels and the engine, and their health at each tick."""

    def __init__(self, n: int, params: HealthParams) -> None:
        self.n, self.params = n, params
        self.speed = np.full(n, math.nan)
        self.speed_time = np.full(n, -math.inf)
        self.engine = math.nan
        self.engine_time = -math.inf
        self.invalid_speeds = 0  # values received that were NaN, inf or negative
        self.was_driving = np.zeros(n, dtype=bool)

    def record_speed(self, wheel: int, value: float, t: float) -> bool:
        """Unsigned speed (m/s) of wheel index ``wheel`` measured at ``t`` (s); False if unusable."""
        value = float(value)
        if not math.isfinite(value) or value < 0.0:
            self.invalid_speeds += 1
            return False
        self.speed[wheel], self.speed_time[wheel] = value, t
        return True

    def record_engine(self, omega: float, t: float) -> None:
        """Engine speed (rev/s, NaN = not available or error) measured at ``t`` (s)."""
        self.engine, self.engine_time = float(omega), t

    def engine_problem(self, now: float) -> str:
        if math.isinf(self.engine_time):
            return "no engine speed received"
        if now - self.engine_time > self.params.engine_timeout:
            return f"engine speed older than {self.params.engine_timeout:g} s"
        if not math.isfinite(self.engine) or self.engine < 0.0:
            return "engine speed not valid (error or not available)"
        return ""

    def assess(self, now: float) -> HealthStep:
        """Health at tick time ``now`` (s); remembers it to flag recoveries at the next tick."""
        age = now - self.speed_time
        stale = age > self.params.encoder_timeout
        engine_age = now - self.engine_time
        problem = self.engine_problem(now)
        neutral = stale | bool(problem)
        driving = ~neutral
        recovered = driving & ~self.was_driving
        self.was_driving = driving
        return HealthStep(
            speed=np.where(stale, math.nan, self.speed),
            encoder_age=age,
            encoder_stale=stale,
            omega=math.nan if problem else self.engine,
            engine_age=engine_age,
            engine_problem=problem,
            neutral=neutral,
            recovered=recovered,
        )
