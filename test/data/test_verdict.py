"""The model-free noise floor, the regime strengths and the excitation checks of the verdict."""

import numpy as np
import pytest

from hydrodrive_ros.data import verdict
from hydrodrive_ros.data.synthetic import open_loop_table

QUANTUM = 4.7 / 2500 / 0.1  # m/s per pulse per sample


@pytest.mark.parametrize("k_noise", [0.02, 0.06])
def test_steady_noise_recovers_eq3_without_a_model(wheel1, ten_minutes, k_noise):
    from dataclasses import replace

    table, _ = open_loop_table(*ten_minutes, replace(wheel1, k_noise=k_noise), seed=5)
    used = np.ones(len(table), dtype=bool)
    k, n = verdict.steady_noise(table.y, table.u, table.engine_rpm, used, QUANTUM, 0.1)
    assert n > 1000
    assert k == pytest.approx(k_noise, rel=0.15)


def test_steady_noise_needs_steady_stretches():
    n = 2000
    u = np.sin(np.arange(n) / 7.0)  # never holds or ramps linearly
    k, used = verdict.steady_noise(np.abs(u), u, np.full(n, 1500.0), np.ones(n, bool), QUANTUM, 0.1)
    assert np.isnan(k) and used < 20


def test_regime_strengths_rank_the_signal_the_residual_depends_on():
    rng = np.random.default_rng(3)
    n = 6000
    t = np.arange(n) * 0.1
    u = rng.uniform(-1, 1, n)
    rpm = rng.choice([745.0, 1500.0, 2200.0], n)
    speed = rng.uniform(0, 4, n)
    signals = verdict.regime_signals(t, u, rpm, speed, 0.1)
    mask = np.ones(n, dtype=bool)
    noise = rng.standard_normal(n)
    for name, z in (("engine speed", noise + (rpm - 1500) / 300), ("time", noise + t / 200),
                    ("|u|", noise + 3 * np.abs(u)), ("speed", noise + speed ** 2 / 3)):
        rows = verdict.regime_strengths(z, signals, mask)
        assert rows[0]["signal"] == name, rows
        assert rows[0]["strength"] > 0.3 and all(r["strength"] < 0.1 for r in rows[2:])
    pure = verdict.regime_strengths(noise, signals, mask)
    assert all(r["strength"] < 0.01 for r in pure)  # pure noise depends on nothing


def test_since_reversal_and_direction_bins():
    u = np.array([0.5, 0.5, -0.5, -0.5, -0.5, 0.0, 0.5])
    s = verdict.since_reversal(u, 0.1)
    assert np.isinf(s[0]) and s[2] == 0.0 and s[4] == pytest.approx(0.2) and s[6] == 0.0


def test_excitation_flags_what_a_log_cannot_separate(ten_minutes):
    _, u, rpm = ten_minutes
    n = len(u)
    fit, ho = np.arange(n) < 0.7 * n, np.arange(n) >= 0.7 * n
    checks = verdict.excitation(u, rpm, fit, ho)
    assert all(c["ok"] for c in checks.values())
    assert all(verdict.not_excited(name, checks) is None for name in verdict.REQUIRES)
    # one engine speed, forward only, one level: nothing but the base model can be told apart
    flat = verdict.excitation(np.full(n, 0.6), np.full(n, 1500.0), fit, ho)
    for name in ("gain_vs_engine_speed", "backlash", "gain_asymmetry", "input_map", "deadzone"):
        assert "not excited" in verdict.not_excited(name, flat)
