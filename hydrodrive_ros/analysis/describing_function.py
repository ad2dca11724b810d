"""Fig. 4: the sensor nonlinearity and its first-harmonic gain against amplitude.

The sensor path of Fig. 1 takes the true wheel speed v (m/s), integrates it to the wheel
position, passes it through the position backlash (the play operator of the core),
differentiates back to speed and takes the absolute value (single-channel encoder). In the
loop the sign comes back from eq. 2; on this open path the ideal sign, sgn v, is used, so
the signed output is sgn(v) |ds/dt|.

For a speed sinusoid v = A sin(omega t) the position amplitude is A / omega, and the play
only lets motion through once the position swing exceeds the gap: the first-harmonic gain
N(A, omega) = Y1 / V1 depends on A / omega, i.e. on the frequency as well as on the
amplitude. That is the paper's point: no describing function N(A) exists for this element.
(For the unsigned output |ds/dt| the first harmonic vanishes by symmetry; ``unsigned`` gives
its mean level instead.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.analysis.harmonic import first_harmonic, whole_periods
from hydrodrive_ros.plant.backlash import play

DEFAULT_DT = 0.01  # s: fine enough for the continuous-time element (the loop samples at 0.1 s)


def sensor_path(v: np.ndarray, dt: float, backlash: float) -> tuple[np.ndarray, np.ndarray]:
    """(signed, unsigned) sensor speed (m/s) for true speeds v (time on axis 0), sample dt s.

    Position starts at 0 with the sensor centred in the gap; speeds are per sample as in the
    core's sample convention (position[k] = position[k-1] + v[k] dt).
    """
    v = np.asarray(v, dtype=float)
    position = np.cumsum(v, axis=0) * dt
    sensor = play(position, backlash, np.zeros(v.shape[1:]))
    unsigned = np.abs(np.diff(sensor, axis=0, prepend=np.zeros((1, *v.shape[1:])))) / dt
    return np.sign(v) * unsigned, unsigned


@dataclass
class DescribingFunction:
    """Complex first-harmonic gain, shape (len(omega_rad_s), len(amplitude_m_s))."""

    amplitude_m_s: np.ndarray
    omega_rad_s: np.ndarray
    backlash_m: float
    gain: np.ndarray
    phase_deg: np.ndarray
    unsigned_mean: np.ndarray  # mean of |ds/dt| over the periods, m/s

    def to_json(self) -> dict:
        return {
            "path": "v -> integrate -> backlash (play) -> differentiate -> abs -> x sgn(v)",
            "backlash_m": self.backlash_m,
            "amplitude_m_s": self.amplitude_m_s.round(5).tolist(),
            "omega_rad_s": self.omega_rad_s.round(5).tolist(),
            "gain": self.gain.round(5).tolist(),
            "phase_deg": self.phase_deg.round(3).tolist(),
            "unsigned_mean_m_s": self.unsigned_mean.round(5).tolist(),
        }


def describing_function(
    amplitudes_m_s: Sequence[float],
    omegas_rad_s: Sequence[float],
    backlash: float,
    *,
    dt: float = DEFAULT_DT,
    periods: int = 4,
    settle_periods: int = 1,
) -> DescribingFunction:
    """N(A, omega) of the sensor path for every amplitude and frequency (all amplitudes of one
    frequency run as columns of one array). The first ``settle_periods`` are skipped so the
    sensor has left its start in the middle of the gap.
    """
    amplitudes = np.asarray(amplitudes_m_s, dtype=float)
    omegas = np.asarray(omegas_rad_s, dtype=float)
    gain = np.zeros((len(omegas), len(amplitudes)))
    phase = np.zeros_like(gain)
    mean = np.zeros_like(gain)
    for i, omega in enumerate(omegas):
        steps = int(np.ceil((periods + settle_periods) * 2.0 * np.pi / omega / dt)) + 1
        t = np.arange(steps) * dt
        v = np.sin(omega * t)[:, np.newaxis] * amplitudes
        signed, unsigned = sensor_path(v, dt, backlash)
        window = whole_periods(t, omega, periods)
        fit_out = first_harmonic(signed[window], t[window], omega)
        fit_in = first_harmonic(v[window], t[window], omega)
        ratio = fit_out.phasor / fit_in.phasor
        gain[i] = np.abs(ratio)
        # no output at all (swing inside the gap): the phase is undefined, reported as 0
        phase[i] = np.where(gain[i] > 1e-9, np.degrees(np.angle(ratio)), 0.0)
        mean[i] = unsigned[window].mean(axis=0)
    return DescribingFunction(amplitudes, omegas, float(backlash), gain, phase, mean)
