"""Pump stage: from the commanded u to the effective swashplate fraction.

The paper's pump is linear after calibration; the extra effects here (solenoid deadzone,
swashplate rate limit, saturation, reverse/forward gain asymmetry) default to off. They
exist so that a simulated "real" drivetrain can hide them for the discrepancy workflow.
Order follows the hardware: PWM (8 bit) -> solenoid deadzone -> end stop -> static input map
-> gain(|u|) -> swashplate slew -> flow gain (reverse ratio; gain(rpm) at the motor, engine_gain).
The static map and the operating-point gains are how a data-driven discrepancy model file runs
in the plant (PlantEffects); the discrepancy workflow's own model is a separate implementation.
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


def static_map(u: np.ndarray, knots_u: tuple[float, ...], gains: tuple[float, ...]) -> np.ndarray:
    """Static input map: odd, monotone, piecewise linear in |u| through (0, 0), (knots_u[i],
    gains[i] knots_u[i]) and (1, 1); all gains 1 is the identity."""
    if all(g == 1.0 for g in gains):
        return u
    xs = np.array([0.0, *knots_u, 1.0])
    ys = np.maximum.accumulate(np.array([0.0, *(g * x for g, x in zip(gains, knots_u, strict=True)), 1.0]))
    return np.sign(u) * np.interp(np.abs(u), xs, ys)


def polynomial_gain(x: np.ndarray | float, c1: float, c2: float) -> np.ndarray | float:
    """Operating-point gain factor 1 + c1 x + c2 x^2, kept within [0.05, 5]."""
    if c1 == 0.0 and c2 == 0.0:
        return 1.0
    return np.clip(1.0 + c1 * x + c2 * np.square(x), 0.05, 5.0)


def engine_gain(effects: PlantEffects, omega: np.ndarray) -> np.ndarray | float:
    """Flow gain factor at engine speed ``omega`` (rev/s) of the operating-point gain over rpm."""
    return polynomial_gain((60.0 * omega - effects.gain_rpm_ref) / 1000.0, effects.gain_rpm_c1, effects.gain_rpm_c2)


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
        """Swashplate position the servo aims for: PWM grid, dead band, end stop, static map, gain(|u|)."""
        fx = self.effects
        x = static_map(end_stop(deadzone(quantise(u), fx.deadzone), fx.saturation), *fx.map_knots)
        return x * polynomial_gain(np.abs(x), fx.gain_u_c1, fx.gain_u_c2)
