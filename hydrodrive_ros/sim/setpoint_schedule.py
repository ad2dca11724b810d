"""A setpoint profile as a schedule: the value every wheel should get at ROS time t (s).

The demo's setpoint node publishes ``SetpointSchedule.at(t)`` on the setpoint topic; the
recorder uses the same schedule as the reference r(t) for the IAE, so both agree exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import ParameterError
from hydrodrive_ros.sim import profiles


@dataclass(frozen=True)
class SetpointSchedule:
    """Zero-order-hold setpoints: ``values[k]`` (m/s, one column per wheel) holds over [k dt, (k+1) dt)."""

    values: np.ndarray
    dt: float
    names: tuple[str, ...]

    @classmethod
    def from_profile(cls, name: str, dt: float, names: Sequence[str], duration_s: float | None = None,
                     ) -> SetpointSchedule:
        """The named profile (``hydrodrive_ros.sim.profiles.load``) for all wheels, optionally cut to duration_s."""
        profile = np.asarray(profiles.load(name, dt), dtype=float)
        if duration_s is not None:
            if duration_s <= 0:
                raise ParameterError(f"duration must be > 0 s, got {duration_s}")
            profile = profile[: int(round(duration_s / dt)) + 1]
        values = np.repeat(profile[:, np.newaxis], len(names), axis=1)
        return cls(values=values, dt=dt, names=tuple(names))

    @property
    def duration_s(self) -> float:
        """Time of the last sample, s."""
        return (len(self.values) - 1) * self.dt

    def index(self, t: float | np.ndarray) -> np.ndarray:
        """Sample index that holds at time t (clipped to the profile); tolerant of float jitter in t."""
        k = np.floor(np.asarray(t, dtype=float) / self.dt + 1e-6).astype(int)
        return np.clip(k, 0, len(self.values) - 1)

    def at(self, t: float | np.ndarray) -> np.ndarray:
        """Setpoints at time(s) t: shape (wheels,) for a scalar t, (len(t), wheels) for an array."""
        return self.values[self.index(t)]

    def finished(self, t: float) -> bool:
        return t >= self.duration_s
