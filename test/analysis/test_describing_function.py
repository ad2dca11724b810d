import numpy as np
import pytest

from hydrodrive_ros.analysis.describing_function import describing_function, sensor_path


def classic_backlash(x_amplitude, gap):
    """Textbook describing function of backlash of total width ``gap`` for input x sin(wt)."""
    r = 1.0 - gap / x_amplitude
    re = (np.pi / 2 + np.arcsin(r) + r * np.sqrt(1 - r * r)) / np.pi
    im = -(1 - r * r) / np.pi
    return complex(re, im)


def test_no_backlash_signed_path_is_identity():
    df = describing_function([0.1, 1.0, 3.0], [0.5, 2.0, 8.0], backlash=0.0)
    np.testing.assert_allclose(df.gain, 1.0, atol=1e-6)
    np.testing.assert_allclose(df.phase_deg, 0.0, atol=1e-4)


def test_swing_inside_the_gap_gives_zero():
    # A / omega <= 0.2 m of position amplitude: at most 0.4 m peak to peak, inside a 0.7 m gap
    # (the sampled swing's peaks differ by micrometres from period to period, hence the tolerance)
    df = describing_function([0.1, 0.2], [1.0, 2.0], backlash=0.7)
    np.testing.assert_allclose(df.gain, 0.0, atol=1e-5)
    assert np.all(df.unsigned_mean < 1e-5)


def test_matches_the_classic_backlash_formula_in_position():
    amplitude, omega, gap = 1.0, 1.0, 0.719  # position amplitude 1 m
    df = describing_function([amplitude], [omega], backlash=gap, dt=0.001)
    expected = classic_backlash(amplitude / omega, gap)
    assert df.gain[0, 0] == pytest.approx(abs(expected), abs=2e-3)
    assert df.phase_deg[0, 0] == pytest.approx(np.degrees(np.angle(expected)), abs=0.3)


def test_gain_depends_on_frequency_not_only_amplitude():
    df = describing_function([0.5, 1.0, 2.0], [0.5, 1.0, 2.0, 4.0], backlash=0.719)
    column = df.gain[:, 1]  # A = 1 m/s at four frequencies
    assert np.all(np.diff(column) < 0) and column[0] > 0.8 and column[-1] == 0.0
    # but only through A / omega: doubling both leaves N unchanged
    assert df.gain[1, 1] == pytest.approx(df.gain[2, 2], abs=0.01)


def test_unsigned_output_is_abs_and_sign_restores_the_input():
    t = np.arange(0, 10, 0.01)
    v = np.sin(t)[:, np.newaxis]
    signed, unsigned = sensor_path(v, 0.01, 0.0)
    np.testing.assert_allclose(unsigned, np.abs(v), atol=1e-9)
    np.testing.assert_allclose(signed, v, atol=1e-9)
