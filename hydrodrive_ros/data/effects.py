"""Candidate model augmentations and the 0.1 s batch model the data workflows fit.

This is the workflows' own model of the drivetrain, deliberately separate from the truth
simulator's effect chain in hydrodrive_ros/plant/pump.py (so that a test that hides an effect in the
plant and finds it here is not checking code against itself). The physics is the paper's
Fig. 1 built from the core: eq. 1 from drive.FirstOrderLag, the sensor play from backlash.play,
plus named command-side effects:

    u --8-bit PWM grid--> --offset--> --deadzone--> --saturation--> --rate limit--> --reverse gain--> u_eff
    v[k] = (eq. 1 of u_eff * omega)[k - d],  d = delay / dt   (d = 1: the paper's 0.1 s)
    p = cumsum(v) dt,  s = play(p, backlash),  y_hat[k] = |s[k] - s[k-1]| / dt  (unsigned)

Every parameter is a column: a batch of m parameter sets is simulated in one pass (time on
axis 0, candidates on axis 1), which is what makes grid searches cheap.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import Bound, ParameterError, WheelModel, WheelParams, check, model_from_mapping
from hydrodrive_ros.plant.backlash import play
from hydrodrive_ros.plant.drive import FirstOrderLag
from hydrodrive_ros.plant.pwm import quantise

BASE_KEYS = ("K", "a", "backlash", "delay", "k_noise")


@dataclass(frozen=True)
class ParamSpec:
    """One fitted parameter: search range, neutral (effect-off) value, grid step, log scale."""

    name: str
    lo: float
    hi: float
    neutral: float
    unit: str
    step: float | None = None  # discrete grid (e.g. the delay in whole samples)
    log: bool = False  # search on a log scale (parameters spanning decades)


@dataclass(frozen=True)
class Effect:
    """A named, physically meaningful augmentation of the model."""

    name: str
    params: tuple[ParamSpec, ...]
    meaning: str

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)


EFFECTS: dict[str, Effect] = {e.name: e for e in (
    Effect("backlash", (ParamSpec("backlash", 0.0, 2.0, 0.0, "m"),),
           "position play between wheel and encoder: the sensor stands still after a reversal"),
    Effect("transport_delay", (ParamSpec("delay", 0.0, 1.2, 0.1, "s", step=0.1),),
           "total transfer delay from command to wheel speed (0.1 s is eq. 1's one sample)"),
    Effect("deadzone", (ParamSpec("deadzone", 0.0, 0.3, 0.0, "command units"),),
           "solenoid dead band: no flow until |u| exceeds the half-width"),
    Effect("saturation", (ParamSpec("saturation", 0.3, 1.0, 1.0, "command units"),),
           "swashplate end stop: the effective |u| is limited"),
    Effect("gain_asymmetry", (ParamSpec("reverse_gain_ratio", 0.5, 1.5, 1.0, "ratio"),),
           "reverse flow gain differs from forward gain (ratio reverse / forward)"),
    Effect("rate_limit", (ParamSpec("rate_limit", 0.1, 50.0, math.inf, "command units/s", log=True),),
           "swashplate slew limit: the effective command moves at most this fast"),
    Effect("command_offset", (ParamSpec("u_offset", -0.1, 0.1, 0.0, "command units"),),
           "pump zero is off: the effective command is u + u_offset"),
)}

EFFECT_KEYS = frozenset(k for e in EFFECTS.values() for k in e.keys if k not in BASE_KEYS)
NEUTRAL = {"deadzone": 0.0, "saturation": 1.0, "reverse_gain_ratio": 1.0, "rate_limit": math.inf, "u_offset": 0.0}
SPECS = {p.name: p for e in EFFECTS.values() for p in e.params}


def model_params(model: WheelModel) -> dict[str, float]:
    """Every parameter of the batch model for ``model`` (effects not in it are neutral)."""
    out = {k: float(getattr(model.wheel, k)) for k in BASE_KEYS}
    out.update(NEUTRAL)
    out.update(model.effects)
    return out


def to_model(params: Mapping[str, float]) -> WheelModel:
    """WheelModel of a parameter mapping; effects at their neutral value are left out."""
    wheel = WheelParams(**{k: float(params[k]) for k in BASE_KEYS})
    effects = {k: float(params[k]) for k in sorted(EFFECT_KEYS)
               if k in params and float(params[k]) != NEUTRAL[k]}
    return WheelModel(wheel, effects)


def model_from_file_mapping(data: Mapping, where: str) -> WheelModel:
    """Validate a model-file mapping (base keys + effect keys) into a WheelModel."""
    model = model_from_mapping(data, where, EFFECT_KEYS)
    for key, value in model.effects.items():
        spec = SPECS[key]
        bound = Bound(0.0, math.inf, open_lo=True) if key == "rate_limit" else Bound(
            min(spec.lo, spec.neutral), max(spec.hi, spec.neutral))
        check(f"{where}.{key}", value, bound)
    return model


def columns(param_sets: Sequence[Mapping[str, float]]) -> dict[str, np.ndarray]:
    """Stack parameter mappings into column arrays (one entry per parameter set)."""
    keys = (*BASE_KEYS, *NEUTRAL)
    return {k: np.array([float(p.get(k, NEUTRAL.get(k, 0.0))) for p in param_sets]) for k in keys}


def _rate_limited(target: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
    """Slew-limited copy of ``target`` (steps, m), starting from 0; inf rate = no limit."""
    cols = np.flatnonzero(np.isfinite(rate))
    if not len(cols):
        return target
    max_step = rate[cols] * dt
    limited = target[:, cols]
    out = np.empty_like(limited)
    state = np.zeros(len(cols))
    for k in range(limited.shape[0]):  # the slew limit is a recursion in time
        state = state + np.minimum(np.maximum(limited[k] - state, -max_step), max_step)
        out[k] = state
    target = target.copy()
    target[:, cols] = out
    return target


def effective_command(u: np.ndarray, p: Mapping[str, np.ndarray], dt: float) -> np.ndarray:
    """The command-side chain for commands ``u`` (steps,) and m parameter columns -> (steps, m)."""
    # the bus carries the command on the 8-bit PWM grid (pwm.py), whatever the pump does with it
    x = quantise(u)[:, np.newaxis] + p["u_offset"][np.newaxis, :]
    x = np.sign(x) * np.maximum(np.abs(x) - p["deadzone"][np.newaxis, :], 0.0)
    sat = p["saturation"][np.newaxis, :]
    x = np.minimum(np.maximum(x, -sat), sat)
    x = _rate_limited(x, p["rate_limit"], dt)
    return np.where(x < 0.0, p["reverse_gain_ratio"][np.newaxis, :] * x, x)


@dataclass
class Prediction:
    """Model outputs (steps, m): signed wheel speed v (m/s) and unsigned encoder speed y (m/s)."""

    v: np.ndarray
    y: np.ndarray


def wheel_speed(u: np.ndarray, omega: np.ndarray, p: Mapping[str, np.ndarray], dt: float) -> np.ndarray:
    """Signed wheel speed (steps, m): eq. 1 (drive.FirstOrderLag) of u_eff * omega, delayed.

    The delay d = delay / dt whole samples includes eq. 1's one sample, so d = 1 gives the
    core convention v[k] = a v[k-1] + K (1-a) omega[k-1] u[k-1].
    """
    m = len(p["K"])
    x = effective_command(u, p, dt) * omega[:, np.newaxis]
    z = FirstOrderLag(p["K"], p["a"], m).run(x)
    d = np.rint(p["delay"] / dt).astype(int)
    n = len(u)
    if np.all(d == d[0]):
        v = np.zeros_like(z)
        if d[0] < n:
            v[d[0]:] = z[:n - d[0]]
        return v
    padded = np.concatenate([np.zeros((int(d.max()), m)), z], axis=0)
    rows = np.arange(n)[:, np.newaxis] + (d.max() - d)[np.newaxis, :]
    return np.take_along_axis(padded, rows, axis=0)


def simulate(u: np.ndarray, omega: np.ndarray, p: Mapping[str, np.ndarray], dt: float = 0.1,
             *, sensor: bool = True) -> Prediction:
    """Simulate m parameter columns on one contiguous stretch of commands ``u`` and ``omega`` (rev/s).

    Starts at rest with the sensor centred in the gap (like the core plant). ``sensor=False``
    skips the backlash (y = |v|), for fits restricted to samples where the gap is closed.
    """
    u = np.asarray(u, dtype=float)
    omega = np.asarray(omega, dtype=float)
    v = wheel_speed(u, omega, p, dt)
    if not sensor:
        return Prediction(v, np.abs(v))
    position = np.cumsum(v, axis=0) * dt
    s = play(position, p["backlash"], np.zeros(v.shape[1]))
    y = np.abs(np.diff(s, axis=0, prepend=np.zeros((1, v.shape[1])))) / dt
    return Prediction(v, y)


def simulate_parts(u: np.ndarray, omega: np.ndarray, parts: Sequence[tuple[int, int]],
                   p: Mapping[str, np.ndarray], dt: float = 0.1, *, sensor: bool = True) -> Prediction:
    """:func:`simulate` restarted at each contiguous part; rows outside the parts are 0."""
    m = len(p["K"])
    v = np.zeros((len(u), m))
    y = np.zeros((len(u), m))
    for a, b in parts:
        pred = simulate(u[a:b], omega[a:b], p, dt, sensor=sensor)
        v[a:b], y[a:b] = pred.v, pred.y
    return Prediction(v, y)


def check_effect_names(names: Sequence[str], where: str) -> list[str]:
    """Validate a list of effect names (CLI ``--candidates``)."""
    for name in names:
        if name not in EFFECTS:
            raise ParameterError(f"{where}: unknown effect {name!r} (known: {', '.join(EFFECTS)})")
    return list(names)
