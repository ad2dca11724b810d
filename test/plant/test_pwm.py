import numpy as np

from hydrodrive_ros.plant.pwm import command_to_duties, duties_to_command, quantise


def test_full_scale_and_direction():
    a, b = command_to_duties(np.array([1.0, -1.0, 0.0, 0.5, -0.25]))
    assert a.tolist() == [255, 0, 0, 128, 0]
    assert b.tolist() == [0, 255, 0, 0, 64]


def test_saturation_and_nan_are_safe():
    a, b = command_to_duties(np.array([1.7, -3.0, np.nan]))
    assert a.tolist() == [255, 0, 0] and b.tolist() == [0, 255, 0]


def test_never_both_solenoids():
    a, b = command_to_duties(np.linspace(-1, 1, 1001))
    assert not np.any((a > 0) & (b > 0))
    assert np.isnan(duties_to_command(3, 4))


def test_quantise_is_8_bit_grid():
    assert quantise(0.1) == np.round(0.1 * 255) / 255
    assert np.max(np.abs(quantise(np.linspace(-1, 1, 999)) - np.linspace(-1, 1, 999))) <= 0.5 / 255 + 1e-12
