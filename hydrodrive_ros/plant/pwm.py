"""8-bit PWM pump command: two proportional solenoids per pump (A forward, B reverse).

u = +1 is duty 255 on solenoid A, u = -1 duty 255 on solenoid B; never both non-zero.
"""

from __future__ import annotations

import numpy as np

PWM_MAX = 255


def saturate(u: np.ndarray | float) -> np.ndarray:
    """Clip a command to the pump's input range [-1, 1]; NaN becomes neutral (0)."""
    u = np.clip(np.asarray(u, dtype=float), -1.0, 1.0)  # clip keeps NaN, maps +-inf to +-1
    nan = np.isnan(u)
    return np.where(nan, 0.0, u) if nan.any() else u


def command_to_duties(u: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Saturate and quantise ``u`` to the two solenoid duties (integers 0..255)."""
    u = saturate(u)
    duty = np.rint(np.abs(u) * PWM_MAX).astype(np.int64)
    forward = u > 0
    return np.where(forward, duty, 0), np.where(forward, 0, duty)


def duties_to_command(duty_a: np.ndarray | int, duty_b: np.ndarray | int) -> np.ndarray:
    """The command a pair of duties realises; NaN where both solenoids are energised."""
    duty_a = np.asarray(duty_a, dtype=float)
    duty_b = np.asarray(duty_b, dtype=float)
    u = (duty_a - duty_b) / PWM_MAX
    return np.where((duty_a > 0) & (duty_b > 0), np.nan, u)


def quantise(u: np.ndarray | float) -> np.ndarray:
    """The command the pump actually receives: saturated to [-1, 1] on the 8-bit grid.

    The same value as ``duties_to_command(*command_to_duties(u))`` (rint is symmetric, so
    rounding u * 255 equals the signed rounded duty), in three array passes; the batch
    simulator quantises millions of commands at a time.
    """
    q = np.multiply(u, PWM_MAX, dtype=float)
    if q.ndim == 0:
        return duties_to_command(*command_to_duties(u))
    np.clip(q, -PWM_MAX, PWM_MAX, out=q)  # saturate: the same as clipping u to [-1, 1] first
    if np.isnan(q.sum()):  # after the clip only NaN makes the sum NaN
        q[np.isnan(q)] = 0.0
    np.rint(q, out=q)
    q /= PWM_MAX
    q += 0.0  # -0.0 (a small negative u rounded to duty 0) becomes the neutral 0.0
    return q
