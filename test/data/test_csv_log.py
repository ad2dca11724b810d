"""CSV logs: round trip and errors with file, line and column."""

import numpy as np
import pytest

from hydrodrive_ros.data.csv_log import read_log, write_log
from hydrodrive_ros.data.log_table import LogError


def write(path, text):
    path.write_text(text)
    return path


def test_round_trip_with_extra_and_optional_columns(tmp_path):
    n = 700
    t = np.arange(n) * 0.1
    u = np.clip(np.sin(t), -1, 1)
    path = tmp_path / "log.csv"
    write_log(path, t, u, np.full(n, 1500.0), np.abs(u) * 2, v_ref=u * 2)
    text = path.read_text().splitlines()
    path.write_text("\n".join([text[0] + ",extra"] + [line + ",x" for line in text[1:]]) + "\n")
    table = read_log(path)
    assert len(table) == n and table.v_ref is not None
    np.testing.assert_allclose(table.u, u, atol=1e-6)
    np.testing.assert_allclose(table.omega, 25.0)


def test_missing_column_names_header_line(tmp_path):
    path = write(tmp_path / "a.csv", "t,u,y\n0,0,0\n")
    with pytest.raises(LogError, match=r"a.csv: line 1: missing column 'engine_rpm'"):
        read_log(path)


def test_non_numeric_names_line_and_column(tmp_path):
    rows = "".join(f"{k * 0.1:.1f},0.1,745,{'abc' if k == 4 else '0.2'}\n" for k in range(10))
    path = write(tmp_path / "b.csv", "t,u,engine_rpm,y\n" + rows)
    with pytest.raises(LogError, match=r"b.csv: line 6: column 'y': 'abc' is not a number"):
        read_log(path)


def test_missing_file_and_empty_file(tmp_path):
    with pytest.raises(LogError, match="file not found"):
        read_log(tmp_path / "none.csv")
    with pytest.raises(LogError, match="empty file"):
        read_log(write(tmp_path / "e.csv", ""))
