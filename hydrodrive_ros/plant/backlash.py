"""Sensor position backlash: the play operator between wheel and encoder.

The encoder is driven by the motor's distributor plate, not by the wheel shaft: the plate
(sensor) position ``s`` follows the wheel position ``p`` with ``backlash`` m of free play.
After a reversal the sensor stands still until the wheel has travelled the whole gap.
"""

from __future__ import annotations

import numpy as np


def play_step(sensor: np.ndarray, position: np.ndarray, backlash: np.ndarray | float) -> np.ndarray:
    """Play operator: s[k] = clip(s[k-1], p[k] - backlash/2, p[k] + backlash/2) (m)."""
    half = 0.5 * np.asarray(backlash)
    return np.minimum(np.maximum(sensor, position - half), position + half)


def play(position: np.ndarray, backlash: np.ndarray | float, initial: np.ndarray | float,
         out: np.ndarray | None = None) -> np.ndarray:
    """Sensor positions for wheel positions ``position`` (time on axis 0), from ``initial``.

    Element for element the same as ``play_step`` in a loop; the band edges are computed for
    all samples at once and the recursion writes into ``out`` (new array if None).
    """
    position = np.asarray(position, dtype=float)
    if position.ndim == 1:  # one channel: a column of a (steps, 1) series
        column = play(position[:, np.newaxis], np.ravel(backlash), np.ravel(initial))[:, 0]
        if out is None:
            return column
        out[:] = column
        return out
    out = np.empty_like(position) if out is None else out
    half = 0.5 * np.asarray(backlash)
    low, high = position - half, position + half
    sensor = np.broadcast_to(np.asarray(initial, dtype=float), position.shape[1:])
    for k in range(position.shape[0]):  # the operator is a recursion in time
        np.maximum(sensor, low[k], out=out[k])
        sensor = np.minimum(out[k], high[k], out=out[k])
    return out
