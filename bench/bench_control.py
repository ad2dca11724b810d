"""Wheel-speed controllers side by side: every variant on issue 8's grid, its extra cases and a held-out grid.

Setup (issue 8): the controller keeps one Table 1 wheel (the model it is given) while the plant
varies over a grid of gain K (factor on Table 1), backlash (m) and engine speed (rpm); the plant
is stepped at 0.01 s like plant_sim (``substeps`` 10), eq. 3 noise on, one seed per grid. All
cases of a grid run as the "wheels" of one simulation per variant (plant and controller are
vectorised over wheels), so one noise stream serves all cases.

Per case: IAE of the true speed (m, ``metrics.iae``), limit cycle (``metrics.limit_cycle``),
command sign changes (``metrics.sign_changes``) and the worst step overshoot
(``metrics.step_overshoot``: steps >= 0.5 m/s to a non-zero setpoint, largest excursion past
the new setpoint as a fraction of the step; reported in %).

Grids:

* ``grid``: issue 8's 27 cases, K x {0.8, 1.0, 1.2}, backlash {0.5, 0.7, 0.9} m, engine
  {745, 1500, 2500} rpm, profile ``paper_ramp_step``, seed 0, controller on Table 1 wheel 1;
  extra cases: engine 745 -> 2500 rpm over 10 s while holding 1 m/s, and a hidden dead band
  0.05 plus 0.1 s extra delay (``paper_ramp_step`` at 1500 rpm).
* ``heldout``: chosen here, never tuned on: K x {0.85, 0.95, 1.15}, backlash {0.35, 0.6,
  1.05} m, engine {900, 1800, 2200} rpm, profile ``heldout_ramp_step`` (other slopes and step
  sizes, 5 sign changes), seed 7, controller on Table 1 wheel 3; extras: engine 2200 -> 900 rpm
  over 8 s while holding -1.5 m/s, dead band 0.08 plus 0.05 s extra delay at 1800 rpm.

Targets for ``gap_aware`` (issue 8, the same on both grids): mean IAE <= 50 % of
``three_mode``'s; no case worse than ``three_mode`` by more than 2 %; no limit cycle (extras
included); worst step overshoot <= 10 % at nominal K and <= 25 % over the grid; command sign
changes equal to the setpoint's in every case; margin gain (``analysis.margin.margin_search``
with the whole gap_aware controller, G on its integral gain) >= 2.0. Backlash estimate
(issue 8): from the configured backlash to within 10 % of the plant's after 5 reversals,
measured on a reversing profile with plants 0.5 and 0.9 m (0.35 and 1.05 m held out).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hydrodrive_ros.analysis.margin import margin_search
from hydrodrive_ros.control.wheel_controller import VARIANTS, WheelSpeedController
from hydrodrive_ros.parameters import PlantEffects, SystemConfig, WheelParams, load_system
from hydrodrive_ros.plant.encoder import speed_from_pulses
from hydrodrive_ros.plant.wheel_plant import Plant
from hydrodrive_ros.sim import metrics, profiles
from hydrodrive_ros.sim.closed_loop import ClosedLoopResult, simulate_closed_loop

TITLE = "control: every variant on issue 8's grid, extra cases and a held-out grid (targets for gap_aware)"

DT, SUBSTEPS = 0.1, 10  # controller period (s); plant at 0.01 s like plant_sim
BASELINE, CANDIDATE = "three_mode", "gap_aware"
IAE_RATIO_MAX, CASE_WORSE_MAX = 0.5, 0.02
OVERSHOOT_NOMINAL_MAX, OVERSHOOT_ALL_MAX = 0.10, 0.25
MARGIN_MIN = 2.0
BACKLASH_TOLERANCE, BACKLASH_REVERSALS = 0.10, 5
MARGIN_LOOP_GAIN_MAX = 2.5  # the margin search runs G up to this loop gain K omega_ref k_i G


@dataclass(frozen=True)
class Extra:
    """A case beyond the grid: plant wheel changes, hidden effects, setpoint and engine speed over time."""

    name: str
    description: str
    setpoint: Callable[[], np.ndarray]
    engine_rpm: Callable[[int], np.ndarray]
    deadzone: float = 0.0
    extra_delay: float = 0.0


@dataclass(frozen=True)
class Grid:
    name: str
    wheel: int  # Table 1 wheel (index) the controller is given; the plant starts from it too
    k_factors: tuple[float, ...]
    backlash_m: tuple[float, ...]
    engine_rpm: tuple[float, ...]
    profile: str
    seed: int
    extras: tuple[Extra, ...] = field(default_factory=tuple)
    backlash_plants_m: tuple[float, ...] = ()
    margin_seed: int = 1
    nominal_k: float = 1.0  # the K factor whose cases count as "nominal K" for the overshoot target

    def cases(self) -> list[tuple[float, float, float]]:
        return list(itertools.product(self.k_factors, self.backlash_m, self.engine_rpm))


def hold_then_ramp(level: float, rpm_from: float, rpm_to: float, ramp_s: float) -> tuple[Callable, Callable]:
    """Setpoint: 0 for 1 s, then a step to ``level`` held 40 s; engine: ``rpm_from`` until 10 s,
    a linear ramp to ``rpm_to`` over ``ramp_s``, then held."""
    steps = int(round(41.0 / DT)) + 1
    t = np.arange(steps) * DT

    def setpoint() -> np.ndarray:
        return np.where(t >= 1.0, level, 0.0)

    def engine(n: int) -> np.ndarray:
        return np.interp(np.arange(n) * DT, [0.0, 10.0, 10.0 + ramp_s], [rpm_from, rpm_from, rpm_to])

    return setpoint, engine


def _profile(name: str) -> Callable[[], np.ndarray]:
    return lambda: profiles.load(name, DT)


def _constant(rpm: float) -> Callable[[int], np.ndarray]:
    return lambda n: np.full(n, rpm)


GRID = Grid(
    "grid", wheel=0, k_factors=(0.8, 1.0, 1.2), backlash_m=(0.5, 0.7, 0.9), engine_rpm=(745.0, 1500.0, 2500.0),
    profile="paper_ramp_step", seed=0, backlash_plants_m=(0.5, 0.9), margin_seed=1,
    extras=(
        Extra("engine_ramp", "engine 745 -> 2500 rpm over 10 s while holding 1 m/s",
              *hold_then_ramp(1.0, 745.0, 2500.0, 10.0)),
        Extra("deadzone_delay", "hidden dead band 0.05 + 0.1 s extra delay, paper_ramp_step at 1500 rpm",
              _profile("paper_ramp_step"), _constant(1500.0), deadzone=0.05, extra_delay=0.1),
    ))
HELDOUT = Grid(
    "heldout", wheel=2, k_factors=(0.85, 0.95, 1.15), backlash_m=(0.35, 0.6, 1.05), engine_rpm=(900.0, 1800.0, 2200.0),
    profile="heldout_ramp_step", seed=7, backlash_plants_m=(0.35, 1.05), margin_seed=5, nominal_k=0.95,
    extras=(
        Extra("engine_ramp", "engine 2200 -> 900 rpm over 8 s while holding -1.5 m/s",
              *hold_then_ramp(-1.5, 2200.0, 900.0, 8.0)),
        Extra("deadzone_delay", "hidden dead band 0.08 + 0.05 s extra delay, heldout_ramp_step at 1800 rpm",
              _profile("heldout_ramp_step"), _constant(1800.0), deadzone=0.08, extra_delay=0.05),
    ))
QUICK_GRIDS = (dataclasses.replace(GRID, k_factors=(0.8, 1.2), backlash_m=(0.5, 0.9), engine_rpm=(745.0, 2500.0)),)


def _progress(message: str) -> None:
    print(f"bench control: {message}", file=sys.stderr, flush=True)


def case_figures(res: ClosedLoopResult) -> dict[str, np.ndarray]:
    """Per-column figures of one run (arrays, one entry per case)."""
    return {"iae_m": metrics.iae(res.r, res.v, res.dt),
            "limit_cycle": metrics.limit_cycle(res.r, res.v, res.dt),
            "sign_changes": metrics.sign_changes(res.u),
            "overshoot": metrics.step_overshoot(res.r, res.v)}


def run_variant(system: SystemConfig, grid: Grid, variant: str, r: np.ndarray, rpm: np.ndarray,
                plant: list[WheelParams], effects: PlantEffects | None = None) -> ClosedLoopResult:
    controller = [system.wheel_list[grid.wheel]] * len(plant)
    return simulate_closed_loop(r, rpm / 60.0, controller, system.control, dt=DT, variant=variant,
                                encoder=system.encoder, effects=effects, noise=True, seed=grid.seed,
                                substeps=SUBSTEPS, plant_wheels=plant, gap_aware=system.gap_aware)


def run_grid(system: SystemConfig, grid: Grid) -> dict:
    """Every variant on the grid's cases: per-case figures and per-variant summaries."""
    base = system.wheel_list[grid.wheel]
    cases = grid.cases()
    plant = [dataclasses.replace(base, K=base.K * k, backlash=b) for k, b, _ in cases]
    r = profiles.load(grid.profile, DT)
    rpm = np.array([c[2] for c in cases])[np.newaxis, :]
    setpoint_changes = int(metrics.sign_changes(r)[0])
    figures = {}
    for variant in VARIANTS:
        started = time.perf_counter()
        res = run_variant(system, grid, variant, r, rpm, plant)
        figures[variant] = case_figures(res)
        if variant == CANDIDATE:
            figures[variant]["backlash_estimate_m"] = res.backlash_estimate[-1]
            figures[variant]["gain_correction"] = res.gain_correction[-1]
        _progress(f"{grid.name}: {variant} on {len(cases)} cases in {time.perf_counter() - started:.1f} s")
    nominal = np.array([k == grid.nominal_k for k, _, _ in cases])
    nominal = nominal if nominal.any() else np.ones(len(cases), dtype=bool)
    return {"cases": cases, "figures": figures, "nominal": nominal, "setpoint_sign_changes": setpoint_changes}


