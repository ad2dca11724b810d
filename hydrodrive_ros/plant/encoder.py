"""Single-channel incremental encoder behind the backlash, with the paper's noise (eq. 3).

One channel only: the encoder counts pulses whichever way the plate turns, so the speed it
gives is unsigned. 2500 pulses per wheel revolution of 4.7 m: one pulse per 1.88 mm.
"""

from __future__ import annotations

import numpy as np

from hydrodrive_ros.parameters import EncoderParams


def noisy_travel(travel: np.ndarray, k_noise: np.ndarray | float, w: np.ndarray) -> np.ndarray:
    """eq. 3, y_sim = y + y * k_noise * w, applied to the unsigned travel (m) of one sample.

    ``w`` is standard Gaussian. The count of a real encoder never runs backwards, so a
    (practically impossible) negative factor counts as no travel.
    """
    # travel * (1 + k_noise w) with as few temporary arrays as possible (the same rounding)
    factor = np.asarray(np.multiply(k_noise, w, dtype=float))
    factor += 1.0
    if factor.shape == np.broadcast_shapes(factor.shape, np.shape(travel)):
        factor *= travel
    else:
        factor = factor * travel
    return np.maximum(factor, 0.0, out=factor)


def speed_from_pulses(delta_pulses: np.ndarray | float, dt: float, params: EncoderParams) -> np.ndarray:
    """Unsigned wheel speed (m/s) from the pulses counted over ``dt`` seconds."""
    return np.asarray(delta_pulses, dtype=float) * params.pulse_length / dt


def accumulate(start: np.ndarray, increments: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Running sum over axis 0, row by row from ``start``: out[k] = out[k-1] + increments[k].

    The same rounding as adding one sample at a time (``step``); for the wide (steps, n)
    arrays of the batch simulator a row loop is also faster than cumsum along axis 0, which
    walks each column with a stride of n. Returns the last row (``start`` if empty).
    """
    out = np.empty_like(increments, dtype=float) if out is None else out
    total = start
    for k in range(len(increments)):
        total = np.add(total, increments[k], out=out[k])
    return np.array(total, dtype=float)


class Encoder:
    """Pulse counter for ``n`` wheels: accumulates noisy sensor travel, counts whole pulses."""

    def __init__(self, params: EncoderParams, n: int) -> None:
        self.params = params
        self.travel = np.zeros(n)  # m of (noisy) sensor travel since start

    def reset(self) -> None:
        self.travel[:] = 0.0

    def count(self, travel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Cumulative pulse count (int64) for a cumulative travel in m (into int64 ``out`` if given)."""
        pulses = np.divide(travel, self.params.pulse_length)
        pulses += 1e-9
        np.floor(pulses, out=pulses)
        if out is None:
            return pulses.astype(np.int64)
        out[...] = pulses  # whole numbers already: the cast to int64 is exact
        return out

    def step(self, sensor_travel: np.ndarray, k_noise: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Add one step of sensor travel (m, unsigned); return the cumulative pulse count."""
        self.travel = self.travel + noisy_travel(sensor_travel, k_noise, w)
        return self.count(self.travel)

    def run(self, sensor_travel: np.ndarray, k_noise: np.ndarray, w: np.ndarray,
            out: np.ndarray | None = None) -> np.ndarray:
        """``step`` for every row of ``sensor_travel`` (time on axis 0), into ``out`` if given."""
        total = noisy_travel(sensor_travel, k_noise, w)
        self.travel = accumulate(self.travel, total, out=total)
        return self.count(total, out)
