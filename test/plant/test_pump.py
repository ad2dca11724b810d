import numpy as np

from hydrodrive_ros.parameters import PlantEffects
from hydrodrive_ros.plant.pump import PumpStage, deadzone, end_stop, reverse_gain, slew_step


def test_effects_by_hand():
    u = np.array([-0.5, -0.05, 0.0, 0.05, 0.5])
    np.testing.assert_allclose(deadzone(u, 0.1), [-0.4, 0.0, 0.0, 0.0, 0.4])
    np.testing.assert_allclose(end_stop(u, 0.3), [-0.3, -0.05, 0.0, 0.05, 0.3])
    np.testing.assert_allclose(reverse_gain(u, 0.8), [-0.4, -0.04, 0.0, 0.05, 0.5])
    np.testing.assert_allclose(slew_step(np.zeros(2), np.array([1.0, -0.01]), 0.2), [0.2, -0.01])


def test_default_stage_is_pwm_only():
    stage = PumpStage(PlantEffects(), 1, 0.1)
    assert stage.step(np.array([0.1]))[0] == np.round(25.5) / 255


def test_run_matches_step_with_rate_limit():
    fx = PlantEffects(deadzone=0.05, rate_limit=2.0, reverse_gain_ratio=0.9, saturation=0.8)
    u = np.random.default_rng(2).uniform(-1, 1, size=(40, 2))
    a, b = PumpStage(fx, 2, 0.1), PumpStage(fx, 2, 0.1)
    stepped = np.array([a.step(row) for row in u])
    np.testing.assert_allclose(b.run(u), stepped)
    assert np.max(np.abs(np.diff(stepped[:, 0]))) <= 0.2 * 1 + 1e-12  # 2 /s * 0.1 s, before the 0.9 gain
