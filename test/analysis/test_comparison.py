import pytest

from hydrodrive_ros.analysis.comparison import PROFILES, compare


@pytest.fixture(scope="module")
def figures(system):
    return compare(system.wheels["wheel_1"], system.control, encoder=system.encoder).figures()


# IAE (m) of the true speed over both profiles at 745 rpm, seed 3, as measured; 2 % is less than
# the spread over noise seeds (three-mode 7.41-7.72 m over seeds 1-5), so a change of the controller
# or the plant that moves a variant's IAE by more than that fails.
MEASURED_IAE_M = {"stiff": 8.459, "soft": 8.536, "three_mode": 7.408}


def test_all_variants_and_profiles(figures):
    assert set(figures) == {"stiff", "soft", "three_mode"}
    for variant, row in figures.items():
        assert set(row["profiles"]) == set(PROFILES)
        assert row["iae_m"] == pytest.approx(MEASURED_IAE_M[variant], rel=0.02)
        assert row["iae_m"] == pytest.approx(sum(p["iae_m"] for p in row["profiles"].values()), abs=1e-3)
        assert row["limit_cycle"] is False  # no variant cycles on the paper's profiles at the published gains


def test_three_mode_reverses_only_when_the_setpoint_does(figures):
    # the ramp changes sign once, the steps twice
    assert figures["three_mode"]["profiles"]["paper_ramp"]["sign_changes"] == 1
    assert figures["three_mode"]["profiles"]["paper_steps"]["sign_changes"] == 2
    assert figures["three_mode"]["sign_changes"] <= min(figures[v]["sign_changes"] for v in ("stiff", "soft"))


def test_three_mode_has_the_smallest_iae(figures):
    assert figures["three_mode"]["iae_m"] < min(figures[v]["iae_m"] for v in ("stiff", "soft"))


def test_further_variants_beside_the_paper(system):
    extra = compare(system.wheels["wheel_1"], system.control, encoder=system.encoder, variants=("gap_aware",),
                    gap_aware=system.gap_aware).figures()
    assert set(extra) == {"gap_aware"}
    assert extra["gap_aware"]["profiles"]["paper_ramp"]["sign_changes"] == 1
    assert not extra["gap_aware"]["limit_cycle"]
