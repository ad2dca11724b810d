import numpy as np
import pytest

from hydrodrive_ros.loop.open_loop import OpenLoopPlayer, PlayState, load_experiment, parse_experiment
from hydrodrive_ros.parameters import ParameterError

T = 0.1
GOOD = "t,u,engine_rpm\n0.0,0.0,745\n0.1,0.5,745\n0.2,-0.5,1200\n0.3,1.0,1200\n"
HEALTHY = np.ones(2, dtype=bool)
SLOW = np.array([0.1, 0.1])


def test_parse_good_file_and_extra_columns():
    exp = parse_experiment(GOOD, T, "x.csv")
    assert exp.u.tolist() == [0.0, 0.5, -0.5, 1.0]
    assert exp.engine_rpm.tolist() == [745, 745, 1200, 1200]
    assert len(exp) == 4 and exp.duration == pytest.approx(0.3)
    extra = parse_experiment("note,engine_rpm,u,t\na,745,0.1,0\nb,745,0.2,0.1\n", T)
    assert extra.u.tolist() == [0.1, 0.2]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"x.csv:1: empty file"),
        ("t,u\n0,0\n", r"x.csv:1: missing column 'engine_rpm' \(header: t,u\)"),
        ("t,u,engine_rpm\n", r"x.csv:1: no data rows"),
        ("t,u,engine_rpm\n0,0,745\n0.1,abc,745\n", r"x.csv:3:2: u: 'abc' is not a number"),
        ("t,u,engine_rpm\n0,0,745\n0.1,nan,745\n", r"x.csv:3:2: u: 'nan' is not a finite number"),
        ("t,u,engine_rpm\n0,0,745\n0.1,1.5,745\n", r"x.csv:3:2: u: 1.5 is outside \[-1, 1\]"),
        ("t,u,engine_rpm\n0,0,745\n0.1,0.5\n", r"x.csv:3: expected 3 fields like the header, got 2"),
        ("t,u,engine_rpm\n0,0,745\n0.1,0,-5\n", r"x.csv:3:3: engine_rpm: -5 must be positive"),
        ("t,u,engine_rpm\n0,0,745\n0.1,0,745\n0.1,0,745\n", r"x.csv:4:1: t: 0.1 does not increase"),
        ("t,u,engine_rpm\n0,0,745\n0.1,0,745\n\n0.3,0,745\n", r"x.csv:5:1: t: step of 0.2 s, expected the sample"),
    ],
)
def test_parse_errors_name_line_and_column(text, message):
    with pytest.raises(ParameterError, match=message):
        parse_experiment(text, T, "x.csv")


def test_load_missing_file(tmp_path):
    with pytest.raises(ParameterError, match="experiment file not found"):
        load_experiment(tmp_path / "none.csv", T)
    path = tmp_path / "e.csv"
    path.write_text(GOOD)
    assert load_experiment(path, T).source == str(path)


def player(selected=(True, False)):
    return OpenLoopPlayer(parse_experiment(GOOD, T), np.array(selected), T)


def test_playback_one_row_per_sample_on_selected_wheels_only():
    p = player()
    steps = [p.step(10.0 + k * T, SLOW, HEALTHY, 3.0) for k in range(6)]
    assert [s.row for s in steps] == [0, 1, 2, 3, -1, -1]
    assert [s.u[0] for s in steps] == [0.0, 0.5, -0.5, 1.0, 0.0, 0.0]
    assert all(s.u[1] == 0.0 for s in steps)
    assert [s.state for s in steps][3:] == [PlayState.RUNNING, PlayState.FINISHED, PlayState.FINISHED]
    assert p.progress == 1.0


def test_playback_follows_the_clock_under_jitter():
    p = player()
    times = [0.0, 0.104, 0.197, 0.302]  # timer jitter of a few ms
    assert [p.step(t, SLOW, HEALTHY, 3.0).row for t in times] == [0, 1, 2, 3]


def test_waits_for_healthy_inputs_and_pauses_without_losing_rows():
    p = player()
    sick = np.array([False, True])
    assert p.step(0.0, SLOW, sick, 3.0).state is PlayState.WAITING
    assert p.step(0.1, SLOW, HEALTHY, 3.0).row == 0  # starts when the data is good
    assert p.step(0.2, SLOW, HEALTHY, 3.0).row == 1
    paused = p.step(0.3, SLOW, sick, 3.0)
    assert paused.state is PlayState.PAUSED and paused.u.tolist() == [0.0, 0.0]
    assert p.step(0.4, SLOW, sick, 3.0).state is PlayState.PAUSED
    assert p.step(0.5, SLOW, HEALTHY, 3.0).row == 1  # resumes where it was
    assert p.step(0.6, SLOW, HEALTHY, 3.0).row == 2


def test_unselected_wheel_health_does_not_pause():
    p = player()
    assert p.step(0.0, SLOW, np.array([True, False]), 3.0).state is PlayState.RUNNING


def test_over_max_speed_aborts_for_good():
    p = player()
    p.step(0.0, SLOW, HEALTHY, 3.0)
    step = p.step(0.1, np.array([0.1, 3.2]), HEALTHY, 3.0)  # any wheel, even an unselected one
    assert step.state is PlayState.ABORTED and step.u.tolist() == [0.0, 0.0]
    assert "faster than max_speed 3 m/s" in step.reason
    later = p.step(0.2, SLOW, HEALTHY, 3.0)
    assert later.state is PlayState.ABORTED and later.u.tolist() == [0.0, 0.0]


def test_stale_speed_does_not_abort():
    p = player()
    assert p.step(0.0, np.array([np.nan, 0.1]), HEALTHY, 3.0).state is PlayState.RUNNING
