import numpy as np
import pytest

from hydrodrive_ros.control.integrator_policy import GatedIntegrator


def step(x, error, allowed, unlimited=0.5, lo=0.005, hi=1.0, k_i=0.1):
    n = len(x.value)
    return x.update(np.full(n, error), np.asarray(allowed), np.full(n, unlimited), np.full(n, lo), np.full(n, hi), k_i)


def test_integrates_only_where_allowed():
    x = GatedIntegrator(2)
    for _ in range(5):
        step(x, 1.0, [True, False])
    assert x.value == pytest.approx([0.5, 0.0])


def test_invalid_error_is_never_integrated():
    x = GatedIntegrator(1)
    x.update(np.array([np.nan]), np.array([False]), np.array([0.5]), np.array([0.0]), np.array([1.0]), 0.1)
    assert x.value.tolist() == [0.0]


def test_conditional_anti_windup_at_the_limits():
    x = GatedIntegrator(1)
    step(x, 1.0, [True], unlimited=1.2)  # on the upper limit, error pushes further: frozen
    assert x.value[0] == 0.0
    step(x, -1.0, [True], unlimited=1.2)  # the error turns: integrates out of the limit
    assert x.value[0] == pytest.approx(-0.1)
    step(x, -1.0, [True], unlimited=0.0)  # below eps with a negative error: frozen
    assert x.value[0] == pytest.approx(-0.1)


def test_mirrored_at_a_reversal_and_reset():
    x = GatedIntegrator(2)
    step(x, 1.0, [True, True])
    x.mirror(np.array([True, False]))
    assert x.value == pytest.approx([-0.1, 0.1])
    x.reset(np.array([False, True]))
    assert x.value == pytest.approx([-0.1, 0.0])
