"""Typed, validated parameter sets loaded from ``config/*.yaml``.

Units used everywhere in hydrodrive_ros:

* pump command ``u`` is dimensionless in [-1, 1] (swashplate fraction);
* engine speed ``omega`` is in rev/s (rpm / 60);
* wheel speed in m/s, wheel position and backlash in m of wheel travel
  (Table 1's 0.72 m is about 55 degrees of a 4.7 m wheel);
* ``K`` is in m per engine revolution, so ``K * u * omega`` is a speed in m/s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import yaml

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "config" / "hydrodrive.yaml"


class ParameterError(ValueError):
    """A parameter is missing, unknown or outside its allowed range."""


@dataclass(frozen=True)
class Bound:
    """Allowed range of one parameter; ``open_lo``/``open_hi`` exclude the end point."""

    lo: float = -math.inf
    hi: float = math.inf
    open_lo: bool = False
    open_hi: bool = False

    def contains(self, value: float) -> bool:
        if math.isnan(value):
            return False
        above = value > self.lo if self.open_lo else value >= self.lo
        below = value < self.hi if self.open_hi else value <= self.hi
        return above and below

    def describe(self) -> str:
        left = "(" if self.open_lo else "["
        right = ")" if self.open_hi else "]"
        return f"{left}{self.lo:g}, {self.hi:g}{right}"


def check(key: str, value: Any, bound: Bound) -> float:
    """Return ``value`` as float or raise ParameterError naming ``key`` and the range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{key}: expected a number in {bound.describe()}, got {value!r}")
    if not bound.contains(float(value)):
        raise ParameterError(f"{key}: {value!r} is outside the allowed range {bound.describe()}")
    return float(value)


