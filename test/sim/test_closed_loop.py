import numpy as np
import pytest

from hydrodrive_ros.sim import metrics, profiles
from hydrodrive_ros.sim.closed_loop import simulate_closed_loop, simulate_open_loop


def test_closed_loop_tracks_constant_setpoint(system):
    r = np.full(400, 1.5)
    res = simulate_closed_loop(r, 1200 / 60, system.wheel_list, system.control)
    assert np.all(np.abs(res.v[-100:].mean(axis=0) - 1.5) < 0.03)
    assert np.all(res.mode[-1] == 1)  # stiff forward once the gap is closed


def test_paper_profile_three_mode_changes_sign_only_with_setpoint(system):
    r = profiles.load("paper_ramp_step", 0.1)
    res = simulate_closed_loop(r, 745 / 60, system.wheel_list, system.control)
    assert metrics.sign_changes(res.u).tolist() == [4, 4, 4, 4]
    assert not metrics.limit_cycle(res.r, res.v, res.dt).any()
    soft = simulate_closed_loop(r, 745 / 60, system.wheel_list, system.control, variant="soft")
    assert np.all(metrics.iae(res.r, res.v, 0.1) < metrics.iae(soft.r, soft.v, 0.1))


def test_substeps_close_to_100ms_plant(system):
    r = profiles.load("paper_ramp", 0.1)
    coarse = simulate_closed_loop(r, 745 / 60, system.wheel_list[:1], system.control, noise=False)
    fine = simulate_closed_loop(r, 745 / 60, system.wheel_list[:1], system.control, noise=False, substeps=10)
    iae_c, iae_f = metrics.iae(coarse.r, coarse.v, 0.1)[0], metrics.iae(fine.r, fine.v, 0.1)[0]
    assert iae_f == pytest.approx(iae_c, rel=0.25)


def test_open_loop_convention(system):
    u = np.r_[np.zeros(5), np.full(100, 0.5)]
    res = simulate_open_loop(u, 20.0, system.wheel_list[:1], noise=False, initial_gap=1.0)
    assert res.v[5, 0] == 0.0 and res.v[6, 0] > 0.0  # u[5] sent at t[5] shows in y[6]
    assert res.y[-1, 0] == pytest.approx(0.162 * (128 / 255) * 20.0, rel=0.03)


def test_plant_may_differ_from_the_controllers_model(system):
    import dataclasses

    r = np.full(200, 1.0)
    wheel = system.wheel_list[0]
    stiffer = [dataclasses.replace(wheel, K=1.2 * wheel.K)]
    res = simulate_closed_loop(r, 1500 / 60, [wheel], system.control, noise=False, variant="gap_aware",
                               plant_wheels=stiffer)
    assert res.gain_correction[-1, 0] == pytest.approx(1.2, abs=0.02)
    assert res.backlash_estimate[-1, 0] == wheel.backlash and not res.gap_open[-1, 0]
    with pytest.raises(ValueError, match="plant_wheels"):
        simulate_closed_loop(r, 20.0, [wheel], system.control, plant_wheels=stiffer * 2)
