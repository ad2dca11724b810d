"""The closed-loop margin gain that makes the loop oscillate, found by simulation (section 3).

Loop (what we simulate, see docs/paper_analysis.md): one wheel (Table 1) at the paper's test
engine speed of 745 rpm, the full plant (eq. 1 with 0.1 s delay, 8-bit input, position
backlash, single-channel encoder, eq. 3 noise), the unsigned measurement signed by eq. 2,
and the paper's integral feedback in plain unity feedback: C_stiff of eq. 6 (0.16 / (z - 1),
with the feedforward r / (K omega) and anti-windup of Fig. 5) on the full range [-1, 1], no
observer and no mode switching (the core's ``stiff`` variant). The loop gain is scaled by a
factor G: k_i = G * 0.16. The margin gain is the smallest G at which the loop oscillates.

Setpoint: a 1 m/s kick for 3 s, then a hold at a small creep speed (0.1 m/s by default) for
90 s. A limit cycle through the backlash needs the drive to reverse, so it is easiest near
standstill (the Fig. 4 analysis is for zero-mean oscillations); r = 0 itself commands
neutral in the core controller, so the hold is a creep speed. The dependence on the hold
level is reported too (``by_level``).

Detection rule: ``metrics.limit_cycle`` (detrended peak-to-peak of the true speed above
0.15 m/s + 10 % of |r| and at least 4 zero crossings) applied only to the last 30 s of the
hold (settle_s = 60 s), so that what is detected is sustained 60 s after the kick, not a
decaying transient; a gain counts as oscillating when most noise realisations (rows) do.
The margin gain is the smallest grid factor from which every larger factor oscillates. The
limit-cycle frequency is the peak of the spectrum (Hann window, zero padded) of the true
speed over that window at the margin gain, averaged over the realisations.

The same search measures other designs with ``variant``: for ``gap_aware`` the whole
controller runs (gap state, estimates, eq. 5 limits) and G scales its integral gain
(``GapAwareParams.k_i``); the paper's number is the default ``stiff`` loop above.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import ControlParams, EncoderParams, GapAwareParams, WheelParams
from hydrodrive_ros.sim import metrics
from hydrodrive_ros.sim.closed_loop import simulate_closed_loop

KICK_M_S, KICK_S = 1.0, 3.0
HOLD_S, SETTLE_S = 90.0, 60.0
LEVELS_M_S = (0.1, 0.05, 0.2, 0.5)  # the first is the reported margin's hold level


@dataclass
class MarginResult:
    margin_gain: float | None  # factor on eq. 6's 0.16; None: no oscillation on the grid
    limit_cycle_rad_s: float | None
    loop_gain_at_margin: float | None  # K * omega_ref * k_i per sample (1.0 = linear stability limit)
    factors: np.ndarray
    oscillating: np.ndarray  # (factors, levels) bool
    amplitude_m_s: np.ndarray  # (factors, levels): half peak-to-peak of v in the window
    frequency_rad_s: np.ndarray  # (factors, levels)
    levels_m_s: tuple[float, ...]
    example: dict  # t, r, v at the margin gain (first row), for the plot

    def to_json(self) -> dict:
        by_level = {}
        for j, level in enumerate(self.levels_m_s):
            g, f = margin_from_grid(self.factors, self.oscillating[:, j], self.frequency_rad_s[:, j])
            by_level[f"{level:g}"] = {"margin_gain": g, "limit_cycle_rad_s": f}
        return {
            "loop": "wheel + sensor (backlash, abs) + eq. 2 sign, unity feedback with eq. 6 integrator x G, "
                    "feedforward, output [-1, 1], no mode switching",
            "setpoint": f"{KICK_M_S:g} m/s for {KICK_S:g} s, then hold {self.levels_m_s[0]:g} m/s for {HOLD_S:g} s",
            "detection": f"metrics.limit_cycle on the last {HOLD_S - SETTLE_S:g} s of the hold, majority of rows",
            "margin_gain": self.margin_gain,
            "limit_cycle_rad_s": self.limit_cycle_rad_s,
            "loop_gain_at_margin": self.loop_gain_at_margin,
            "factors": self.factors.round(4).tolist(),
            "oscillating": self.oscillating[:, 0].tolist(),
            "amplitude_m_s": self.amplitude_m_s[:, 0].round(4).tolist(),
            "frequency_rad_s": self.frequency_rad_s[:, 0].round(4).tolist(),
            "by_level": by_level,
        }


def margin_from_grid(factors: np.ndarray, oscillating: np.ndarray, frequency: np.ndarray):
    """(margin, frequency): smallest factor from which all larger ones oscillate; (None, None) if none."""
    if not oscillating[-1]:
        return None, None
    first = len(factors) - int(np.argmin(oscillating[::-1])) if not oscillating.all() else 0
    return round(float(factors[first]), 4), round(float(frequency[first]), 4)


def scaled_gains(control: ControlParams, gap_aware: GapAwareParams, variant: str,
                 factor: float) -> tuple[ControlParams, GapAwareParams]:
    """The gains at factor G: eq. 6's k_i x G for both paper modes (the margin loop has no soft
    mode), or gap_aware's k_i x G."""
    if variant == "gap_aware":
        return control, dataclasses.replace(gap_aware, k_i=factor * gap_aware.k_i)
    return dataclasses.replace(control, k_i_stiff=factor * control.k_i_stiff,
                               k_i_soft=factor * control.k_i_stiff), gap_aware


