"""First-harmonic (fundamental) content of sampled signals, by least squares.

A column x(t) is fitted with c0 + c1 cos(omega t) + c2 sin(omega t); its first harmonic is
the phasor X1 = c1 - j c2 (so that x = c0 + Re(X1 e^{j omega t})). The residual of the fit
tells how much of the signal is not at the excitation frequency (harmonics, limit cycles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Harmonic:
    """Fit result per column: phasor (complex), offset and the rms of what the fit leaves."""

    phasor: np.ndarray
    offset: np.ndarray
    residual_rms: np.ndarray


def first_harmonic(x: np.ndarray, t: np.ndarray, omega_rad_s: float) -> Harmonic:
    """Fit x (time on axis 0, any number of columns) at omega (rad/s) over samples t (s)."""
    x = np.asarray(x, dtype=float)
    columns = x.reshape(len(x), -1)
    basis = np.column_stack([np.ones_like(t), np.cos(omega_rad_s * t), np.sin(omega_rad_s * t)])
    coef, *_ = np.linalg.lstsq(basis, columns, rcond=None)
    residual = columns - basis @ coef
    shape = x.shape[1:]
    return Harmonic(
        phasor=(coef[1] - 1j * coef[2]).reshape(shape),
        offset=coef[0].reshape(shape),
        residual_rms=np.sqrt(np.mean(residual**2, axis=0)).reshape(shape),
    )


def whole_periods(t: np.ndarray, omega_rad_s: float, periods: float) -> np.ndarray:
    """Boolean mask of the last whole ``periods`` (rounded down to >= 1) periods of t."""
    period = 2.0 * np.pi / omega_rad_s
    span = t[-1] - t[0]
    count = max(1, int(min(periods, span / period)))
    return t > t[-1] - count * period + 1e-12
