import numpy as np
import pytest

from hydrodrive_ros.analysis.margin import dominant_frequency, margin_from_grid, margin_search


@pytest.fixture(scope="module")
def margin(system):
    # coarse grid, one noise realisation, the reported hold level only: a few seconds
    return margin_search(system.wheels["wheel_1"], system.control, factors=np.arange(1.0, 3.01, 0.1),
                         levels=(0.1,), realisations=1, encoder=system.encoder)


# What is reproduced (paper, Fig. 4 / section 3): with the 0.72 m backlash the loop starts to
# oscillate at about 1.8 times the published integral gain (the linear loop without backlash: 3.11
# times, test below), in a limit cycle of about 2 rad/s. Measured here (seeded, 0.1 grid, hold level
# 0.1): margin 1.9 (paper 1.8, one grid step above), limit cycle 2.66 rad/s (paper 2.0: 33 % faster).
# Pinned so that a change of the plant, the observer or the search that moves the margin by one grid
# step (0.1) or the frequency by more than 0.1 rad/s fails.
MEASURED_MARGIN = 1.9
MEASURED_LIMIT_CYCLE_RAD_S = 2.658


def test_margin_gain_is_the_measured_one_near_the_papers_1_8(margin):
    assert margin.margin_gain == pytest.approx(MEASURED_MARGIN, abs=0.05)
    assert abs(margin.margin_gain - 1.8) <= 0.1 + 1e-9  # within one grid step of the paper


def test_limit_cycle_frequency_is_the_measured_one_near_the_papers_2_rad_s(margin):
    assert margin.limit_cycle_rad_s == pytest.approx(MEASURED_LIMIT_CYCLE_RAD_S, abs=0.1)


def test_backlash_oscillates_below_the_linear_limit(margin):
    # without backlash the loop K*omega*k_i/(z-1) * (1-a)/(z-a) is stable up to loop gain 1
    assert margin.loop_gain_at_margin < 0.9
    assert not margin.oscillating[0, 0] and margin.oscillating[-1, 0]


def test_without_backlash_the_margin_is_the_linear_limit(system):
    import dataclasses

    # char. polynomial (z-1)(z-a) + g(1-a): |z| = 1 at loop gain g = K omega k_i = 1, i.e. G = 3.11,
    # at cos(theta) = (1+a)/2: theta = 0.532 rad per 0.1 s sample = 5.3 rad/s
    wheel = dataclasses.replace(system.wheels["wheel_1"], backlash=0.0)
    result = margin_search(wheel, system.control, factors=[2.0, 2.5, 2.8, 3.2, 3.4], levels=(0.1,),
                           realisations=1)
    assert result.margin_gain == 3.2
    assert result.limit_cycle_rad_s == pytest.approx(5.3, abs=0.2)


def test_margin_from_grid_rule():
    f = np.array([1.0, 1.1, 1.2, 1.3])
    assert margin_from_grid(f, np.array([False, True, False, True]), f * 2) == (1.3, 2.6)
    assert margin_from_grid(f, np.array([True] * 4), f) == (1.0, 1.0)
    assert margin_from_grid(f, np.array([True, True, True, False]), f) == (None, None)


def test_dominant_frequency_of_a_sine():
    t = np.arange(0, 30, 0.1)
    assert dominant_frequency(np.sin(2.5 * t)[:, None], 0.1)[0] == pytest.approx(2.5, abs=0.01)


def test_gap_aware_margin_search_scales_its_own_integral_gain(system):
    from hydrodrive_ros.analysis.margin import scaled_gains

    control, tuning = scaled_gains(system.control, system.gap_aware, "gap_aware", 3.0)
    assert control == system.control and tuning.k_i == pytest.approx(3.0 * system.gap_aware.k_i)
    paper, same = scaled_gains(system.control, system.gap_aware, "stiff", 2.0)
    assert paper.k_i_stiff == paper.k_i_soft == pytest.approx(0.32) and same == system.gap_aware
    result = margin_search(system.wheels["wheel_1"], system.control, factors=[1.0, 2.0], levels=(0.1, 0.5),
                           realisations=1, variant="gap_aware", gap_aware=system.gap_aware)
    assert result.margin_gain is None and not result.oscillating.any()  # no limit cycle up to 2x
