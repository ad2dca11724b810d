"""Pump stage: from the commanded u to the effective swashplate fraction.

The paper's pump is linear after calibration; the extra effects here (solenoid deadzone,
swashplate rate limit, saturation, reverse/forward gain asymmetry) default to off. They
exist so that a simulated "real" drivetrain can hide them for the discrepancy workflow.
Order follows the hardware: PWM (8 bit) -> solenoid deadzone -> end stop -> swashplate
slew -> flow gain.
"""

from __future__ import annotations

import math

import numpy as np

from hydrodrive_ros.parameters import PlantEffects
from hydrodrive_ros.plant.pwm import quantise


def deadzone(u: np.ndarray, half_width: float) -> np.ndarray:
    """Solenoid dead band: no displacement until |u| exceeds ``half_width``."""
    if half_width <= 0.0:
        return u
    return np.sign(u) * np.maximum(np.abs(u) - half_width, 0.0)


def end_stop(u: np.ndarray, limit: float) -> np.ndarray:
    """Swashplate end stop: the effective |u| never exceeds ``limit``."""
    return u if limit >= 1.0 else np.clip(u, -limit, limit)


def reverse_gain(u: np.ndarray, ratio: float) -> np.ndarray:
    """Flow gain asymmetry: reverse flow is ``ratio`` times the forward flow for the same |u|."""
    return u if ratio == 1.0 else np.where(u < 0.0, ratio * u, u)


def slew_step(previous: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Swashplate rate limit: move from ``previous`` towards ``target`` by at most ``max_step``."""
    return previous + np.clip(target - previous, -max_step, max_step)


class PumpStage:
    """Stateful pump stage for ``n`` pumps stepped every ``dt`` seconds."""

    def __init__(self, effects: PlantEffects, n: int, dt: float) -> None:
        self.effects = effects
        self.max_step = effects.rate_limit * dt
        self.swashplate = np.zeros(n)

    def reset(self) -> None:
        self.swashplate[:] = 0.0

    def step(self, u: np.ndarray) -> np.ndarray:
        """Effective swashplate fraction (before the flow gain asymmetry) for command ``u``."""
        target = self._target(u)
        if math.isfinite(self.max_step):
            self.swashplate = slew_step(self.swashplate, target, self.max_step)
        else:
            self.swashplate = target
        return reverse_gain(self.swashplate, self.effects.reverse_gain_ratio)

    def run(self, u: np.ndarray) -> np.ndarray:
        """The same as calling ``step`` for every row of ``u`` (time on axis 0), faster."""
        target = self._target(u)
        if math.isfinite(self.max_step):
            out = np.empty_like(target)
            for k in range(target.shape[0]):  # the slew limit is a recursion in time
                out[k] = self.swashplate = slew_step(self.swashplate, target[k], self.max_step)
            target = out
        elif len(target):
            self.swashplate = target[-1].copy()
        return reverse_gain(target, self.effects.reverse_gain_ratio)

    def _target(self, u: np.ndarray) -> np.ndarray:
        """Swashplate position the servo aims for: PWM grid, dead band, end stop."""
        return end_stop(deadzone(quantise(u), self.effects.deadzone), self.effects.saturation)
