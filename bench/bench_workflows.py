"""Data workflows: a 10-minute log through ``identify`` (target < 10 s) and ``discrepancy`` (< 30 s).

The log is the paper's excitation simulated on the truth plant (core pulse-level plant) with a
hidden deadzone of 0.08, written as CSV; both workflows run as the user runs them (the CLI
entry point, reading the file, writing report, model and plots), timed wall-clock end to end.
``identify`` starts from nothing; ``discrepancy`` starts from the identified model (so it has
to find the deadzone and correct the backlash that identification biased). ``--quick``: 3 minutes.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

from hydrodrive_ros.cli import main
from hydrodrive_ros.data.csv_log import write_log
from hydrodrive_ros.data.experiment import excitation_for
from hydrodrive_ros.data.synthetic import open_loop_table
from hydrodrive_ros.parameters import PlantEffects, load_system

TITLE = "data workflows on a 10-minute log (hidden deadzone 0.08): wall time, s"
TARGETS = {"identify": 10.0, "discrepancy": 30.0}


def _timed(argv: list[str]) -> tuple[float, str]:
    out = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(out):
        code = main(argv)  # progress goes to stderr as for the user
    elapsed = time.perf_counter() - start
    if code != 0:
        raise RuntimeError(f"{argv[0]} failed with exit code {code}")
    return elapsed, out.getvalue()


def run(args: argparse.Namespace) -> list[dict]:
    duration = 180.0 if args.quick else 600.0
    wheel = load_system().wheels["wheel_1"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t, u, rpm = excitation_for(duration)
        table, v = open_loop_table(t, u, rpm, wheel, effects=PlantEffects(deadzone=0.08), seed=7)
        log = tmp / "log.csv"
        write_log(log, table.t, table.u, table.engine_rpm, table.y, v)
        model = tmp / "model.yaml"
        t_id, _ = _timed(["identify", str(log), "--out", str(model), "--report", str(tmp / "id")])
        rows.append({"workflow": "identify", "log_s": duration, "wall_s": round(t_id, 2),
                     "target_s": TARGETS["identify"], "ok": t_id < TARGETS["identify"], "result": "model.yaml"})
        t_d, _ = _timed(["discrepancy", str(log), "--model", str(model), "--report", str(tmp / "d")])
        report = json.loads((tmp / "d" / "report.json").read_text())
        names = ", ".join(e["name"] for e in report["effects"]) or "none"
        rows.append({"workflow": "discrepancy", "log_s": duration, "wall_s": round(t_d, 2),
                     "target_s": TARGETS["discrepancy"], "ok": t_d < TARGETS["discrepancy"],
                     "result": f"effects: {names}; fit {report['baseline']['fit_percent']:.1f} -> "
                               f"{report['final']['fit_percent']:.1f} %"})
    return rows
