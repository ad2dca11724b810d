"""Dynamic feedforward: eq. 1 inverted through an internal model, with the ramp's slope as lead.

Method, per wheel and sample (``speed_model`` notation, G = K g_hat with the gain correction):

* **Known slope**: two successive setpoint increments of the same sign, each no steeper than
  ``ramp_slope_max``, make a ramp of slope s (their mean); anything else (a step, the first
  sample of a ramp, a hold) has s = 0. Steps are not extrapolated: a step is not known
  before it happens.
* **Target**: T = r + s * lead. The IAE compares r[k] with the mean speed over (t[k-1], t[k]],
  i.e. with the speed about dt/2 earlier, and the command acts one sample later (the 0.1 s
  transfer delay of eq. 1); for a ramp the model's speed at the next instant must be
  r(t + 1.5 dt) (plus any dead time of the model), which T gives when the model follows
  m[k+1] = a_ff m[k] + (1 - a_ff) T:  lead = dt (1.5 - 0.5 a_ff) / (1 - a_ff) + dead time.
* **Inversion of eq. 1's lag**: the demand c that brings the model from m[k] to that m[k+1]
  is c = (m[k+1] - a m[k]) / (1 - a), the command u_ff = c / (G omega), limited to [lo, hi]
  (the caller's eq. 5 limits: the command never leaves the setpoint's side, so the
  feedforward adds no sign change). a_ff = exp(-dt / ff_time_constant) sets how hard a step
  is taken (0: deadbeat, the model reaches a step in one sample if the limits allow).
* The model is advanced with the limited u_ff, so saturation is remembered, and its interval
  mean is the speed the feedforward expects (``expected``), the integrator's reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.control.speed_model import SpeedModel
from hydrodrive_ros.parameters import GapAwareParams, WheelParams


def follow_pole(time_constant: float, dt: float) -> float:
    """a_ff for the feedforward's time constant (s); 0 for deadbeat."""
    return float(np.exp(-dt / time_constant)) if time_constant > 0.0 else 0.0


def ramp_lead(a_ff: float, dt: float) -> float:
    """s by which the target leads a ramp (see the module docstring), without dead time."""
    return dt * (1.5 - 0.5 * a_ff) / (1.0 - a_ff)


class DynamicFeedforward:
    """Feedforward of ``len(wheels)`` wheels at the controller period ``dt`` (s)."""

    def __init__(self, wheels: Sequence[WheelParams], params: GapAwareParams, dt: float,
                 sample_time: float = 0.1) -> None:
        self.model = SpeedModel(wheels, dt, sample_time)
        self.params, self.dt = params, dt
        n = len(wheels)
        self.r_previous = np.zeros(n)
        self.increment_previous = np.zeros(n)
        self.expected = np.zeros(n)  # m/s the model expects over the interval ending now
        self.slope = np.zeros(n)

    def reset(self, mask: np.ndarray | None = None) -> None:
        index = slice(None) if mask is None else mask
        self.model.reset(mask)
        for state in (self.r_previous, self.increment_previous, self.expected, self.slope):
            state[index] = 0.0

    def known_slope(self, r: np.ndarray) -> np.ndarray:
        """s (m/s^2) of a ramp the setpoint is on, 0 if it is not on one; remembers r."""
        increment = r - self.r_previous
        limit = self.params.ramp_slope_max * self.dt
        ramp = ((increment * self.increment_previous > 0.0) & (np.abs(increment) <= limit)
                & (np.abs(self.increment_previous) <= limit))
        self.slope = np.where(ramp, 0.5 * (increment + self.increment_previous) / self.dt, 0.0)
        self.r_previous, self.increment_previous = r.copy(), increment
        return self.slope

    def command(self, r: np.ndarray, omega: np.ndarray, gain: np.ndarray, lo: np.ndarray,
                hi: np.ndarray, active: np.ndarray) -> np.ndarray:
        """u_ff for setpoint r (m/s) at engine speed omega (rev/s) with gain correction ``gain``,
        limited to [lo, hi]; 0 where not ``active`` (neutral)."""
        a_ff = follow_pole(self.params.ff_time_constant, self.dt)
        lead = ramp_lead(a_ff, self.dt) + self.model.dead * self.dt
        target = r + self.known_slope(r) * lead
        following = a_ff * self.model.speed + (1.0 - a_ff) * target
        demand = self.model.inverse(following)
        scale = self.model.K * gain * omega
        u = np.where(scale > 0.0, demand / np.where(scale > 0.0, scale, 1.0), 0.0)
        u = np.where(active, np.clip(u, lo, hi), 0.0)
        self.expected = self.model.advance(self.model.demand(u, omega, gain))
        return u
