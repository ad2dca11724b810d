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


def sustained_oscillation(segment: np.ndarray, threshold: float) -> bool:
    """True if ``segment`` (a held-setpoint stretch of speed, m/s) oscillates and does not die out.

    Mean and linear trend are removed; the rest must swing more than ``threshold``
    peak-to-peak, cross zero at least 4 times, and its last third must still swing at least
    half as much as its first third (a decaying transient is not a limit cycle).
    """
    x = np.arange(len(segment))
    residual = segment - np.polyval(np.polyfit(x, segment, 1), x)
    crossings = np.count_nonzero(np.diff(np.sign(residual)))
    third = len(residual) // 3
    persists = np.ptp(residual[-third:]) >= 0.5 * np.ptp(residual[:third])
    return bool(np.ptp(residual) > threshold and crossings >= 4 and persists)


def limit_cycle(r: np.ndarray, v: np.ndarray, dt: float, *, settle_s: float = 4.0,
                min_hold_s: float = 8.0, threshold_m_s: float = 0.15, include_zero: bool = False) -> np.ndarray:
    """True per wheel if the true speed keeps oscillating while the setpoint is held.

    Rule: in every hold of at least ``min_hold_s`` (r != 0 unless ``include_zero``), skip
    ``settle_s`` after the change and apply ``sustained_oscillation`` with a threshold of
    ``threshold_m_s`` plus 10 % of |r|.
    """
    r = np.asarray(r).reshape(len(r), -1)
    v = np.asarray(v).reshape(len(v), -1)
    settle = int(round(settle_s / dt))
    found = np.zeros(r.shape[1], dtype=bool)
    for j in range(r.shape[1]):
        for start, stop in hold_windows(r[:, j], dt, min_hold_s):
            level = r[start, j]
            segment = v[start + settle:stop, j]
            if (level == 0.0 and not include_zero) or len(segment) < 12:
                continue
            found[j] |= sustained_oscillation(segment, threshold_m_s + 0.1 * abs(level))
    return found


def step_overshoot(r: np.ndarray, v: np.ndarray, min_step: float = 0.5) -> np.ndarray:
    """Worst step overshoot per column, as a fraction of the step (0 if there is no such step).

    A step is a setpoint change of at least ``min_step`` m/s from one sample to the next to a
    non-zero value; an acceleration-limited step (the controller's setpoint guard turns a step
    into a few samples of at least ``min_step`` each, the last one possibly smaller) counts as
    one step to its final value. Its overshoot is the largest excursion of the true speed ``v``
    past the new setpoint, in the step's direction, until the setpoint changes again.
    """
    r = np.asarray(r, dtype=float).reshape(len(r), -1)
    v = np.asarray(v, dtype=float).reshape(len(v), -1)
    worst = np.zeros(r.shape[1])
    for j in range(r.shape[1]):
        for start, end, stop in _steps(r[:, j], min_step):
            new, step = r[end, j], r[end, j] - r[start - 1, j]
            if abs(step) < min_step or new == 0.0:
                continue
            excursion = np.max((v[start:stop, j] - new) * np.sign(step))
            worst[j] = max(worst[j], max(float(excursion), 0.0) / abs(step))
    return worst


def _steps(r: np.ndarray, min_step: float) -> list[tuple[int, int, int]]:
    """(first changed sample, sample of the final value, next change) of every step of ``r``."""
    change = np.flatnonzero(np.diff(r) != 0.0) + 1
    out, i = [], 0
    while i < len(change):
        first = last = change[i]
        # merge the following samples of the same direction while the previous change was a step
        while (i + 1 < len(change) and change[i + 1] == last + 1 and abs(r[last] - r[last - 1]) >= min_step
               and np.sign(r[last + 1] - r[last]) == np.sign(r[first] - r[first - 1])):
            i += 1
            last = change[i]
        i += 1
        out.append((first, last, change[i] if i < len(change) else len(r)))
    return out
