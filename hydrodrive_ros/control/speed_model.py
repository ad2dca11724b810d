"""Internal model of the wheel speed: eq. 1 with the engine scaling, as the controller runs it.

eq. 1 with the 0.1 s transfer delay, for a command held over one sample (zero-order hold):

    c[k] = G omega[k-d] u[k-d]                      (m/s the command asks for, d dead samples)
    m[k+1] = a m[k] + (1 - a) c[k]                   (speed at the sample instants)
    mean[k+1] = c[k] + (m[k] - c[k]) phi,  phi = (1 - a) / -ln(a)

``mean`` is the average speed over (t[k], t[k+1]] of the continuous first-order lag with the
same pole (what an encoder counting pulses over that interval sees); mean * dt is the model's
travel, the integral of eq. 4 taken through the lag instead of the static gain. ``G`` is the
model gain K of Table 1 times a correction (``gain_correction``) that the caller passes in.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.parameters import WheelParams
from hydrodrive_ros.plant.drive import pole_at


def interval_share(a: np.ndarray) -> np.ndarray:
    """phi of the module docstring: weight of the start speed in the interval mean."""
    a = np.asarray(a, dtype=float)
    return (1.0 - a) / -np.log(a)


class SpeedModel:
    """eq. 1 for ``len(wheels)`` wheels at the controller period ``dt`` (s)."""

    def __init__(self, wheels: Sequence[WheelParams], dt: float, sample_time: float = 0.1) -> None:
        n = len(wheels)
        self.K = np.array([w.K for w in wheels])
        self.a = pole_at([w.a for w in wheels], dt, sample_time)
        self.phi = interval_share(self.a)
        self.dead = np.array([w.dead_steps(dt, sample_time) for w in wheels], dtype=int)
        self.history = np.zeros((int(self.dead.max(initial=0)) + 1, n))  # c[k], c[k-1], ...
        self.speed = np.zeros(n)  # m/s at the last sample instant
        self.dt = dt
        self._cols = np.arange(n)

    def reset(self, mask: np.ndarray | None = None) -> None:
        index = slice(None) if mask is None else mask
        self.speed[index] = 0.0
        self.history[:, index] = 0.0

    def demand(self, u: np.ndarray, omega: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
        """c = G omega u (m/s) for the command ``u`` at engine speed ``omega`` (rev/s)."""
        return self.K * np.asarray(gain) * np.asarray(omega) * np.asarray(u)

    def advance(self, demand: np.ndarray) -> np.ndarray:
        """Hold ``demand`` (m/s) for one sample: returns the mean speed over it (m/s)."""
        self.history = np.roll(self.history, 1, axis=0)
        self.history[0] = demand
        acting = self.history[self.dead, self._cols]
        mean = acting + (self.speed - acting) * self.phi
        self.speed = self.a * self.speed + (1.0 - self.a) * acting
        return mean

    def inverse(self, target: np.ndarray) -> np.ndarray:
        """The demand (m/s) that brings the model speed to ``target`` at the next instant (no dead time)."""
        return (np.asarray(target) - self.a * self.speed) / (1.0 - self.a)
