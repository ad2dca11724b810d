"""The workflow reports that docs/data_workflows.md quotes are what docs/figures/workflows/regenerate.sh
writes today (open loop, seeded): a change of the workflows shows up as a stale report here."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "docs" / "figures" / "workflows" / "open_loop"


def _figures(report: dict) -> dict:
    """What the page quotes of a report, without the log's temporary path."""
    if "estimates" in report:
        return {"estimates": {k: v["value"] for k, v in report["estimates"].items()}, "fit": report["fit_percent"]}
    return {"effects": [(e["name"], e["parameters_final"]) for e in report["effects"]],
            "baseline": report["baseline"]["fit_percent"], "final": report["final"]["fit_percent"]}


def test_regenerate_script_reproduces_the_committed_open_loop_reports(tmp_path):
    env = {**os.environ, "HYDRODRIVE_WORKFLOWS_OUT": str(tmp_path)}
    run = subprocess.run(["sh", "docs/figures/workflows/regenerate.sh"], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    for stage in ("identify", "discrepancy"):
        fresh = json.loads((tmp_path / "open_loop" / stage / "report.json").read_text())
        committed = json.loads((COMMITTED / stage / "report.json").read_text())
        assert _figures(fresh) == _figures(committed), f"{stage} changed: run sh docs/figures/workflows/regenerate.sh"
