"""Backlash observer: eq. 4 of the paper.

eq. 4:  beta(k) = 1/alpha * integral_{t0(k)}^{t(k)} K |u(t)| omega(t) dt,
        t0(k) = t(k) if sgn r(k) != sgn r(k-1), else t0(k-1).

beta is the travel the static model says the wheel has made since the setpoint last changed
sign, in units of the backlash alpha: beta <= 1 means the gap may be open, beta > 1 closed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.parameters import WheelParams


class BacklashObserver:
    """eq. 4 for ``len(wheels)`` wheels, stepped once per sample time ``dt`` (s)."""

    def __init__(self, wheels: Sequence[WheelParams], dt: float) -> None:
        self.K = np.array([w.K for w in wheels])
        self.alpha = np.array([w.backlash for w in wheels])
        self.dt = dt
        self.travel = np.zeros(len(wheels))  # m since t0, by the static model K |u| omega
        self.last_sign = np.zeros(len(wheels))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the travel: the gap is uncertain again (beta = 0)."""
        index = slice(None) if mask is None else mask
        self.travel[index] = 0.0

    @property
    def beta(self) -> np.ndarray:
        # A wheel without backlash has its gap closed as soon as it moves.
        with np.errstate(divide="ignore", invalid="ignore"):
            beta = self.travel / self.alpha
        return np.where(self.alpha > 0.0, beta, np.where(self.travel > 0.0, np.inf, 0.0))

    def update(self, r: np.ndarray, u_previous: np.ndarray, omega_previous: np.ndarray) -> np.ndarray:
        """beta(k) from setpoint r(k) and the command/engine speed held since t(k-1)."""
        sign = np.sign(np.asarray(r, dtype=float))
        changed = sign != self.last_sign
        self.last_sign = sign
        increment = self.K * np.abs(u_previous) * np.asarray(omega_previous) * self.dt
        self.travel = np.where(changed, 0.0, self.travel + increment)
        return self.beta
