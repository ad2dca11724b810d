"""bench_control's bookkeeping (the benchmark itself runs in ./run bench, not here) and the merged results file."""

import json

import numpy as np

from bench import __main__ as bench_main
from bench import bench_control


def grid_result(worse_by: float = 0.0, cycles: int = 0, overshoot: float = 0.05) -> dict:
    n = 4
    base = {"iae_m": np.full(n, 10.0), "limit_cycle": np.zeros(n, bool), "sign_changes": np.full(n, 4),
            "overshoot": np.full(n, 1.3)}
    ours = {"iae_m": np.array([2.0, 2.0, 2.0, 10.0 * (1 + worse_by)]), "limit_cycle": np.arange(n) < cycles,
            "sign_changes": np.full(n, 4), "overshoot": np.full(n, overshoot)}
    figures = {v: base for v in bench_control.VARIANTS}
    figures["gap_aware"] = ours
    return {"cases": [(1.0, 0.7, 745.0)] * n, "figures": figures, "nominal": np.ones(n, bool),
            "setpoint_sign_changes": 4}


def check(result, margin=3.0):
    summary = bench_control.summarize(result)
    margins = {"margin_gain_any_level": margin, "largest_factor_tried": 10.0}
    backlash = {"plants": [{"met": True}]}
    return {k: v["met"] for k, v in bench_control.targets(result, summary, {}, margins, backlash).items()}


def test_targets_met_and_each_one_can_fail():
    assert all(check(grid_result()).values())
    assert not check(grid_result(worse_by=0.03))["worst_case_vs_three_mode_percent"]
    assert check(grid_result(worse_by=0.015))["worst_case_vs_three_mode_percent"]
    assert not check(grid_result(cycles=1))["limit_cycles_incl_extras"]
    assert not check(grid_result(overshoot=0.12))["worst_overshoot_nominal_percent"]
    assert not check(grid_result(), margin=1.9)["margin_gain"]
    assert check(grid_result(), margin=None)["margin_gain"]  # none found up to 10 x


def test_results_file_keeps_the_benchmarks_that_did_not_run(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"machine": {}, "benchmarks": {"plant": {"rows": [1]}, "control": {"rows": [0]}}}))
    merged = bench_main.merged(path, {"machine": {"python": "3"}, "quick": False,
                                      "benchmarks": {"control": {"rows": [2]}}})
    assert merged["benchmarks"] == {"plant": {"rows": [1]}, "control": {"rows": [2]}}
    assert bench_main.merged(tmp_path / "missing.json", {"benchmarks": {}}) == {"benchmarks": {}}
