"""Closed-loop figures of merit: IAE, command sign changes, mode switches, limit cycles.

All take arrays with time on axis 0 and return one value per wheel (column).
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np


def iae(r: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
    """Integral of absolute error of the true speed, m (sum |r - v| dt)."""
    return np.sum(np.abs(np.asarray(r) - np.asarray(v)), axis=0) * dt


def sign_changes(u: np.ndarray) -> np.ndarray:
    """How often the command changes sign; neutral samples (u = 0) do not count as a sign."""
    u = np.asarray(u)
    u = u.reshape(len(u), -1)
    counts = []
    for column in u.T:
        signs = np.sign(column[column != 0.0])
        counts.append(int(np.count_nonzero(np.diff(signs))))
    return np.array(counts)


def mode_switches(mode: np.ndarray) -> np.ndarray:
    """How often the controller mode changes."""
    mode = np.asarray(mode)
    return np.count_nonzero(np.diff(mode, axis=0), axis=0)


def hold_windows(r: np.ndarray, dt: float, min_s: float) -> list[tuple[int, int]]:
    """(start, stop) index ranges over which setpoint column ``r`` stays constant >= min_s."""
    change = np.flatnonzero(np.diff(r) != 0.0) + 1
    edges = np.concatenate([[0], change, [len(r)]])
    return [(a, b) for a, b in pairwise(edges) if (b - a) * dt >= min_s]


def limit_cycle(r: np.ndarray, v: np.ndarray, dt: float, *, settle_s: float = 4.0,
                min_hold_s: float = 8.0, threshold_m_s: float = 0.15) -> np.ndarray:
    """True per wheel if the true speed keeps oscillating while the setpoint is held.

    Rule: in every hold of at least ``min_hold_s`` with r != 0, skip ``settle_s`` after the
    change, remove the mean and the linear trend, and call it a limit cycle if the
    peak-to-peak of what remains exceeds ``threshold_m_s`` plus 10 % of |r| and the residual
    crosses zero at least 4 times (a sustained oscillation, not a slow drift).
    """
    r = np.asarray(r).reshape(len(r), -1)
    v = np.asarray(v).reshape(len(v), -1)
    settle = int(round(settle_s / dt))
    found = np.zeros(r.shape[1], dtype=bool)
    for j in range(r.shape[1]):
        for start, stop in hold_windows(r[:, j], dt, min_hold_s):
            level = r[start, j]
            segment = v[start + settle:stop, j]
            if level == 0.0 or len(segment) < 10:
                continue
            x = np.arange(len(segment))
            residual = segment - np.polyval(np.polyfit(x, segment, 1), x)
            crossings = np.count_nonzero(np.diff(np.sign(residual)))
            if np.ptp(residual) > threshold_m_s + 0.1 * abs(level) and crossings >= 4:
                found[j] = True
    return found