def _build(cls, data: Mapping[str, Any], where: str, bounds: Mapping[str, Bound]):
    """Construct dataclass ``cls`` from ``data``, validating every field against ``bounds``."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}: expected a mapping, got {data!r}")
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ParameterError(f"{where}.{unknown[0]}: unknown key (known: {', '.join(sorted(names))})")
    values = {}
    for f in fields(cls):
        if f.name in data:
            values[f.name] = check(f"{where}.{f.name}", data[f.name], bounds[f.name])
    missing = [f.name for f in fields(cls)
               if f.name not in data and f.default is MISSING and f.default_factory is MISSING]
    if missing:
        raise ParameterError(f"{where}: missing key(s) {', '.join(missing)}")
    return cls(**values)


class Validated:
    """Mixin for parameter dataclasses: ``from_mapping`` validates against ``BOUNDS``."""

    BOUNDS: ClassVar[dict[str, Bound]] = {}

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str):
        return _build(cls, data, where, cls.BOUNDS)


@dataclass(frozen=True)
class WheelParams(Validated):
    """Model of one pump-motor-sensor chain (Table 1 plus delay and eq. 3 noise).

    K: static gain, m per engine rev; a: pole of eq. 1 at the 0.1 s sample time;
    backlash: sensor position backlash, m of wheel travel; delay: total transfer delay, s;
    k_noise: relative speed-noise standard deviation of eq. 3.
    """

    K: float
    a: float
    backlash: float
    delay: float = 0.1
    k_noise: float = 0.039

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "K": Bound(0.0, 10.0, open_lo=True),
        "a": Bound(0.0, 1.0, open_lo=True, open_hi=True),
        "backlash": Bound(0.0, 10.0),
        "delay": Bound(0.0, 2.0),
        "k_noise": Bound(0.0, 1.0),
    }

    def dead_steps(self, dt: float, sample_time: float) -> int:
        """Pure dead time in steps of ``dt`` s: the transfer delay less the one sample of eq. 1.

        eq. 1 with the paper's 0.1 s delay, v[k] = a v[k-1] + K (1-a) omega[k-1] u[k-1],
        lets a command act on the very next sample, so only ``delay - sample_time`` is dead.
        """
        return max(0, int(round((self.delay - sample_time) / dt)))


@dataclass(frozen=True)
class PlantEffects(Validated):
    """Effects a real drivetrain may have beyond the paper's model (all off by default).

    deadzone: solenoid dead band, half-width in command units; saturation: largest
    effective |u|; reverse_gain_ratio: reverse / forward flow gain; rate_limit: swashplate
    slew limit in command units per s (inf = none).

    The data-driven effects a discrepancy run may add to a model file (data/effects.py FAMILIES):
    a static input map (odd, monotone, piecewise linear through (map_u_i, map_g_i map_u_i) and
    (1, 1); all map_g_i = 1: off) and operating-point gains K (1 + c1 x + c2 x^2) with
    x = (rpm - gain_rpm_ref) / 1000 (gain_rpm_*) or x = |u| (gain_u_*).
    """

    deadzone: float = 0.0
    saturation: float = 1.0
    reverse_gain_ratio: float = 1.0
    rate_limit: float = math.inf
    map_u1: float = 0.2
    map_u2: float = 0.4
    map_u3: float = 0.6
    map_u4: float = 0.8
    map_g1: float = 1.0
    map_g2: float = 1.0
    map_g3: float = 1.0
    map_g4: float = 1.0
    gain_rpm_c1: float = 0.0
    gain_rpm_c2: float = 0.0
    gain_rpm_ref: float = 1500.0
    gain_u_c1: float = 0.0
    gain_u_c2: float = 0.0

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "deadzone": Bound(0.0, 1.0, open_hi=True),
        "saturation": Bound(0.0, 1.0, open_lo=True),
        "reverse_gain_ratio": Bound(0.0, 5.0, open_lo=True),
        "rate_limit": Bound(0.0, math.inf, open_lo=True),
        **{f"map_u{i}": Bound(0.0, 1.0, open_lo=True, open_hi=True) for i in range(1, 5)},
        **{f"map_g{i}": Bound(0.0, 10.0, open_lo=True) for i in range(1, 5)},
        "gain_rpm_c1": Bound(-5.0, 5.0), "gain_rpm_c2": Bound(-5.0, 5.0),
        "gain_rpm_ref": Bound(0.0, 10000.0, open_lo=True),
        "gain_u_c1": Bound(-5.0, 5.0), "gain_u_c2": Bound(-5.0, 5.0),
    }

    @property
    def map_knots(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(|u| at the knots, gain u_eff / u there) of the static input map."""
        return ((self.map_u1, self.map_u2, self.map_u3, self.map_u4),
                (self.map_g1, self.map_g2, self.map_g3, self.map_g4))

    @property
    def any(self) -> bool:
        return self != PlantEffects()


@dataclass(frozen=True)
class EncoderParams(Validated):
    """Single-channel incremental encoder: pulses per wheel rev and rolling circumference (m)."""

    pulses_per_rev: float = 2500.0
    wheel_circumference: float = 4.7

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "pulses_per_rev": Bound(1.0, 1e6),
        "wheel_circumference": Bound(0.0, 100.0, open_lo=True),
    }

    @property
    def pulse_length(self) -> float:
        """Wheel travel per pulse, m (1.88 mm for the paper's tractor)."""
        return self.wheel_circumference / self.pulses_per_rev


@dataclass(frozen=True)
class ControlParams(Validated):
    """Gains of Fig. 5 / eqs. 5-7: integral gains (u per m/s per sample) and epsilon.

    schedule_rpm: engine speed (rpm) at which the integral gains hold as given; the feedback
    is scaled by schedule_rpm / rpm like the feedforward (see feedforward_integral).
    """

    k_i_stiff: float = 0.16
    k_i_soft: float = 0.04
    epsilon: float = 0.005
    schedule_rpm: float = 745.0

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "k_i_stiff": Bound(0.0, 10.0),
        "k_i_soft": Bound(0.0, 10.0),
        "epsilon": Bound(0.0, 0.5),
        "schedule_rpm": Bound(0.0, 10000.0, open_lo=True),
    }


