"""The honest verdict of the discrepancy workflow: a noise floor from the data alone, what the
residual still depends on, and whether the log can separate the effects at all.

Noise floor without a model (``steady_noise``): where the command and the engine speed have held
(or ramped linearly) for ``HOLD_S`` the true speed is a straight line, so the second difference
of the measured speed is noise only: var(d2 y) = 6 (k_noise s)^2 + 20 q^2 / 12 for eq. 3 noise
k_noise s (s = local mean speed) and the differenced pulse quantisation of variance q^2 / 6.
A wrong model cannot inflate this estimate, unlike the k_noise refitted from a model residual.

Regimes (``regime_strengths``): the normalised residual z = r / sigma is binned by each
candidate signal (engine speed, |u|, sign of u, speed, time since a direction change, time);
the strength of a signal is the share of sum((z - mean z)^2) that the bin means explain,
sum_b n_b (mean_b(z) - mean z)^2 / sum((z - mean z)^2), less its chance level (bins - 1).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from hydrodrive_ros.data.signatures import reversals

HOLD_S = 2.0  # s a command must have held (or ramped linearly) for its samples to count as steady
TRIM_Z2 = 25.0  # squared normalised second differences above this are transients, not noise
BINS = 8
REVERSAL_EDGES_S = (0.0, 1.0, 3.0, 10.0, math.inf)
MIN_SAMPLES = 50  # samples a regime needs before an effect that acts there is tried


def steady_noise(t_y: np.ndarray, u: np.ndarray, rpm: np.ndarray, used: np.ndarray, quantum: float,
                 dt: float, y_min: float = 0.3) -> tuple[float, int]:
    """eq. 3's k_noise from the second differences of y on steady stretches; (k_noise, samples)."""
    y = t_y
    n = len(y)
    d2u = np.zeros(n)
    d2u[2:] = np.abs(u[2:] - 2 * u[1:-1] + u[:-2])
    flat_rpm = np.concatenate([[True], np.abs(np.diff(rpm)) < 1e-6])
    still = (d2u < 1e-9) & flat_rpm & (u != 0)
    run = _run_length(still)
    d2 = np.zeros(n)
    d2[2:] = y[2:] - 2 * y[1:-1] + y[:-2]
    scale = np.convolve(y, np.ones(5) / 5, mode="same")
    use = (run >= int(round(HOLD_S / dt))) & used & (scale > y_min)
    use[:2] = False
    if use.sum() < 20:
        return math.nan, int(use.sum())
    q2 = 20.0 * quantum**2 / 12.0
    d, s = d2[use], scale[use]
    k2_each = (d**2 - q2) / (6.0 * s**2)
    keep = np.ones(len(d), dtype=bool)
    for _ in range(3):  # drop transients the hold did not exclude
        k2 = max(float(np.mean(k2_each[keep])), 1e-12)
        keep = d**2 / (6.0 * k2 * s**2 + q2) < TRIM_Z2
    return math.sqrt(max(float(np.mean(k2_each[keep])), 0.0)), int(keep.sum())


def _run_length(flags: np.ndarray) -> np.ndarray:
    """Number of consecutive True values up to and including each sample."""
    idx = np.arange(len(flags))
    last_false = np.maximum.accumulate(np.where(~flags, idx, -1))
    return np.where(flags, idx - last_false, 0)


def since_reversal(u: np.ndarray, dt: float) -> np.ndarray:
    """Seconds since the command last changed sign (inf before the first reversal)."""
    idx = np.arange(len(u))
    last = np.maximum.accumulate(np.where(reversals(u), idx, -1))
    return np.where(last >= 0, (idx - last) * dt, math.inf)


def regime_signals(t: np.ndarray, u: np.ndarray, rpm: np.ndarray, speed: np.ndarray, dt: float
                   ) -> dict[str, tuple[np.ndarray, str]]:
    """The signals a residual may depend on: name -> (values, binning)."""
    return {
        "engine speed": (rpm, "levels"),
        "|u|": (np.abs(u), "quantiles"),
        "sign of u": (np.sign(u), "levels"),
        "speed": (np.abs(speed), "quantiles"),
        "direction changes": (since_reversal(u, dt), "reversal"),
        "time": (t, "uniform"),
    }


