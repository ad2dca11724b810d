"""The paper's open-loop excitation and its file format (t, u, engine_rpm)."""

import numpy as np
import pytest

from hydrodrive_ros.cli import main
from hydrodrive_ros.data.experiment import ExperimentSettings, block, excitation, read_experiment
from hydrodrive_ros.data.log_table import LogError


def test_block_has_triangles_and_steps_on_both_sides():
    u = block(ExperimentSettings())
    assert u.max() == pytest.approx(1.0) and u.min() == pytest.approx(-1.0)
    du = np.diff(u)
    assert np.isclose(np.abs(du[np.abs(du) < 0.05]).max(), 0.02)  # triangle slope 0.2/s at 0.1 s
    jumps = np.abs(du[np.abs(du) > 0.05])
    assert np.any(np.isclose(jumps, 0.1)) and np.any(np.isclose(jumps, 2.0))  # small steps and across zero
    signs = np.sign(u[u != 0])
    assert np.count_nonzero(np.diff(signs)) >= 8  # many zero crossings for the backlash


def test_blocks_at_several_engine_speeds_and_holdout_sees_every_kind():
    t, u, rpm = excitation()
    assert sorted(set(rpm)) == [745.0, 1100.0, 1500.0, 2200.0]
    assert np.allclose(np.diff(t), 0.1)
    late = u[int(0.7 * len(u)):]
    assert late.max() == pytest.approx(1.0) and late.min() == pytest.approx(-1.0)


def test_cli_writes_a_file_the_controller_format_reads(tmp_path, capsys):
    out = tmp_path / "exp.csv"
    assert main(["experiment", "--out", str(out), "--rpm", "800,1600", "--amplitude", "0.5"]) == 0
    t, u, rpm = read_experiment(out)
    assert out.read_text().splitlines()[0] == "t,u,engine_rpm"
    assert np.abs(u).max() == pytest.approx(0.5) and set(rpm) == {800.0, 1600.0}
    pytest.importorskip("hydrodrive_ros.loop.open_loop")
    from hydrodrive_ros.loop.open_loop import parse_experiment

    parsed = parse_experiment(out.read_text(), 0.1, str(out))
    np.testing.assert_allclose(parsed.u, u)


def test_cli_simulate_writes_a_log(tmp_path, capsys):
    out, log = tmp_path / "exp.csv", tmp_path / "log.csv"
    assert main(["experiment", "--out", str(out), "--duration", "100", "--simulate", str(log),
                 "--effect", "deadzone=0.05"]) == 0
    assert log.read_text().splitlines()[0] == "t,u,engine_rpm,y,v_ref"
    assert "deadzone=0.05" in capsys.readouterr().out


def test_bad_experiment_file_and_options(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,u,engine_rpm\n0,0,745\n0.1,1.5,745\n")
    with pytest.raises(LogError, match=r"bad.csv: line 3: column 'u'"):
        read_experiment(bad)
    assert main(["experiment", "--out", str(tmp_path / "x.csv"), "--amplitude", "2"]) == 2
    assert "--amplitude" in capsys.readouterr().err
