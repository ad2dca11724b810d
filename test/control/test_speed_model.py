import numpy as np
import pytest

from hydrodrive_ros.control.speed_model import SpeedModel
from hydrodrive_ros.parameters import WheelParams
from hydrodrive_ros.plant.wheel_plant import Plant

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.7)
OMEGA = 1500 / 60


def test_interval_means_match_the_fine_plant():
    """The model's interval mean is the continuous lag's: the plant at 1 ms comes within its step."""
    model = SpeedModel([WHEEL], 0.1)
    plant = Plant([WHEEL], 0.001, noise=False, initial_gap=1.0)
    u = np.r_[np.full(10, 77), np.full(10, -51), np.full(10, 153)] / 255  # on the 8-bit PWM grid
    for command in u:
        mean = model.advance(model.demand(np.array([command]), OMEGA))
        start = plant.position.copy()
        for _ in range(100):
            plant.step(command, OMEGA)
        # the plant sums end-of-step speeds: off by about half a 1 ms step
        assert mean[0] == pytest.approx((plant.position - start)[0] / 0.1, abs=0.005)


def test_inverse_reaches_the_target_in_one_sample():
    model = SpeedModel([WHEEL], 0.1)
    model.advance(model.demand(np.array([0.2]), OMEGA))
    demand = model.inverse(np.array([1.7]))
    model.advance(demand)
    assert model.speed[0] == pytest.approx(1.7)


def test_dead_time_delays_the_demand():
    model = SpeedModel([WheelParams(K=0.162, a=0.724, backlash=0.7, delay=0.3)], 0.1)
    means = [model.advance(np.array([1.0]))[0] for _ in range(3)]
    assert means[:2] == [0.0, 0.0] and means[2] > 0.0
    model.reset()
    assert model.speed[0] == 0.0 and not model.history.any()