def _bins(x: np.ndarray, how: str, mask: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Bin index of every sample and a label per bin."""
    xm = x[mask]
    if how == "levels" or (how == "quantiles" and len(np.unique(np.round(xm, 3))) <= BINS):
        levels = np.unique(np.round(xm, -1 if np.max(np.abs(xm), initial=0) > 50 else 3))
        if len(levels) <= BINS:
            rounded = np.round(x, -1 if np.max(np.abs(xm), initial=0) > 50 else 3)
            return np.searchsorted(levels, rounded).clip(0, len(levels) - 1), [f"{v:g}" for v in levels]
        how = "quantiles"
    if how == "reversal":
        edges = np.array(REVERSAL_EDGES_S)
        labels = [f"{a:g}-{b:g} s after a reversal" for a, b in itertools.pairwise(edges)]
        labels[-1] = f"> {edges[-2]:g} s after a reversal (or none)"
        return np.searchsorted(edges[1:-1], x, side="right"), labels
    if how == "uniform":
        edges = np.linspace(float(xm.min()), float(xm.max()), BINS + 1)
    else:
        edges = np.unique(np.quantile(xm, np.linspace(0, 1, BINS + 1)))
    index = np.searchsorted(edges[1:-1], x, side="right")
    labels = [f"{a:.3g}-{b:.3g}" for a, b in itertools.pairwise(edges)]
    return index, labels


def regime_strengths(z: np.ndarray, signals: dict[str, tuple[np.ndarray, str]], mask: np.ndarray) -> list[dict]:
    """Signals ranked by how much of the normalised residual ``z`` their bin means explain."""
    mean = float(np.mean(z[mask])) if mask.any() else 0.0
    z = z - mean  # a constant relative error is a gain error everywhere, not a regime
    total = float(np.sum(z[mask] ** 2)) or 1.0
    rows = []
    for name, (x, how) in signals.items():
        ok = mask & np.isfinite(x) if how != "reversal" else mask
        if ok.sum() < MIN_SAMPLES:
            continue
        index, labels = _bins(x, how, ok)
        counts = np.bincount(index[ok], minlength=len(labels))
        sums = np.bincount(index[ok], weights=z[ok], minlength=len(labels))
        used = counts > 0
        means = np.divide(sums, counts, out=np.zeros(len(labels)), where=used)
        explained = float(np.sum(counts * means**2)) - float(used.sum() - 1)
        worst = int(np.argmax(np.abs(means) * np.sqrt(counts)))
        rows.append({"signal": name, "strength": round(max(explained, 0.0) / total, 4),
                     "where": labels[worst], "mean_z_where": round(float(means[worst]), 3),
                     "bins": [{"range": lab, "samples": int(c), "mean_z": round(float(mz), 3)}
                              for lab, c, mz in zip(labels, counts, means, strict=True) if c]})
    rows.sort(key=lambda r: -r["strength"])
    return rows


def excitation(u: np.ndarray, rpm: np.ndarray, fit: np.ndarray, holdout: np.ndarray) -> dict[str, dict]:
    """What the log excites, per requirement: {name: {value, need, ok}} (fit and held-out parts)."""
    def count(mask: np.ndarray) -> dict[str, float]:
        um, rm = u[mask], rpm[mask]
        mag = np.abs(um[um != 0])
        return {"reversals": int(reversals(um).sum()),
                "small_u": int(((np.abs(um) > 0) & (np.abs(um) < 0.3)).sum()),
                "large_u": int((np.abs(um) > 0.5).sum()),
                "forward": int((um > 0).sum()), "reverse": int((um < 0).sum()),
                "command_steps": int((np.abs(np.diff(um)) > 0.05).sum()),
                "u_spread": float(np.quantile(mag, 0.9) - np.quantile(mag, 0.1)) if len(mag) > 10 else 0.0,
                "rpm_spread": float(np.ptp(rm)) if len(rm) else 0.0}
    a, b = count(fit), count(holdout)
    needs = {"reversals": 3, "small_u": MIN_SAMPLES, "large_u": MIN_SAMPLES, "forward": MIN_SAMPLES,
             "reverse": MIN_SAMPLES, "command_steps": 5, "u_spread": 0.3, "rpm_spread": 200.0}
    return {k: {"fit": a[k], "holdout": b[k], "need": need,
                "ok": bool(a[k] >= need and b[k] >= (need if k in ("u_spread", "rpm_spread") else min(need, 1)))}
            for k, need in needs.items()}


# which excitation each candidate needs before its parameter can be told from the others
REQUIRES: dict[str, tuple[str, ...]] = {
    "backlash": ("reversals",), "transport_delay": ("command_steps",), "deadzone": ("small_u",),
    "saturation": ("large_u",), "gain_asymmetry": ("forward", "reverse"), "rate_limit": ("command_steps",),
    "command_offset": ("forward", "reverse"), "input_map": ("u_spread",), "gain_vs_engine_speed": ("rpm_spread",),
    "gain_vs_command": ("u_spread",),
}


def not_excited(name: str, checks: dict[str, dict]) -> str | None:
    """Why ``name`` cannot be told apart on this log, or None if it can."""
    missing = [k for k in REQUIRES.get(name, ()) if not checks[k]["ok"]]
    if not missing:
        return None
    return "log not excited enough: " + ", ".join(
        f"{k} {checks[k]['fit']:g} fitting / {checks[k]['holdout']:g} held out (need {checks[k]['need']:g})"
        for k in missing)
