"""Speed controller of Fig. 5: gain-scheduled feedforward plus integral feedback (eqs. 6, 7).

    u(k) = sat( r(k) / (K omega(k)) + (omega_ref / omega(k)) x(k), lo, hi ),
    x(k+1) = x(k) + k_i e(k)

The feedforward inverts the static model (speed = K u omega), so the engine speed enters as
a gain schedule. The feedback C_fb(z) = k_i / (z - 1) is a pure discrete integrator of the
speed error e = r - y (m/s): k_i = 0.16 stiff (eq. 6), 0.04 soft/robust (eq. 7). The plant
gain grows with engine speed, so the integrator output is scheduled the same way: the
gains hold as published at ``omega_ref`` (the paper's 745 rpm test) and the loop gain, hence
the margin to the limit cycle, does not change with engine speed.

Anti-windup by conditional integration: while the output sits on a limit, the integrator is
frozen for errors that push further into it, so it never holds more than the output uses
and leaves the limit as soon as the error turns.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.parameters import WheelParams


class FeedforwardIntegral:
    """Fig. 5 for ``len(wheels)`` wheels; one integrator state per wheel, shared by all modes."""

    def __init__(self, wheels: Sequence[WheelParams], omega_ref: float) -> None:
        self.K = np.array([w.K for w in wheels])
        self.omega_ref = omega_ref  # rev/s
        self.integral = np.zeros(len(wheels))

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.integral[slice(None) if mask is None else mask] = 0.0

    def schedule(self, omega: np.ndarray) -> np.ndarray:
        """1 / omega (s/rev), or 0 where the engine speed is not positive (no flow to command)."""
        omega = np.asarray(omega, dtype=float)
        return np.where(omega > 0.0, 1.0 / np.where(omega > 0.0, omega, 1.0), 0.0)

    def step(self, r, y, omega, k_i, lo, hi) -> np.ndarray:
        """Command for setpoint r and signed measurement y (m/s), output limits [lo, hi]."""
        inverse = self.schedule(omega)
        unlimited = np.asarray(r) * inverse / self.K + self.omega_ref * inverse * self.integral
        u = np.clip(unlimited, lo, hi)
        self.integral = conditional_integration(self.integral, np.asarray(r) - np.asarray(y), unlimited, lo, hi, k_i)
        return u


def conditional_integration(integral, error, unlimited, lo, hi, k_i) -> np.ndarray:
    """integral + k_i error, except where the unlimited output sits on a limit and the error
    pushes further into it (anti-windup by conditional integration)."""
    pushes_out = ((unlimited >= hi) & (error > 0.0)) | ((unlimited <= lo) & (error < 0.0))
    return np.where(pushes_out, integral, integral + k_i * error)