def run_extras(system: SystemConfig, grid: Grid) -> dict:
    """Each extra case with every variant (one column per case)."""
    base = system.wheel_list[grid.wheel]
    out = {}
    for extra in grid.extras:
        r = extra.setpoint()
        rpm = extra.engine_rpm(len(r))
        plant = [dataclasses.replace(base, delay=base.delay + extra.extra_delay)]
        effects = PlantEffects(deadzone=extra.deadzone)
        out[extra.name] = {"description": extra.description,
                           "setpoint_sign_changes": int(metrics.sign_changes(r)[0])}
        for variant in VARIANTS:
            res = run_variant(system, grid, variant, r, rpm[:, np.newaxis], plant, effects)
            figures = case_figures(res)
            out[extra.name][variant] = {"iae_m": round(float(figures["iae_m"][0]), 3),
                                        "limit_cycle": bool(figures["limit_cycle"][0]),
                                        "sign_changes": int(figures["sign_changes"][0]),
                                        "overshoot_percent": round(100.0 * float(figures["overshoot"][0]), 1)}
        _progress(f"{grid.name}: extra case {extra.name} done")
    return out


def margin(system: SystemConfig, grid: Grid, quick: bool) -> dict:
    """Margin gain of gap_aware as ``./run analyze`` measures the paper's (745 rpm, kick then creep)."""
    wheel = system.wheel_list[grid.wheel]
    loop_gain = wheel.K * system.control.schedule_rpm / 60.0 * system.gap_aware.k_i
    top = max(MARGIN_MIN * 1.5, MARGIN_LOOP_GAIN_MAX / loop_gain) if loop_gain > 0 else MARGIN_MIN * 1.5
    factors = np.geomspace(1.0, top, 8 if quick else 16)
    started = time.perf_counter()
    result = margin_search(wheel, system.control, factors=factors, realisations=1 if quick else 3,
                           encoder=system.encoder, seed=grid.margin_seed, variant=CANDIDATE,
                           gap_aware=system.gap_aware)
    _progress(f"{grid.name}: margin search ({len(factors)} factors) in {time.perf_counter() - started:.1f} s")
    by_level = result.to_json()["by_level"]
    found = [v["margin_gain"] for v in by_level.values() if v["margin_gain"] is not None]
    return {"margin_gain": result.margin_gain, "margin_gain_any_level": min(found) if found else None,
            "by_level": by_level, "largest_factor_tried": round(float(factors[-1]), 4),
            "loop_gain_at_margin": result.loop_gain_at_margin,
            "oscillating": [bool(x) for x in result.oscillating[:, 0]],
            "factors": [round(float(f), 4) for f in factors]}


