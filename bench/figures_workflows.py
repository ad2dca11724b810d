"""Figures and numbers of docs/discrepancy.md: ``./run python -m bench.figures_workflows``.

Four 10-minute open-loop logs with an out-of-vocabulary effect hidden in the truth plant
(data/synthetic.py): two a data-driven family can express, two it cannot. Each goes through
``./run discrepancy`` (nominal wheel_1 model); the family shape plots are copied to
docs/figures/workflows/ and the key results written to docs/figures/workflows/discrepancy_families.json.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import sys
import tempfile
from pathlib import Path

from hydrodrive_ros.cli import main as cli
from hydrodrive_ros.data.csv_log import write_log
from hydrodrive_ros.data.experiment import excitation_for
from hydrodrive_ros.data.identification import WARMUP_S, nrmse_fit
from hydrodrive_ros.data.report import write_model
from hydrodrive_ros.data.synthetic import OutOfVocabulary, oov_table
from hydrodrive_ros.parameters import WheelModel, load_system

OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "workflows"
CASES = {"gain_falls_with_rpm": 0.3, "loss_grows_with_u": 0.3, "time_drift": 0.15, "speed_drag": 0.3}


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    wheel = load_system().wheels["wheel_1"]
    t, u, rpm = excitation_for(600.0)
    summary = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        model = tmp / "model.yaml"
        write_model(model, WheelModel(wheel))
        for kind, strength in CASES.items():
            hidden = OutOfVocabulary(kind, strength)
            table, v = oov_table(t, u, rpm, wheel, hidden, seed=3)
            clean, _ = oov_table(t, u, rpm, wheel, hidden, seed=3, noise=False)
            log = tmp / f"{kind}.csv"
            write_log(log, table.t, table.u, table.engine_rpm, table.y, v)
            with contextlib.redirect_stdout(io.StringIO()):
                cli(["discrepancy", str(log), "--model", str(model), "--report", str(tmp / kind), "--quiet"])
            report = json.loads((tmp / kind / "report.json").read_text())
            ho = (table.t >= report["split"]["holdout_from_s"]) & (table.t >= WARMUP_S)
            un = report["unexplained"]
            summary[kind] = {
                "strength": strength,
                "effects": [{"name": e["name"], "family": e["family"], "parameters": e["parameters"]}
                            for e in report["effects"]],
                "baseline_fit_percent": report["baseline"]["fit_percent"],
                "final_fit_percent": report["final"]["fit_percent"],
                "true_structure_fit_percent": round(nrmse_fit(table.y[ho], clean.y[ho]), 2),
                "noise_floor_fit_percent": report["noise_floor"]["fit_percent"],
                "unexplained_gap_percent": un["gap_percent"] if un else None,
                "top_regime": un["regimes"][0]["signal"] if un else None,
                "top_regime_strength": un["regimes"][0]["strength"] if un else None,
                "conclusion": report["conclusion"]}
            for png in (tmp / kind).glob("family_*.png"):
                shutil.copy(png, OUT / f"{kind}_{png.name}")
            if un:
                shutil.copy(tmp / kind / "unexplained.png", OUT / f"{kind}_unexplained.png")
    (OUT / "discrepancy_families.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
