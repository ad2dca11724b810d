"""8-bit PWM pump command: two proportional solenoids per pump (A forward, B reverse).

u = +1 is duty 255 on solenoid A, u = -1 duty 255 on solenoid B; never both non-zero.
"""

from __future__ import annotations

import numpy as np

PWM_MAX = 255


def saturate(u: np.ndarray | float) -> np.ndarray:
    """Clip a command to the pump's input range [-1, 1]; NaN becomes neutral (0)."""
    return np.clip(np.nan_to_num(np.asarray(u, dtype=float), nan=0.0), -1.0, 1.0)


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
    """The command the pump actually receives: saturated to [-1, 1] on the 8-bit grid."""
    return duties_to_command(*command_to_duties(u))
