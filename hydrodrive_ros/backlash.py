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


def play(position: np.ndarray, backlash: np.ndarray | float, initial: np.ndarray | float) -> np.ndarray:
    """Sensor positions for wheel positions ``position`` (time on axis 0), from ``initial``."""
    out = np.empty_like(position, dtype=float)
    sensor = np.asarray(initial, dtype=float)
    for k in range(position.shape[0]):  # the operator is a recursion in time
        sensor = out[k] = play_step(sensor, position[k], backlash)
    return out
