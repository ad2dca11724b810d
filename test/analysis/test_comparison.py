import pytest

from hydrodrive_ros.analysis.comparison import PROFILES, compare


@pytest.fixture(scope="module")
def figures(system):
    return compare(system.wheels["wheel_1"], system.control, encoder=system.encoder).figures()


def test_all_variants_and_profiles(figures):
    assert set(figures) == {"stiff", "soft", "three_mode"}
    for row in figures.values():
        assert set(row["profiles"]) == set(PROFILES)
        assert row["iae_m"] > 0 and isinstance(row["limit_cycle"], bool)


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
