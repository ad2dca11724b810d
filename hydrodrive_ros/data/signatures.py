"""Where a model and the data disagree: residual by regime, residual-input cross-correlation, windows.

The residual is r = y - y_hat of the unsigned encoder speed (m/s); its expected size under
pure measurement noise is sigma (eq. 3 + pulse quantisation, fitting.noise_sigma), so a
regime's ``ratio`` = RMS(r) / RMS(sigma) is 1 where the model is right.
"""

from __future__ import annotations

import math

import numpy as np

REVERSAL_S = 3.0  # s after a command sign change counted as "around reversals"
FAST_RATE = 1.0  # command units per s: faster changes count as "fast command changes"
FAST_S = 1.0  # s after a fast change
SMALL_U = 0.15
LARGE_U = 0.8
WINDOW_S = 10.0
MAX_LAG = 20  # samples


def _after(events: np.ndarray, samples: int) -> np.ndarray:
    """Samples within ``samples`` after any event (inclusive of the event sample)."""
    out = np.zeros(len(events), dtype=bool)
    for k in np.flatnonzero(events):
        out[k:k + samples + 1] = True
    return out


def reversals(u: np.ndarray) -> np.ndarray:
    """True where the command's sign differs from its last non-zero sign (zeros in between ignored)."""
    sign = np.sign(u)
    nonzero = np.flatnonzero(sign)
    out = np.zeros(len(u), dtype=bool)
    s = sign[nonzero]
    out[nonzero[1:]] = s[1:] != s[:-1]
    return out


def regimes(u: np.ndarray, rpm: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """Named sample masks of the operating regimes the report compares."""
    rev = _after(reversals(u), int(round(REVERSAL_S / dt)))
    fast = _after(np.abs(np.diff(u, prepend=u[:1])) / dt > FAST_RATE, int(round(FAST_S / dt)))
    out = {
        "around reversals": rev,
        "small |u|": (np.abs(u) < SMALL_U) & (u != 0) & ~rev,
        "large |u|": np.abs(u) > LARGE_U,
        "fast command changes": fast,
        "forward": u > 0,
        "reverse": u < 0,
    }
    levels = np.unique(np.round(rpm, -1))
    if 1 <= len(levels) <= 6:
        for level in levels:
            exact = np.unique(rpm[np.round(rpm, -1) == level])
            label = f"{exact[0]:.0f}" if len(exact) == 1 else f"{level:.0f}"
            out[f"engine {label} rpm"] = np.round(rpm, -1) == level
    else:
        edges = np.quantile(rpm, [1 / 3, 2 / 3])
        out[f"engine < {edges[0]:.0f} rpm"] = rpm < edges[0]
        out[f"engine {edges[0]:.0f}-{edges[1]:.0f} rpm"] = (rpm >= edges[0]) & (rpm < edges[1])
        out[f"engine >= {edges[1]:.0f} rpm"] = rpm >= edges[1]
    return out


def by_regime(r: np.ndarray, sigma: np.ndarray, masks: dict[str, np.ndarray], scored: np.ndarray) -> list[dict]:
    """Per regime: samples, RMS and mean of the residual (m/s), noise RMS, ratio and share of excess."""
    rows = []
    excess_total = float(np.sum(np.maximum(r[scored] ** 2 - sigma[scored] ** 2, 0.0))) or 1.0
    for name, mask in masks.items():
        m = mask & scored
        n = int(m.sum())
        if n == 0:
            continue
        rms = math.sqrt(float(np.mean(r[m] ** 2)))
        noise = math.sqrt(float(np.mean(sigma[m] ** 2)))
        excess = float(np.sum(np.maximum(r[m] ** 2 - sigma[m] ** 2, 0.0)))
        rows.append({"regime": name, "samples": n, "rms_residual": round(rms, 4),
                     "mean_residual": round(float(np.mean(r[m])), 4), "noise_rms": round(noise, 4),
                     "ratio": round(rms / noise, 3) if noise > 0 else math.nan,
                     "excess_share": round(excess / excess_total, 3)})
    return rows


def cross_correlation(r: np.ndarray, x: np.ndarray, scored: np.ndarray, max_lag: int = MAX_LAG) -> dict:
    """Normalised correlation of r[k] with x[k - lag] for lag = -max_lag..max_lag (samples)."""
    lags = np.arange(-max_lag, max_lag + 1)
    rz = np.where(scored, r - np.mean(r[scored]), 0.0)
    xz = np.where(scored, x - np.mean(x[scored]), 0.0)
    norm = math.sqrt(float(np.sum(rz**2)) * float(np.sum(xz**2))) or 1.0
    values = []
    for lag in lags:
        if lag >= 0:
            values.append(float(np.sum(rz[lag:] * xz[:len(x) - lag])) / norm)
        else:
            values.append(float(np.sum(rz[:lag] * xz[-lag:])) / norm)
    values = np.array(values)
    peak = int(np.argmax(np.abs(values)))
    n = int(scored.sum())
    return {"lags": lags.tolist(), "values": np.round(values, 4).tolist(), "peak_lag": int(lags[peak]),
            "peak_value": round(float(values[peak]), 4), "band_95": round(1.96 / math.sqrt(max(n, 1)), 4)}


def input_signals(u: np.ndarray, omega: np.ndarray) -> dict[str, np.ndarray]:
    """Inputs the residual is correlated with: drive |u| omega (rev/s) and the command change du."""
    return {"drive |u|*omega": np.abs(u) * omega, "command change du": np.diff(u, prepend=u[:1])}


def windows(t: np.ndarray, r: np.ndarray, sigma: np.ndarray, scored: np.ndarray, dt: float,
            width_s: float = WINDOW_S, top: int = 5) -> list[dict]:
    """The ``top`` time windows where the normalised squared residual concentrates."""
    size = int(round(width_s / dt))
    z = np.where(scored, (r / sigma) ** 2, 0.0)
    out = []
    for start in range(0, len(t) - size + 1, size):
        m = scored[start:start + size]
        if m.sum() < size // 2:
            continue
        out.append({"t_start": round(float(t[start]), 1), "t_end": round(float(t[start + size - 1]), 1),
                    "chi2_per_sample": round(float(z[start:start + size].sum() / m.sum()), 3)})
    out.sort(key=lambda w: -w["chi2_per_sample"])
    return out[:top]


def chi2_series(r: np.ndarray, sigma: np.ndarray, scored: np.ndarray, dt: float, width_s: float = WINDOW_S
                ) -> np.ndarray:
    """Moving-window mean of (r / sigma)^2 over ``width_s`` (NaN outside the scored samples)."""
    size = max(int(round(width_s / dt)), 1)
    z = np.where(scored, (r / sigma) ** 2, 0.0)
    kernel = np.ones(size)
    num = np.convolve(z, kernel, mode="same")
    den = np.convolve(scored.astype(float), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)
