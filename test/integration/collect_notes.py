"""Collect the measured numbers of the vcan scenarios (VM or host) into one JSON for docs/testing.md.

Reads ``test-artifacts/vcan/summary/<test>.txt`` (written by every scenario, passed or failed) and,
for runs of older harness versions, ``test-artifacts/vcan/<test>/notes.txt`` (failed ones only);
``--log`` adds the outcome of every test from the host pytest output of the same run (a guest
killed at its timeout reports nothing for the tests it did not reach). Usage:

    .venv/bin/python test/integration/collect_notes.py --log run.log --label baseline \\
        --out docs/figures/vcan/vm_scenarios.json
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

ARTIFACTS = Path(__file__).resolve().parents[2] / "test-artifacts" / "vcan"
CPU = re.compile(r"CPU over (\d+) s wall: (.*)")
PROC = re.compile(r"([\w ]+?) (\d+) s \((\d+) %\)")
OUTCOME = re.compile(r"(test_vcan_\w+\.py)::(\w+) (PASSED|FAILED|SKIPPED|ERROR)")
SUMMARY = re.compile(r"^FAILED test/integration/(test_vcan_\w+\.py)::(\w+)", re.M)


MEASURED = (  # (key, pattern): numbers of the notes the docs quote
    ("loop_live_s", re.compile(r"loop live ([\d.]+) s")),
    ("ramp_start_s", re.compile(r"setpoints stopped: ramp starts ([\d.]+) s")),
    ("ramp_zero_s", re.compile(r"reaches 0 at ([\d.]+) s after the last setpoint")),
    ("flood_received_percent", re.compile(r"flood: can_bridge received \d+ of about \d+ frames on the bus \((\d+) %")),
    ("neutral_on_bus_s", re.compile(r"neutral frames on the bus ([\d.]+) s after")),
    ("neutral_tick_s", re.compile(r"controller's neutral tick ([\d.]+) s after")),
    ("bridge_neutral_s", re.compile(r"bridge neutral ([\d.]+) s after the last command frame")),
    ("resumed_s", re.compile(r"control resumed ([\d.]+) s")),
    ("pump_ecu_neutral_s", re.compile(r"pump ECU neutral ([\d.]+) s after")),
    ("sigterm_neutral_s", re.compile(r"neutral frames ([\d.]+) s after SIGTERM")),
    ("ticks_recorded", re.compile(r"(\d+) controller ticks recorded")),
    ("iae_vcan_m", re.compile(r"wheel_\d (\d+\.\d+)/\d+\.\d+")),  # "IAE m (vcan / core): wheel_1 5.372/3.700"
    ("iae_core_m", re.compile(r"wheel_\d \d+\.\d+/(\d+\.\d+)")),
)


def measured(notes: list[str]) -> dict[str, list[float]]:
    out: dict[str, list[float]] = {}
    for note in notes:
        for key, pattern in MEASURED:
            out.setdefault(key, []).extend(float(x) for x in pattern.findall(note))
    return {k: v for k, v in out.items() if v}


def parse_notes(lines: list[str]) -> dict:
    out: dict = {"notes": [], "cpu": {}}
    for line in lines:
        if line.startswith("outcome: "):
            out["outcome"] = line.split(": ", 1)[1]
        elif line.startswith("in_vm: "):
            out["in_vm"] = line.endswith("True")
        elif m := CPU.match(line):
            out["wall_s"] = int(m[1])
            out["cpu"] = {p.strip().replace(" ", "_"): {"cpu_s": int(s), "percent_of_one_cpu": int(pc)}
                          for p, s, pc in PROC.findall(m[2])}
        elif line.strip():
            out["notes"].append(line.strip())
    out["measured"] = measured(out["notes"])
    return out


def collect(log: Path | None, artifacts: Path = ARTIFACTS) -> dict:
    tests: dict[str, dict] = {}
    for notes in sorted(artifacts.glob("*/notes.txt")):
        tests[notes.parent.name] = {"outcome": "failed", **parse_notes(notes.read_text().splitlines())}
    for summary in sorted((artifacts / "summary").glob("*.txt")):
        tests[summary.stem] = parse_notes(summary.read_text().splitlines())
    if log is not None:
        text = log.read_text(errors="replace")
        timed_out = "TIMEOUT: guest killed" in text
        for _, name, outcome in OUTCOME.findall(text):
            entry = tests.setdefault(name, {"notes": [], "cpu": {}})
            if entry.get("outcome") is None or outcome != "FAILED":
                entry["outcome"] = outcome.lower()
        for _, name in SUMMARY.findall(text):
            if name not in tests and timed_out:
                tests[name] = {"outcome": "not finished (guest killed at its timeout)", "notes": [], "cpu": {}}
        named = {name for _, name, _ in OUTCOME.findall(text)} | {name for _, name in SUMMARY.findall(text)}
        tests = {name: entry for name, entry in tests.items() if name in named}  # this run's tests only
    return tests


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--log", type=Path, help="host pytest output of the run (outcomes)")
    parser.add_argument("--label", required=True, help="key of this run in the output file")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--meta", action="append", default=[], help="key=value recorded with the run")
    parser.add_argument("--artifacts", type=Path, default=ARTIFACTS,
                        help="the run's test-artifacts/vcan (default: this checkout's; .ci/timed keeps a clone's in "
                             "test-artifacts/ci-timed/vcan)")
    args = parser.parse_args()
    data = json.loads(args.out.read_text()) if args.out.exists() else {}
    data[args.label] = {"tests": collect(args.log, args.artifacts), **dict(kv.split("=", 1) for kv in args.meta)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
