"""Fuzzing campaign (issue 9): every decoder of outside data under a large hypothesis budget.

Targets and properties: bench/fuzz_targets.py (the suite runs the same targets with a small
budget). Per target: inputs tried, wall time, crashes (a property violated or an exception that
escaped the decoder; hypothesis stops at the first and shrinks it). Target: 0 crashes.
``--quick``: 1/20 of the budget.
"""

from __future__ import annotations

import argparse

from bench.fuzz_targets import TARGETS

TITLE = "fuzzing campaign (hypothesis): inputs tried, wall time, crashes per decoder"
# examples per target: more for the cheap ones; the log readers write and read a file per input
BUDGET = {"can_decode": 50_000, "bridge_encoder_stream": 5_000, "pump_ecu_stream": 5_000, "command_sender": 5_000,
          "candump_line": 30_000, "csv_log": 3_000, "candump_log": 1_000, "rosbag_log": 600,
          "parameter_yaml": 3_000, "param_set": 20_000}
SEED = 9


def run(args: argparse.Namespace) -> list[dict]:
    rows = []
    for name, target in TARGETS.items():
        budget = BUDGET[name] // (20 if args.quick else 1)
        row = target.run(budget, seed=SEED)
        rows.append({**row, "budget": budget, "what": target.what, "ok": row["crashes"] == 0})
        print(f"  {name}: {row['inputs']} inputs, {row['wall_s']} s, {row['crashes']} crashes {row['first_crash']}",
              flush=True)
    return rows
