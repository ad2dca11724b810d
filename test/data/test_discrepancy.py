"""Discrepancy proof: effects hidden in the truth plant (core pulse-level plant) are named.

The truth simulator's effects live in hydrodrive_ros/plant/pump.py; the workflow's candidates in
data/effects.py; they share no code.
"""

from dataclasses import replace

import numpy as np
import pytest

from hydrodrive_ros.data import effects
from hydrodrive_ros.data.discrepancy import DiscrepancySettings, Workflow, run_discrepancy
from hydrodrive_ros.data.synthetic import open_loop_table
from hydrodrive_ros.parameters import EncoderParams, PlantEffects, WheelModel

# effect name -> (truth change, parameter name, true value)
HIDDEN = {
    "backlash": ("wheel", "backlash", None),
    "transport_delay": ("wheel", "delay", 0.4),
    "deadzone": ("effects", "deadzone", 0.08),
    "saturation": ("effects", "saturation", 0.7),
    "gain_asymmetry": ("effects", "reverse_gain_ratio", 0.8),
    "rate_limit": ("effects", "rate_limit", 0.5),
}


def true_structure_fit(table, truth: WheelModel) -> float:
    """Held-out fit of the true structure with the true parameters, scored like the workflow."""
    wf = Workflow(table, DiscrepancySettings(), EncoderParams())
    params = effects.model_params(truth)
    y_hat = wf.predict([params]).y[:, 0]
    ev = wf.evaluate([params], [2], wf.sigma_for(y_hat, truth.wheel.k_noise))[0]
    return ev.fit_percent


def case(name, wheel1):
    where, key, value = HIDDEN[name]
    if name == "backlash":
        truth_wheel, fx, model = wheel1, PlantEffects(), WheelModel(replace(wheel1, backlash=0.0))
        value = wheel1.backlash
    elif where == "wheel":
        truth_wheel, fx, model = replace(wheel1, **{key: value}), PlantEffects(), WheelModel(wheel1)
    else:
        truth_wheel, fx, model = wheel1, PlantEffects(**{key: value}), WheelModel(wheel1)
    truth = WheelModel(truth_wheel, {key: value} if where == "effects" else {})
    return truth_wheel, fx, model, truth, key, value


@pytest.mark.parametrize("name", list(HIDDEN))
def test_effect_hidden_alone_is_named_first(name, wheel1, ten_minutes):
    truth_wheel, fx, model, truth, key, value = case(name, wheel1)
    table, _ = open_loop_table(*ten_minutes, truth_wheel, effects=fx, seed=21)
    result = run_discrepancy(table, model)
    assert result.effect_names and result.effect_names[0] == name
    found = effects.model_params(result.model_out)[key]
    if name == "transport_delay":
        assert abs(found - value) <= 0.1 + 1e-9  # within one sample
    else:
        assert found == pytest.approx(value, rel=0.30)
    assert result.final.fit_percent >= true_structure_fit(table, truth) - 2.0
    assert result.final.fit_percent > result.baseline.fit_percent


def test_two_hidden_effects_are_both_named(wheel1, ten_minutes):
    table, _ = open_loop_table(*ten_minutes, wheel1, effects=PlantEffects(deadzone=0.08, rate_limit=0.5), seed=22)
    result = run_discrepancy(table, WheelModel(wheel1))
    assert {"deadzone", "rate_limit"} <= set(result.effect_names)
    params = effects.model_params(result.model_out)
    assert params["deadzone"] == pytest.approx(0.08, rel=0.3)
    assert params["rate_limit"] == pytest.approx(0.5, rel=0.3)


def test_saturation_and_delay_together(wheel1, ten_minutes):
    truth = replace(wheel1, delay=0.3)
    table, _ = open_loop_table(*ten_minutes, truth, effects=PlantEffects(saturation=0.75), seed=23)
    result = run_discrepancy(table, WheelModel(wheel1))
    assert {"saturation", "transport_delay"} <= set(result.effect_names)


def test_model_of_the_data_itself_names_nothing_in_19_of_20_seeds(wheel1, ten_minutes):
    named = []
    for seed in range(20):
        table, _ = open_loop_table(*ten_minutes, wheel1, seed=100 + seed)
        result = run_discrepancy(table, WheelModel(wheel1))
        named.append(result.effect_names)
    clean = sum(1 for names in named if not names)
    assert clean >= 19, named


def test_holdout_is_the_later_part_and_never_fitted(wheel1, ten_minutes):
    table, _ = open_loop_table(*ten_minutes, wheel1, effects=PlantEffects(deadzone=0.08), seed=24)
    wf = Workflow(table, DiscrepancySettings(), EncoderParams())
    fit_rows, ho_rows = np.flatnonzero(wf.split.fit), np.flatnonzero(wf.split.holdout)
    assert fit_rows.max() < ho_rows.min()
    assert len(ho_rows) / (len(ho_rows) + len(fit_rows)) == pytest.approx(0.3, abs=0.01)
    # changing the held-out measurements does not change the fitted parameters
    a = run_discrepancy(table, WheelModel(wheel1), settings=DiscrepancySettings(candidates=("deadzone",)))
    table.y[ho_rows] *= 1.1
    b = run_discrepancy(table, WheelModel(wheel1), settings=DiscrepancySettings(candidates=("deadzone",)))
    assert a.rounds[0].candidates[0].evaluation.params == pytest.approx(b.rounds[0].candidates[0].evaluation.params)
