"""Grid search and batched Levenberg-Marquardt on small problems with known answers."""

import numpy as np
import pytest

from hydrodrive_ros.data.effects import ParamSpec
from hydrodrive_ros.data.fitting import (
    Dim,
    GridSearch,
    LeastSquares,
    batched_lm,
    noise_sigma,
    relative_noise,
    run_searches,
    scaled_sse,
)

X = np.linspace(0, 1, 200)


def curve(p):
    return p["K"] * np.exp(-X / p["tau"])


def test_grid_search_finds_the_minimum_with_closed_form_gain():
    y = curve({"K": 2.0, "tau": 0.3})
    search = GridSearch({"K": 1.0, "tau": 1.0}, [Dim(ParamSpec("tau", 0.05, 2.0, 0, ""), 9)], levels=6)

    def evaluate(props):
        y_hat = np.column_stack([curve(p) for p in props])
        return scaled_sse(y, y_hat, np.ones_like(y), gain_range=(0.1, 10))

    run_searches([search], evaluate)
    assert search.params["tau"] == pytest.approx(0.3, rel=0.02)
    assert search.params["K"] == pytest.approx(2.0, rel=0.02)


def test_batched_lm_solves_several_problems_at_once():
    specs = [ParamSpec("K", 0.1, 10, 0, ""), ParamSpec("tau", 0.05, 2.0, 0, "", log=True)]
    truths = [{"K": 2.0, "tau": 0.3}, {"K": 0.5, "tau": 1.2}]
    # "which" is not fitted; it tells the residual function which target a column belongs to
    problems = [LeastSquares({"K": 1.0, "tau": 0.5, "which": i}, specs) for i in range(len(truths))]
    targets = [curve(t) for t in truths]
    calls = []

    def residuals(props):
        calls.append(len(props))
        return np.column_stack([targets[int(p["which"])] - curve(p) for p in props])

    batched_lm(problems, residuals, iterations=40)
    assert max(calls) >= 2 * (1 + len(specs))  # both problems' Jacobian columns in one call
    for problem, truth in zip(problems, truths, strict=True):
        assert problem.params["K"] == pytest.approx(truth["K"], rel=1e-3)
        assert problem.params["tau"] == pytest.approx(truth["tau"], rel=1e-3)


def test_noise_model_and_relative_noise():
    rng = np.random.default_rng(0)
    y_model = rng.uniform(0.5, 3.0, 20000)
    y = y_model * (1 + 0.04 * rng.standard_normal(len(y_model)))
    k, se, n = relative_noise(y, y_model, quantum=0.0, y_min=0.3)
    assert k == pytest.approx(0.04, rel=0.03) and se < 0.001 and n == len(y)
    sigma = noise_sigma(np.zeros(3), np.zeros(3), 0.04, 0.0188)
    assert np.all(sigma >= 0.04 * 0.3)  # the speed floor keeps standstill samples from dominating
