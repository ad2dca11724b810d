"""The workflows benchmark runs (quick mode) and reports measured times and the effect found."""

import argparse

from bench import bench_workflows


def test_quick_benchmark_rows():
    rows = bench_workflows.run(argparse.Namespace(quick=True))
    assert [r["workflow"] for r in rows] == ["identify", "discrepancy"]
    assert all(r["wall_s"] > 0 and r["log_s"] == 180.0 for r in rows)
    assert "deadzone" in rows[1]["result"]
