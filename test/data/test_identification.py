"""Identification proof: 10 minutes of noisy simulated data from each Table 1 wheel."""

import numpy as np
import pytest

from hydrodrive_ros.data.identification import gap_closed, identify, nrmse_fit
from hydrodrive_ros.data.synthetic import open_loop_table
from hydrodrive_ros.parameters import load_system

WHEELS = list(load_system().wheels)


@pytest.mark.parametrize("name", WHEELS)
def test_table1_wheel_is_recovered(name, system, ten_minutes):
    wheel = system.wheels[name]
    table, _ = open_loop_table(*ten_minutes, wheel, seed=WHEELS.index(name) + 11)
    idn = identify(table)
    e = idn.estimates
    assert e["K"].value == pytest.approx(wheel.K, rel=0.03)
    assert e["a"].value == pytest.approx(wheel.a, rel=0.03)
    assert e["backlash"].value == pytest.approx(wheel.backlash, rel=0.05)
    assert e["k_noise"].value == pytest.approx(wheel.k_noise, rel=0.20)
    assert e["delay"].value == pytest.approx(wheel.delay)
    for key in ("K", "a", "backlash", "k_noise"):  # every value comes with an uncertainty
        assert np.isfinite(e[key].std) and 0 < e[key].std < 0.1 * e[key].value
    assert idn.samples["linear"] > 2000 and idn.samples["crossing"] > 500


def test_longer_delay_is_identified(system, ten_minutes):
    from dataclasses import replace

    wheel = replace(system.wheels["wheel_3"], delay=0.3)
    table, _ = open_loop_table(*ten_minutes, wheel, seed=5)
    assert identify(table).estimates["delay"].value == pytest.approx(0.3)


def test_gap_closed_counts_travel_since_reversal():
    v = np.array([1.0] * 10 + [-1.0] * 10)
    closed = gap_closed(v, [(0, 20)], 0.1, 0.5)
    # 0.5 m after the start (5 samples of 0.1 m) and again 5 samples after the reversal
    assert closed.tolist() == [False] * 5 + [True] * 5 + [False] * 5 + [True] * 5


def test_nrmse_fit():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit(y, y) == pytest.approx(100.0)
    assert nrmse_fit(y, np.full(4, y.mean())) == pytest.approx(0.0)
