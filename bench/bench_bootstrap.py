"""Cost of ``./run`` when the venv is already current (target: under 2 s)."""

from __future__ import annotations

import statistics
import subprocess
import time
from pathlib import Path

TITLE = "./run bootstrap overhead with a current venv (target < 2 s)"
ROOT = Path(__file__).resolve().parent.parent


def _time(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def run(args) -> list[dict]:
    repeats = 3 if args.quick else 10
    rows = []
    for label, argv in (("./run python -c pass", ["./run", "python", "-c", "pass"]),
                        ("./run --help (imports every subcommand)", ["./run", "--help"])):
        samples = [_time(argv) for _ in range(repeats)]
        rows.append({"command": label, "runs": repeats, "median_s": statistics.median(samples),
                     "max_s": max(samples), "target_s": 2.0, "ok": max(samples) < 2.0})
    return rows
