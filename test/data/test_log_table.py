"""Log table validation: every bad input gives one error naming file, line and column."""

import numpy as np
import pytest

from hydrodrive_ros.data.log_table import LogError, build_table, parts_mask


def columns(n=1000, **over):
    t = np.arange(n) * 0.1
    cols = {"t": t, "u": np.sin(t / 5), "engine_rpm": np.full(n, 745.0), "y": np.abs(np.sin(t / 5))}
    cols.update(over)
    return cols


def test_valid_table_has_one_part():
    table = build_table("x.csv", columns())
    assert table.parts == [(0, 1000)] and not table.gaps
    assert table.duration == pytest.approx(100.0)


def test_missing_column():
    cols = columns()
    del cols["engine_rpm"]
    with pytest.raises(LogError, match=r"x.csv: missing column 'engine_rpm'"):
        build_table("x.csv", cols)


def test_non_finite_value_names_line_and_column():
    y = columns()["y"].copy()
    y[10] = np.nan
    with pytest.raises(LogError, match=r"x.csv: line 12: column 'y'"):
        build_table("x.csv", columns(y=y))


def test_time_not_increasing():
    t = columns()["t"].copy()
    t[20] = t[19]
    with pytest.raises(LogError, match=r"line 22: column 't': time not increasing"):
        build_table("x.csv", columns(t=t))


def test_wrong_sample_period():
    with pytest.raises(LogError, match=r"column 't': wrong sample period 0.2 s"):
        build_table("x.csv", columns(t=np.arange(1000) * 0.2))
    t = columns()["t"].copy()
    t[50:] -= 0.07  # one step of 0.03 s
    with pytest.raises(LogError, match=r"line 52: column 't': wrong sample period"):
        build_table("x.csv", columns(t=t))


def test_u_outside_range():
    u = columns()["u"].copy()
    u[3] = 1.5
    with pytest.raises(LogError, match=r"line 5: column 'u': 1.5 is outside \[-1, 1\]"):
        build_table("x.csv", columns(u=u))


def test_negative_y_is_refused():
    y = columns()["y"].copy()
    y[7] = -0.2
    with pytest.raises(LogError, match=r"line 9: column 'y'.*unsigned"):
        build_table("x.csv", columns(y=y))


def test_too_short():
    with pytest.raises(LogError, match=r"too short to fit: 30.0 s"):
        build_table("x.csv", columns(n=300))


def test_gaps_are_reported_and_split_the_log():
    t = columns()["t"].copy()
    t[600:] += 2.0  # 2 s of missing samples
    table = build_table("x.csv", columns(t=t))
    assert table.parts == [(0, 600), (600, 1000)]
    assert len(table.gaps) == 1 and "line 601" in table.gaps[0].describe()
    assert any("gap of 2.10 s" in n for n in table.notes)


def test_invalid_rows_and_short_parts_are_reported_not_silently_dropped():
    invalid = np.zeros(1000, dtype=bool)
    invalid[500:505] = True
    invalid[520:523] = True  # leaves a 1.5 s part between the two invalid stretches
    table = build_table("x.csv", columns(), invalid=invalid, invalid_reason="samples without engine speed")
    assert table.parts == [(0, 500), (523, 1000)]
    assert sum("without engine speed" in n for n in table.notes) == 2
    assert any("shorter than 5 s and is not used" in n for n in table.notes)
    assert parts_mask(table).sum() == 500 + 477