@dataclass(frozen=True)
class EngineParams(Validated):
    """Engine speed range (rpm) used for plausibility checks and profiles."""

    idle_rpm: float = 740.0
    max_rpm: float = 2500.0

    BOUNDS: ClassVar[dict[str, Bound]] = {
        "idle_rpm": Bound(0.0, 10000.0, open_lo=True),
        "max_rpm": Bound(0.0, 10000.0, open_lo=True),
    }


@dataclass(frozen=True)
class SystemConfig:
    """Everything the core needs: sample time (s), wheels by name, encoder, control gains."""

    sample_time: float
    wheels: dict[str, WheelParams]
    encoder: EncoderParams = field(default_factory=EncoderParams)
    control: ControlParams = field(default_factory=ControlParams)
    engine: EngineParams = field(default_factory=EngineParams)

    @property
    def wheel_names(self) -> list[str]:
        return list(self.wheels)

    @property
    def wheel_list(self) -> list[WheelParams]:
        return list(self.wheels.values())


def shared_section(document: Mapping[str, Any]) -> Mapping[str, Any]:
    """The ``/**: ros__parameters:`` section of a ROS 2 params file (or the document itself)."""
    section = document.get("/**", document)
    return section.get("ros__parameters", section)


def system_from_mapping(data: Mapping[str, Any], where: str = "") -> SystemConfig:
    """Build a SystemConfig from the shared section of ``config/hydrodrive.yaml``."""
    prefix = f"{where}:" if where else ""
    sample_time = check(f"{prefix}sample_time", data.get("sample_time"), Bound(0.0, 10.0, open_lo=True))
    names = data.get("wheel_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ParameterError(f"{prefix}wheel_names: expected a non-empty list of names, got {names!r}")
    wheels = {}
    for name in names:
        if name not in data:
            raise ParameterError(f"{prefix}{name}: wheel listed in wheel_names has no parameters")
        wheels[name] = WheelParams.from_mapping(data[name], f"{prefix}{name}")
    return SystemConfig(
        sample_time=sample_time,
        wheels=wheels,
        encoder=EncoderParams.from_mapping(data.get("encoder", {}), f"{prefix}encoder"),
        control=ControlParams.from_mapping(data.get("control", {}), f"{prefix}control"),
        engine=EngineParams.from_mapping(data.get("engine", {}), f"{prefix}engine"),
    )


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file; a syntax error becomes a ParameterError naming the file."""
    path = Path(path)
    try:
        with path.open() as fh:
            return yaml.safe_load(fh)
    except FileNotFoundError as exc:
        raise ParameterError(f"{path}: file not found") from exc
    except yaml.YAMLError as exc:
        raise ParameterError(f"{path}: not valid YAML: {exc}") from exc


def load_system(path: str | Path = DEFAULT_CONFIG) -> SystemConfig:
    """Load and validate ``config/hydrodrive.yaml`` (or another file of that shape)."""
    document = read_yaml(path)
    if not isinstance(document, Mapping):
        raise ParameterError(f"{path}: expected a mapping at the top level")
    return system_from_mapping(shared_section(document), str(path))


@dataclass(frozen=True)
class WheelModel:
    """A model file (identification / discrepancy output): wheel parameters plus added effects."""

    wheel: WheelParams
    effects: dict[str, float] = field(default_factory=dict)

    def to_mapping(self) -> dict[str, float]:
        out = {f.name: float(getattr(self.wheel, f.name)) for f in fields(WheelParams)}
        out.update({k: float(v) for k, v in self.effects.items()})
        return out


def model_from_mapping(data: Mapping[str, Any], where: str, effect_keys: frozenset[str]) -> WheelModel:
    """Split a model mapping into WheelParams and effect parameters whose keys are ``effect_keys``."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"{where}: expected a mapping of model parameters")
    base_keys = {f.name for f in fields(WheelParams)}
    unknown = sorted(set(data) - base_keys - set(effect_keys))
    if unknown:
        raise ParameterError(f"{where}.{unknown[0]}: unknown model key")
    wheel = WheelParams.from_mapping({k: v for k, v in data.items() if k in base_keys}, where)
    effects = {k: check(f"{where}.{k}", v, Bound()) for k, v in data.items() if k in effect_keys}
    return WheelModel(wheel, effects)
