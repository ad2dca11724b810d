"""Setpoint profiles (m/s against s) sampled at the controller period.

The paper's Fig. 6 shows the closed loop on ramp-type setpoints (left) and steps (right);
their shapes are in ``config/profiles.yaml``. ``paper_ramp_step`` is the ramps followed by
the steps, the profile the demo and the integration tests drive. A profile of kind ``join``
plays its ``parts`` one after the other (each part's first sample dropped after the first).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hydrodrive_ros.parameters import DEFAULT_CONFIG, ParameterError, read_yaml

PROFILES_FILE = DEFAULT_CONFIG.parent / "profiles.yaml"


def _points(points: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
        raise ParameterError(f"profile points must be a list of at least two [t, value] pairs, got {points!r}")
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ParameterError("profile point times must increase")
    return arr[:, 0], arr[:, 1]


def sample_times(duration: float, dt: float) -> np.ndarray:
    """Sample instants 0, dt, ... up to ``duration`` (s)."""
    return np.arange(int(round(duration / dt)) + 1) * dt


def ramp(points: Sequence[Sequence[float]], dt: float) -> np.ndarray:
    """Piecewise-linear setpoint through ``points`` [[t (s), r (m/s)], ...], sampled every dt."""
    t, r = _points(points)
    return np.interp(sample_times(t[-1] - t[0], dt) + t[0], t, r)


def steps(points: Sequence[Sequence[float]], dt: float) -> np.ndarray:
    """Piecewise-constant setpoint: each value holds from its time until the next point."""
    t, r = _points(points)
    times = sample_times(t[-1] - t[0], dt) + t[0]
    return r[np.searchsorted(t, times + 1e-9, side="right") - 1]


def sine(amplitude: float, omega_rad_s: float, duration: float, dt: float) -> np.ndarray:
    """Sinusoidal setpoint amplitude * sin(omega t) (m/s), as for the paper's Fig. 7."""
    return amplitude * np.sin(omega_rad_s * sample_times(duration, dt))


def _spec(document, name: str, path) -> dict:
    if name not in document:
        raise ParameterError(f"{path}: no profile named {name!r} (have: {', '.join(document)}, paper_ramp_step)")
    return document[name]


def twist(points: Sequence[Sequence[float]], dt: float) -> np.ndarray:
    """Piecewise-linear body twist through [[t (s), vx, vy (m/s), wz (rad/s)], ...]: (samples, 3)."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4 or len(arr) < 2:
        raise ParameterError(f"twist profile points must be [t, vx, vy, wz] rows, at least two, got {points!r}")
    t = _points(arr[:, :2])[0]
    times = sample_times(t[-1] - t[0], dt) + t[0]
    return np.column_stack([np.interp(times, t, arr[:, j]) for j in (1, 2, 3)])


def load_twist(name: str, dt: float, path: str | Path = PROFILES_FILE) -> np.ndarray:
    """A named twist profile (``kind: twist``) from ``config/profiles.yaml``: (samples, 3) vx, vy, wz."""
    spec = _spec(read_yaml(path), name, path)
    if spec.get("kind") != "twist":
        raise ParameterError(f"{path}: {name} is not a twist profile (kind: twist)")
    return twist(spec["points"], dt)


def load(name: str, dt: float, path: str | Path = PROFILES_FILE) -> np.ndarray:
    """A named profile from ``config/profiles.yaml``; ``paper_ramp_step`` joins ramp and steps."""
    document = read_yaml(path)
    if name == "paper_ramp_step":
        first, second = load("paper_ramp", dt, path), load("paper_steps", dt, path)
        return np.concatenate([first, second[1:]])
    spec = _spec(document, name, path)
    if spec.get("kind") == "join":
        names = spec.get("parts") or []
        if not names or name in names:
            raise ParameterError(f"{path}: {name}.parts must name other profiles")
        parts = [load(part, dt, path) for part in names]
        return np.concatenate([parts[0], *(p[1:] for p in parts[1:])])
    kinds = {"ramp": ramp, "steps": steps}
    if spec.get("kind") == "twist":
        raise ParameterError(f"{path}: {name} is a twist profile: use ./run demo --cmd-vel {name}")
    if spec.get("kind") not in kinds:
        raise ParameterError(f"{path}: {name}.kind must be one of {sorted([*kinds, 'join'])}")
    return kinds[spec["kind"]](spec["points"], dt)
