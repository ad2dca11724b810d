"""Online gain correction: the plant's effective K relative to Table 1, from steady closed-gap samples.

Method: with the gap closed the measured speed y (eq. 2-signed, m/s) and the eq. 1 model speed
m (``speed_model`` with the Table 1 gain, same command and engine speed, interval means) differ
by the unknown gain ratio g = K_true / K (load, oil temperature, tyre slip). On samples where
the ratio is well defined (the measurement is usable, |m| >= ``gain_min_speed``) and the
model is steady (its speed changed by less than ``gain_steady`` of itself over the sample, so
that lag and delay errors do not enter), the correction moves a share ``gain_rate`` towards
the sample's ratio:

    g_hat <- clip(g_hat + rate (clip(y / m) - g_hat), gain_min, gain_max).

Slow on purpose: with rate 0.02 per 0.1 s sample the time constant is 5 s, far below the
loop's 2 rad/s, and the noise of eq. 3 (3.9 % per sample) leaves about 0.4 % on g_hat. The
correction scales the feedforward (r / (K g_hat omega)) and divides the integral gain, so the
loop gain stays at its design value when K is off.
"""

from __future__ import annotations

import numpy as np

from hydrodrive_ros.parameters import GapAwareParams


class GainCorrection:
    """g_hat of ``n`` wheels, starting from (and reset to) 1."""

    def __init__(self, n: int, params: GapAwareParams) -> None:
        self.params = params
        self.value = np.ones(n)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.value[slice(None) if mask is None else mask] = 1.0

    def steady(self, before: np.ndarray, after: np.ndarray) -> np.ndarray:
        """Model speed (m/s) from ``before`` to ``after`` one sample later counts as steady."""
        return np.abs(after - before) <= self.params.gain_steady * np.abs(after)

    def update(self, measured: np.ndarray, model: np.ndarray, usable: np.ndarray) -> np.ndarray:
        """Take the samples where ``usable`` (and the model fast enough) into g_hat; returns it."""
        p = self.params
        model = np.asarray(model, dtype=float)
        measured = np.asarray(measured, dtype=float)
        take = usable & (np.abs(model) >= p.gain_min_speed) & np.isfinite(measured)
        ratio = np.clip(np.where(take, measured / np.where(take, model, 1.0), 1.0), p.gain_min, p.gain_max)
        step = self.value + p.gain_rate * (ratio - self.value)
        self.value = np.clip(np.where(take, step, self.value), p.gain_min, p.gain_max)
        return self.value
