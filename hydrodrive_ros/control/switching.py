"""Three-mode switching: eq. 5 of the paper.

eq. 5:  u(k) = C_stiff(r, y, omega, eps, 1)    if beta(k) > 1 and r(k) > 0
               C_soft (r, y, omega, -1, 1)     if beta(k) <= 1
               C_stiff(r, y, omega, -1, -eps)  if beta(k) > 1 and r(k) < 0

The stiff modes keep the command on one side of zero so the backlash gap stays closed; only
the soft mode may reverse the pump. eq. 5 leaves beta > 1 with r = 0 open: that is soft here.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from hydrodrive_ros.parameters import ControlParams


class Mode(IntEnum):
    SOFT = 0
    STIFF_FORWARD = 1
    STIFF_REVERSE = 2


def select_mode(beta: np.ndarray, r: np.ndarray) -> np.ndarray:
    """eq. 5's case selection: the Mode (as int array) for observer beta and setpoint r."""
    closed = np.asarray(beta) > 1.0
    r = np.asarray(r)
    return np.where(closed & (r > 0.0), Mode.STIFF_FORWARD, np.where(closed & (r < 0.0), Mode.STIFF_REVERSE, Mode.SOFT))


def mode_limits(mode: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """Output limits (lo, hi) of eq. 5 for each mode."""
    lo = np.where(mode == Mode.STIFF_FORWARD, epsilon, -1.0)
    hi = np.where(mode == Mode.STIFF_REVERSE, -epsilon, 1.0)
    return lo, hi


def mode_gain(mode: np.ndarray, control: ControlParams) -> np.ndarray:
    """Integral gain of each mode: eq. 6 (stiff) or eq. 7 (soft)."""
    return np.where(mode == Mode.SOFT, control.k_i_soft, control.k_i_stiff)
