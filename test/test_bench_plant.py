"""Smoke test of the plant benchmark at its quick size (the 3x target is measured by ./run bench, not here)."""

import argparse

import numpy as np

from bench import bench_plant


def test_quick_run_reports_both_throughputs_and_the_ratio():
    (row,) = bench_plant.run(argparse.Namespace(quick=True))
    assert (row["wheels"], row["steps"]) == bench_plant.QUICK
    assert row["lfilter_s"] > 0 and row["plant_s"] > 0
    throughput_ratio = row["lfilter_wsteps_per_s"] / row["plant_wsteps_per_s"]
    assert abs(row["ratio"] - throughput_ratio) <= 0.01 * throughput_ratio + 0.01
    assert row["met"] is (row["ratio"] <= bench_plant.TARGET_RATIO)  # the verdict follows the measured ratio
    assert row["ratio_cpu"] > 0


def test_baseline_is_eq1_per_pole():
    x = np.ones((200, 4))
    out = bench_plant.linear_part(x, np.array([0.16, 0.16, 0.2, 0.2]), np.array([0.7, 0.7, 0.8, 0.8]))
    np.testing.assert_allclose(np.concatenate(out, axis=1)[-1], [0.16, 0.16, 0.2, 0.2], rtol=1e-6)