def backlash_convergence(system: SystemConfig, grid: Grid) -> dict:
    """The backlash estimate after each reversal, from the configured value, on plants of other backlash.

    Setpoint: +-1 m/s, reversing every 6 s (12 reversals), at 1500 rpm, nominal K, noise on;
    the estimate is read just before each reversal (it updates when the pulses return).
    """
    base = system.wheel_list[grid.wheel]
    plants = [dataclasses.replace(base, backlash=b) for b in grid.backlash_plants_m]
    n, half = len(plants), int(round(6.0 / DT))
    r = np.tile(np.r_[np.full(half, 1.0), np.full(half, -1.0)], 7)[: 13 * half]
    controller = WheelSpeedController([base] * n, system.control, DT, CANDIDATE, system.gap_aware)
    plant = Plant(plants, DT / SUBSTEPS, sample_time=system.sample_time, encoder=system.encoder, noise=True,
                  rng=grid.seed)
    pulses, y, estimates = np.zeros(n, dtype=np.int64), np.zeros(n), []
    for k in range(len(r)):
        tick = controller.step(r[k], y, 1500.0 / 60.0)
        if k % half == half - 1:
            estimates.append(tick.backlash_estimate.copy())
        for _ in range(SUBSTEPS):
            trace = plant.step(tick.u, 1500.0 / 60.0)
        y = speed_from_pulses(trace.pulses - pulses, DT, system.encoder)
        pulses = trace.pulses
    est = np.array(estimates)  # row i: after the start and i reversals
    plants_out = []
    for j, b in enumerate(grid.backlash_plants_m):
        after = est[BACKLASH_REVERSALS:, j]  # from the 5th reversal on
        error = float(np.max(np.abs(after - b)) / b)
        plants_out.append({"plant_m": b, "estimate_after_each_reversal_m": [round(float(x), 4) for x in est[1:, j]],
                           "worst_error_after_5_percent": round(100.0 * error, 1),
                           "met": bool(error <= BACKLASH_TOLERANCE)})
    return {"configured_m": base.backlash, "reversals": BACKLASH_REVERSALS, "tolerance": BACKLASH_TOLERANCE,
            "plants": plants_out}


