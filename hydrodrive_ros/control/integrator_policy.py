"""Integrator policy of the gap_aware controller: integrate only what the measurement can tell.

Method, per wheel and sample, for the integral feedback x of Fig. 5 (u = u_ff + s x):

* **Valid measurements only**: x integrates only when the gap has been closed for a whole
  sample (``gap_state``: before that the encoder reads the plate, not the wheel), the encoder
  data is fresh, the setpoint is not 0 (neutral) and the wheel travels on the setpoint's side
  (not in the sample after a setpoint reversal, before the model has turned). With the gap
  open the error is known to be false (the encoder reads 0 while the wheel moves), so x is
  frozen.
* **Error against the expected speed**: e = y_ref - y with y_ref the speed the dynamic
  feedforward's model expects over the same interval (``dynamic_feedforward``), not the
  setpoint: the designed transient of a step is not an error, only the plant's deviation from
  the model is. In steady state y_ref = r, the classic integrator.
* **Conditional-integration anti-windup**, as the paper's controller (``feedforward_integral``).
* **Gain schedule** as the paper: the output is scaled by omega_ref / omega and by 1 / g_hat
  (``gain_correction``), so the loop gain K omega s k_i stays at its design value.
* **Reversal**: x holds a correction of the command in the direction of travel (a gain error
  or a dead band both need the opposite correction after a reversal), so it is mirrored
  (x -> -x) when the direction reverses.
"""

from __future__ import annotations

import numpy as np

from hydrodrive_ros.control.feedforward_integral import conditional_integration


class GatedIntegrator:
    """Integral state x of ``n`` wheels (u at omega_ref per unit scale)."""

    def __init__(self, n: int) -> None:
        self.value = np.zeros(n)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.value[slice(None) if mask is None else mask] = 0.0

    def mirror(self, mask: np.ndarray) -> None:
        """Reverse the held correction where the direction of travel reversed."""
        self.value = np.where(mask, -self.value, self.value)

    def update(self, error: np.ndarray, allowed: np.ndarray, unlimited: np.ndarray, lo: np.ndarray,
               hi: np.ndarray, k_i: np.ndarray | float) -> np.ndarray:
        """x + k_i e where ``allowed`` (valid measurement) and not winding up; returns x."""
        error = np.where(allowed, np.nan_to_num(np.asarray(error, dtype=float)), 0.0)
        stepped = conditional_integration(self.value, error, unlimited, lo, hi, k_i)
        self.value = np.where(allowed, stepped, self.value)
        return self.value