def dominant_frequency(x: np.ndarray, dt: float, pad: int = 16384) -> np.ndarray:
    """Peak of the Hann-windowed, zero-padded spectrum of each column (rad/s), mean removed."""
    x = np.asarray(x, dtype=float)
    x = (x - x.mean(axis=0)) * np.hanning(len(x))[:, np.newaxis]
    spectrum = np.abs(np.fft.rfft(x, n=pad, axis=0))
    spectrum[0] = 0.0
    return np.fft.rfftfreq(pad, dt)[np.argmax(spectrum, axis=0)] * 2.0 * np.pi


def setpoint(levels: Sequence[float], dt: float) -> np.ndarray:
    """Kick then hold, one column per hold level, shape (steps, len(levels))."""
    kick = int(round(KICK_S / dt))
    r = np.empty((kick + int(round(HOLD_S / dt)), len(levels)))
    r[:kick], r[kick:] = KICK_M_S, levels
    return r


def margin_search(
    wheel: WheelParams,
    control: ControlParams,
    *,
    engine_rpm: float = 745.0,
    factors: Sequence[float] | None = None,
    levels: Sequence[float] = LEVELS_M_S,
    realisations: int = 3,
    dt: float = 0.1,
    encoder: EncoderParams | None = None,
    seed: int = 1,
    progress: bool = False,
    variant: str = "stiff",
    gap_aware: GapAwareParams | None = None,
) -> MarginResult:
    """Simulate the loop for every gain factor (levels x realisations as rows of one run)."""
    factors = np.asarray(np.arange(1.0, 3.001, 0.05) if factors is None else factors, dtype=float)
    levels = tuple(float(x) for x in levels)
    r = np.repeat(setpoint(levels, dt), realisations, axis=1)
    window = slice(len(r) - int(round((HOLD_S - SETTLE_S) / dt)), None)
    osc = np.zeros((len(factors), len(levels)), dtype=bool)
    amp = np.zeros((len(factors), len(levels)))
    freq = np.zeros((len(factors), len(levels)))
    example = {}
    results = []
    for i, factor in enumerate(factors):
        if progress:
            print(f"analyze: margin search {i + 1}/{len(factors)} (G = {factor:.2f})", file=sys.stderr, flush=True)
        scaled, tuning = scaled_gains(control, gap_aware or GapAwareParams(), variant, factor)
        res = simulate_closed_loop(r, engine_rpm / 60.0, [wheel] * r.shape[1], scaled, dt=dt, variant=variant,
                                   encoder=encoder, noise=True, seed=seed, gap_aware=tuning)
        found = metrics.limit_cycle(res.r, res.v, dt, settle_s=SETTLE_S).reshape(len(levels), realisations)
        v = res.v[window]
        osc[i] = found.sum(axis=1) * 2 > realisations
        amp[i] = (np.ptp(v, axis=0) / 2.0).reshape(len(levels), realisations).mean(axis=1)
        # the frequency of the rows that oscillate (all rows where none does)
        per_row = dominant_frequency(v, dt).reshape(len(levels), realisations)
        weight = np.where(found.any(axis=1, keepdims=True), found, True)
        freq[i] = (per_row * weight).sum(axis=1) / weight.sum(axis=1)
        results.append(res)
    margin, frequency = margin_from_grid(factors, osc[:, 0], freq[:, 0])
    if margin is not None:
        at = results[int(np.argmin(np.abs(factors - margin)))]
        example = {"factor": margin, "t": at.t, "r": at.r[:, 0], "v": at.v[:, 0], "u": at.u[:, 0]}
    k_i = (gap_aware or GapAwareParams()).k_i if variant == "gap_aware" else control.k_i_stiff
    loop_gain = None if margin is None else round(margin * k_i * wheel.K * control.schedule_rpm / 60.0, 4)
    return MarginResult(margin, frequency, loop_gain, factors, osc, amp, freq, levels, example)
