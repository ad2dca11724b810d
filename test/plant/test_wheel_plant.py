import numpy as np
import pytest

from hydrodrive_ros.parameters import PlantEffects, WheelParams
from hydrodrive_ros.plant.wheel_plant import Plant

WHEEL = WheelParams(K=0.162, a=0.724, backlash=0.719)


def test_eq1_with_delay_by_hand():
    plant = Plant([WHEEL], 0.1, noise=False)
    v1 = plant.step(1.0, 12.5).speed[0]
    v2 = plant.step(1.0, 12.5).speed[0]
    assert v1 == pytest.approx(0.162 * 0.276 * 12.5)  # eq. 1: u[0] acts on the next sample
    assert v2 == pytest.approx(0.724 * v1 + v1)


def test_extra_dead_time():
    plant = Plant([WheelParams(K=0.162, a=0.724, backlash=0.0, delay=0.3)], 0.1, noise=False)
    speeds = [plant.step(1.0, 12.5).speed[0] for _ in range(4)]
    assert speeds[:2] == [0.0, 0.0] and speeds[2] == pytest.approx(0.162 * 0.276 * 12.5)


def test_steady_state_speed_and_pulses():
    plant = Plant([WHEEL], 0.1, noise=False)
    trace = plant.run(np.full((200, 1), 0.5), 20.0)
    assert trace.speed[-1, 0] == pytest.approx(0.162 * (128 / 255) * 20.0, rel=1e-6)  # K u omega, 8-bit u
    rate = np.diff(trace.pulses[-101:, 0]).mean() * (4.7 / 2500) / 0.1
    assert rate == pytest.approx(trace.speed[-1, 0], rel=0.01)


def test_reversal_hides_motion_until_gap_closes():
    plant = Plant([WHEEL], 0.1, noise=False, initial_gap=1.0)
    forward = plant.run(np.full((50, 1), 0.5), 12.5)
    back = plant.run(np.full((50, 1), -0.5), 12.5)
    peak = int(np.argmax(back.position[:, 0]))  # the lag carries the wheel on a little
    travel_back = back.position[peak, 0] - back.position[peak:, 0]
    still = back.pulses[peak:, 0] == back.pulses[peak, 0]
    assert travel_back[still].max() <= WHEEL.backlash + 1e-9
    assert travel_back[~still].min() > WHEEL.backlash - 0.01
    assert not still[-1] and forward.pulses[-1, 0] > 0


def test_run_equals_step_with_noise_and_effects():
    wheels = [WHEEL, WheelParams(K=0.164, a=0.769, backlash=0.587, delay=0.2)]
    fx = PlantEffects(deadzone=0.05, rate_limit=3.0)
    u = np.sin(np.linspace(0, 12, 300))[:, None] * np.array([1.0, 0.7])
    a = Plant(wheels, 0.1, effects=fx, rng=5)
    b = Plant(wheels, 0.1, effects=fx, rng=5)
    stepped = [a.step(row, 15.0) for row in u]
    batch = b.run(u, 15.0)
    # the batch path adds in the same order as step: identical to the last bit
    np.testing.assert_array_equal(batch.speed, [s.speed for s in stepped])
    np.testing.assert_array_equal(batch.position, [s.position for s in stepped])
    np.testing.assert_array_equal(batch.sensor, [s.sensor for s in stepped])
    np.testing.assert_array_equal(batch.pulses, [s.pulses for s in stepped])


def test_finer_step_keeps_100ms_behaviour():
    coarse = Plant([WHEEL], 0.1, noise=False).run(np.full((100, 1), 0.4), 12.5)
    fine = Plant([WHEEL], 0.01, noise=False).run(np.full((1000, 1), 0.4), 12.5)
    assert fine.speed[-1, 0] == pytest.approx(coarse.speed[-1, 0], rel=1e-6)
    assert fine.position[-1, 0] == pytest.approx(coarse.position[-1, 0], abs=0.05)


def test_noise_level_matches_eq3():
    plant = Plant([WHEEL], 0.1, rng=0)
    trace = plant.run(np.full((3000, 1), 0.6), 20.0)
    y = np.diff(trace.pulses[500:, 0]) * (4.7 / 2500) / 0.1
    assert np.std(y) / np.mean(y) == pytest.approx(0.039, rel=0.15)
