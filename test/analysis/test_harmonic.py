import numpy as np
import pytest

from hydrodrive_ros.analysis.harmonic import first_harmonic, whole_periods


def test_phasor_of_a_shifted_sine_by_hand():
    t = np.arange(0, 20, 0.01)
    x = 0.5 + 2.0 * np.sin(1.5 * t - np.pi / 4)  # sin(wt + p) = Re(e^{j(wt + p - pi/2)})
    fit = first_harmonic(x, t, 1.5)
    assert abs(fit.phasor) == pytest.approx(2.0, rel=1e-6)
    assert np.angle(fit.phasor) == pytest.approx(-np.pi / 4 - np.pi / 2, abs=1e-6)
    assert fit.offset == pytest.approx(0.5, abs=1e-6) and fit.residual_rms < 1e-9


def test_whole_periods_counts_back_from_the_end():
    t = np.arange(0, 10.001, 0.1)
    mask = whole_periods(t, 2 * np.pi, 3)  # period 1 s
    assert t[mask][0] == pytest.approx(7.1) and t[mask][-1] == pytest.approx(10.0)
