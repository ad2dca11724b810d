"""Residual signatures: regimes, cross-correlation lag, windows."""

import numpy as np
import pytest

from hydrodrive_ros.data import signatures


def test_reversals_ignore_zeros_between_signs():
    u = np.array([0.5, 0.0, 0.0, -0.5, -0.2, 0.0, 0.3])
    assert signatures.reversals(u).tolist() == [False, False, False, True, False, False, True]


def test_regimes_and_by_regime():
    u = np.concatenate([np.full(50, 0.1), np.full(50, 0.9), np.full(50, -0.9)])
    rpm = np.concatenate([np.full(75, 745.0), np.full(75, 1500.0)])
    masks = signatures.regimes(u, rpm, 0.1)
    assert masks["small |u|"][:50].all() and masks["large |u|"][50:].all()
    assert masks["around reversals"][100:131].all() and not masks["around reversals"][:100].any()
    assert masks["engine 745 rpm"].sum() == 75 and masks["engine 1500 rpm"].sum() == 75
    r = np.where(masks["reverse"], 0.3, 0.0)
    rows = {row["regime"]: row for row in signatures.by_regime(r, np.full(150, 0.1), masks, np.ones(150, bool))}
    assert rows["reverse"]["ratio"] == pytest.approx(3.0) and rows["forward"]["ratio"] == 0.0
    assert rows["reverse"]["excess_share"] == pytest.approx(1.0)


def test_cross_correlation_finds_the_lag():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(2000)
    r = np.roll(x, 4)  # the residual follows the input 4 samples later
    xc = signatures.cross_correlation(r, x, np.ones(2000, bool))
    assert xc["peak_lag"] == 4 and xc["peak_value"] > 0.95


def test_windows_rank_where_the_residual_concentrates():
    t = np.arange(1000) * 0.1
    r = np.full(1000, 0.1)
    r[400:500] = 1.0
    top = signatures.windows(t, r, np.full(1000, 0.1), np.ones(1000, bool), 0.1)
    assert top[0]["t_start"] == pytest.approx(40.0) and top[0]["chi2_per_sample"] == pytest.approx(100.0)