def summarize(grid_result: dict) -> dict:
    """Per variant: mean and worst IAE, limit cycles, worst overshoot (%), sign changes."""
    out = {}
    nominal = grid_result["nominal"]
    for variant, f in grid_result["figures"].items():
        out[variant] = {
            "mean_iae_m": round(float(f["iae_m"].mean()), 3),
            "worst_iae_m": round(float(f["iae_m"].max()), 3),
            "limit_cycles": int(f["limit_cycle"].sum()),
            "worst_overshoot_nominal_percent": round(100.0 * float(f["overshoot"][nominal].max()), 1),
            "worst_overshoot_percent": round(100.0 * float(f["overshoot"].max()), 1),
            "sign_changes_min": int(f["sign_changes"].min()),
            "sign_changes_max": int(f["sign_changes"].max()),
        }
    return out


def targets(grid_result: dict, summary: dict, extras: dict, margin_result: dict, backlash: dict) -> dict:
    """Each of issue 8's targets for gap_aware: the limit, the value reached, met or not."""
    f, base = grid_result["figures"][CANDIDATE], grid_result["figures"][BASELINE]
    s, b = summary[CANDIDATE], summary[BASELINE]
    worse = float(np.max(f["iae_m"] / base["iae_m"] - 1.0))
    cycles = s["limit_cycles"] + sum(int(e[CANDIDATE]["limit_cycle"]) for e in extras.values())
    expected = grid_result["setpoint_sign_changes"]
    wrong_sign = int(np.count_nonzero(f["sign_changes"] != expected))
    wrong_sign += sum(int(e[CANDIDATE]["sign_changes"] != e["setpoint_sign_changes"]) for e in extras.values())
    gain = margin_result["margin_gain_any_level"]  # the smallest over all hold levels, not only 0.1 m/s
    gain_value = gain if gain is not None else margin_result["largest_factor_tried"]
    ratio = s["mean_iae_m"] / b["mean_iae_m"]
    backlash_ok = all(p["met"] for p in backlash["plants"])
    rows = {
        "mean_iae_ratio": (f"<= {IAE_RATIO_MAX:g}", round(ratio, 3), ratio <= IAE_RATIO_MAX),
        "worst_case_vs_three_mode_percent": (f"<= +{100 * CASE_WORSE_MAX:g}", round(100 * worse, 1),
                                             worse <= CASE_WORSE_MAX),
        "limit_cycles_incl_extras": ("0", cycles, cycles == 0),
        "worst_overshoot_nominal_percent": (f"<= {100 * OVERSHOOT_NOMINAL_MAX:g}", s["worst_overshoot_nominal_percent"],
                                            s["worst_overshoot_nominal_percent"] <= 100 * OVERSHOOT_NOMINAL_MAX),
        "worst_overshoot_percent": (f"<= {100 * OVERSHOOT_ALL_MAX:g}", s["worst_overshoot_percent"],
                                    s["worst_overshoot_percent"] <= 100 * OVERSHOOT_ALL_MAX),
        "cases_with_extra_sign_changes": (f"0 (setpoint: {expected})", wrong_sign, wrong_sign == 0),
        "margin_gain": (f">= {MARGIN_MIN:g}" + ("" if gain is not None else f" (none found up to {gain_value:g})"),
                        gain, gain_value >= MARGIN_MIN),
        "backlash_estimate_within_10_percent_after_5": ("all plants", backlash_ok, backlash_ok),
    }
    return {name: {"target": t, "value": v, "met": bool(m)} for name, (t, v, m) in rows.items()}


