"""Fig. 7: the numerical Bode diagram r -> y of the loop with the three-mode controller.

As in the paper, the diagram is drawn from the simulator's sinusoidal response: setpoints
r = 1 m/s * sin(omega t) on a log grid of frequencies, each frequency one row (a "wheel")
of a single batch closed-loop run of the core (wheel of Table 1, three-mode controller of
eqs. 4-7, full plant with noise, 745 rpm). Each row runs ``settle_periods`` periods (at
least ``settle_s``) before ``periods`` whole periods are analysed: gain and phase are the
first-harmonic ratio Y1 / R1, with y the true wheel speed v (what the paper's external
reference encoder saw); the same is given for the controller's signed measurement.

What is not at the excitation frequency is the residual of the first-harmonic fit: its rms
relative to the fundamental's amplitude (``residual_ratio``) and its dominant frequency
show where the loop does not simply follow the sinusoid (harmonics of the backlash, a limit
cycle of its own).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.analysis.harmonic import first_harmonic, whole_periods
from hydrodrive_ros.analysis.margin import dominant_frequency
from hydrodrive_ros.parameters import ControlParams, EncoderParams, WheelParams
from hydrodrive_ros.sim.closed_loop import simulate_closed_loop


@dataclass
class BodeResult:
    omega_rad_s: np.ndarray
    gain_db: np.ndarray  # true speed v
    phase_deg: np.ndarray
    measured_gain_db: np.ndarray  # the controller's signed measurement
    measured_phase_deg: np.ndarray
    residual_ratio: np.ndarray
    residual_rad_s: np.ndarray
    amplitude_m_s: float
    example: dict  # t, r, v for a few rows, for the plot

    @property
    def peak_rad_s(self) -> float:
        """Excitation frequency of the largest gain (the resonance of the loop)."""
        return float(self.omega_rad_s[int(np.argmax(self.gain_db))])

    def to_json(self) -> dict:
        def finite(values: np.ndarray, digits: int) -> list[float | None]:
            # a sensor that never leaves its gap gives no first harmonic at all: null, not -inf dB
            return [None if not np.isfinite(x) else round(float(x), digits) for x in values]

        return {
            "y": "true wheel speed v (gain_db, phase_deg); measured_*: eq. 2-signed encoder speed",
            "amplitude_m_s": self.amplitude_m_s,
            "omega_rad_s": self.omega_rad_s.round(4).tolist(),
            "gain_db": self.gain_db.round(3).tolist(),
            "phase_deg": self.phase_deg.round(2).tolist(),
            "measured_gain_db": finite(self.measured_gain_db, 3),
            "measured_phase_deg": finite(self.measured_phase_deg, 2),
            "residual_ratio": self.residual_ratio.round(4).tolist(),
            "residual_rad_s": self.residual_rad_s.round(3).tolist(),
            "peak_rad_s": round(self.peak_rad_s, 4),
        }


def bode(
    wheel: WheelParams,
    control: ControlParams,
    *,
    omegas_rad_s: Sequence[float] | None = None,
    amplitude: float = 1.0,
    engine_rpm: float = 745.0,
    periods: int = 4,
    settle_periods: int = 2,
    settle_s: float = 20.0,
    dt: float = 0.1,
    encoder: EncoderParams | None = None,
    seed: int = 2,
    progress: bool = False,
) -> BodeResult:
    omegas = np.asarray(np.logspace(-1, 1, 41) if omegas_rad_s is None else omegas_rad_s, dtype=float)
    period = 2.0 * np.pi / omegas
    durations = np.maximum(settle_periods * period, settle_s) + periods * period
    steps = int(np.ceil(durations.max() / dt)) + 1
    t = np.arange(steps) * dt
    r = amplitude * np.sin(t[:, np.newaxis] * omegas)
    if progress:
        print(f"analyze: Bode, {len(omegas)} frequencies x {steps} steps", file=sys.stderr, flush=True)
    res = simulate_closed_loop(r, engine_rpm / 60.0, [wheel] * len(omegas), control, dt=dt,
                               variant="three_mode", encoder=encoder, noise=True, seed=seed)
    out = {key: np.zeros(len(omegas)) for key in ("g", "p", "mg", "mp", "rr", "rf")}
    for j, omega in enumerate(omegas):
        window = whole_periods(t, omega, periods)
        ref = first_harmonic(r[window, j], t[window], omega)
        true = first_harmonic(res.v[window, j], t[window], omega)
        meas = first_harmonic(res.speed[window, j], t[window], omega)
        out["g"][j], out["p"][j] = _db_deg(true.phasor / ref.phasor)
        out["mg"][j], out["mp"][j] = _db_deg(meas.phasor / ref.phasor)
        out["rr"][j] = true.residual_rms / max(abs(true.phasor) / np.sqrt(2.0), 1e-12)
        basis = res.v[window, j] - true.offset - np.real(true.phasor * np.exp(1j * omega * t[window]))
        out["rf"][j] = dominant_frequency(basis[:, np.newaxis], dt)[0]
    pick = [int(np.argmin(np.abs(omegas - w))) for w in (1.0, 2.6, 5.0)]
    example = {"t": t, "omega_rad_s": omegas[pick], "r": r[:, pick], "v": res.v[:, pick]}
    return BodeResult(omegas, out["g"], _unwrap_deg(out["p"]), out["mg"], _unwrap_deg(out["mp"]),
                      out["rr"], out["rf"], amplitude, example)


def _unwrap_deg(phase: np.ndarray) -> np.ndarray:
    out = phase.copy()
    ok = np.isfinite(phase)
    out[ok] = np.degrees(np.unwrap(np.radians(phase[ok])))
    return out


def _db_deg(ratio: complex) -> tuple[float, float]:
    if abs(ratio) < 1e-9:
        return np.nan, np.nan
    return 20.0 * np.log10(abs(ratio)), float(np.degrees(np.angle(ratio)))
