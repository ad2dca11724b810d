"""Online backlash estimate per wheel: bounded exponential averaging of measured gap travel.

Method: each clean reversal (``gap_state``) measures the backlash as the model travel from the
reversal to the return of the pulses. The estimate moves a share ``backlash_rate`` of the way
to each measurement,

    alpha_hat <- clip(alpha_hat + rate (clip(measured) - alpha_hat), lo, hi),
    lo = backlash_min_factor alpha, hi = backlash_max_factor alpha,

with alpha the configured backlash (Table 1). From 0.7 m on a 0.5 m plant, rate 0.5 leaves
0.2 m x 0.5^5 = 6 mm of the start error after five reversals. Measurements that are not
finite are ignored, so the estimate is always a number within its bounds.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.parameters import GapAwareParams, WheelParams


class BacklashEstimate:
    """alpha_hat (m) of ``len(wheels)`` wheels, starting from (and reset to) their configured backlash."""

    def __init__(self, wheels: Sequence[WheelParams], params: GapAwareParams) -> None:
        self.configured = np.array([w.backlash for w in wheels], dtype=float)
        self.params = params
        self.value = self.configured.copy()
        self.updates = np.zeros(len(wheels), dtype=int)

    @property
    def lo(self) -> np.ndarray:
        return self.params.backlash_min_factor * self.configured

    @property
    def hi(self) -> np.ndarray:
        return self.params.backlash_max_factor * self.configured

    def reset(self, mask: np.ndarray | None = None) -> None:
        index = slice(None) if mask is None else mask
        self.value[index] = self.configured[index]
        self.updates[index] = 0

    def update(self, measured: np.ndarray) -> np.ndarray:
        """Take the finite entries of ``measured`` (m) into the estimate; returns the estimate."""
        measured = np.asarray(measured, dtype=float)
        ok = np.isfinite(measured)
        target = np.clip(np.where(ok, measured, self.value), self.lo, self.hi)
        step = self.value + self.params.backlash_rate * (target - self.value)
        self.value = np.clip(np.where(ok, step, self.value), self.lo, self.hi)
        self.updates += ok
        return self.value