def evaluate(system: SystemConfig, grid: Grid, quick: bool) -> dict:
    result = run_grid(system, grid)
    summary = summarize(result)
    extras = {} if quick else run_extras(system, grid)
    margin_result = margin(system, grid, quick)
    backlash = backlash_convergence(system, grid)
    cases = []
    for i, (k, b, rpm) in enumerate(result["cases"]):
        row = {"k_factor": k, "backlash_m": b, "engine_rpm": rpm}
        for variant, f in result["figures"].items():
            row[variant] = {"iae_m": round(float(f["iae_m"][i]), 3), "limit_cycle": bool(f["limit_cycle"][i]),
                            "sign_changes": int(f["sign_changes"][i]),
                            "overshoot_percent": round(100.0 * float(f["overshoot"][i]), 1)}
        final = result["figures"][CANDIDATE]
        row[CANDIDATE]["backlash_estimate_m"] = round(float(final["backlash_estimate_m"][i]), 4)
        row[CANDIDATE]["gain_correction"] = round(float(final["gain_correction"][i]), 4)
        cases.append(row)
    return {"description": {"controller_wheel": system.wheel_names[grid.wheel], "profile": grid.profile,
                            "seed": grid.seed, "k_factors": list(grid.k_factors), "backlash_m": list(grid.backlash_m),
                            "engine_rpm": list(grid.engine_rpm), "plant_step_s": DT / SUBSTEPS, "noise": True},
            "setpoint_sign_changes": result["setpoint_sign_changes"],
            **summary, "extras": extras, "margin": margin_result, "backlash_convergence": backlash,
            "targets": targets(result, summary, extras, margin_result, backlash), "cases": cases}


def table_rows(name: str, evaluation: dict) -> list[dict]:
    rows = []
    for variant in VARIANTS:
        s = evaluation[variant]
        extras = evaluation["extras"]
        rows.append({"grid": name, "variant": variant, "mean IAE m": s["mean_iae_m"], "worst IAE m": s["worst_iae_m"],
                     "limit cycles": s["limit_cycles"],
                     "extras LC": sum(int(e[variant]["limit_cycle"]) for e in extras.values()),
                     "overshoot K1 %": s["worst_overshoot_nominal_percent"],
                     "overshoot all %": s["worst_overshoot_percent"],
                     "sign chg": f"{s['sign_changes_min']}..{s['sign_changes_max']}"})
    return rows


def target_rows(name: str, evaluation: dict) -> list[dict]:
    return [{"grid": name, "target": t, "limit": v["target"], "reached": v["value"],
             "met": "met" if v["met"] else "NOT MET"} for t, v in evaluation["targets"].items()]


def run(args: argparse.Namespace) -> dict:
    quick = getattr(args, "quick", False)
    system = load_system()
    started = time.perf_counter()
    results = {}
    for grid in QUICK_GRIDS if quick else (GRID, HELDOUT):
        results[grid.name] = evaluate(system, grid, quick)
    wall = round(time.perf_counter() - started, 1)
    rows = [row for name, ev in results.items() for row in table_rows(name, ev)]
    extra_rows = [{"grid": name, "extra": extra, "variant": variant, "IAE m": e[variant]["iae_m"],
                   "limit cycle": e[variant]["limit_cycle"], "sign chg": e[variant]["sign_changes"],
                   "setpoint sign chg": e["setpoint_sign_changes"], "overshoot %": e[variant]["overshoot_percent"]}
                  for name, ev in results.items() for extra, e in ev["extras"].items() for variant in VARIANTS]
    checks = [row for name, ev in results.items() for row in target_rows(name, ev)]
    return {"rows": rows, "tables": {"extras": extra_rows, "targets": checks}, **results,
            "all_targets_met": all(v["met"] for ev in results.values() for v in ev["targets"].values()),
            "runtime_s": wall}
