"""Regressions found by the fuzz campaign (issue 9): CSV logs that were read silently wrong or
raised a traceback instead of a one-line error naming the file and the line."""

import pytest

from hydrodrive_ros.data import csv_log
from hydrodrive_ros.data.log_table import LogError

HEADER = "t,u,engine_rpm,y"


def rows(n: int = 100) -> list[str]:
    return [f"{0.1 * k:.1f},0.5,{1000 + k},{1.0 + k / 1000:.3f}" for k in range(n)]


def read(tmp_path, data: bytes):
    path = tmp_path / "log.csv"
    path.write_bytes(data)
    return csv_log.read_log(path, min_duration=1.0)


def test_an_extra_cell_in_a_row_is_an_error_not_a_shifted_column(tmp_path):
    lines = [HEADER, *rows()]
    lines[6] = "0.5,0.5,0.5,1005,1.005"  # u repeated: engine_rpm would read 0.5, y 1005
    with pytest.raises(LogError, match=r"log.csv: line 7: 5 cells, the header has 4"):
        read(tmp_path, "\n".join(lines).encode())


def test_a_missing_cell_is_an_error(tmp_path):
    lines = [HEADER, *rows()]
    lines[3] = "0.2,1002,1.002"
    with pytest.raises(LogError, match=r"line 4: 3 cells"):
        read(tmp_path, "\n".join(lines).encode())


def test_non_utf8_bytes_name_the_line(tmp_path):
    data = "\n".join([HEADER, *rows()]).encode()
    cut = data.index(b"\n", 200)
    with pytest.raises(LogError, match=r"log.csv: line \d+: not UTF-8 text \(byte 0xFF\)"):
        read(tmp_path, data[:cut] + b"\xff" + data[cut:])


def test_a_huge_field_is_a_one_line_error(tmp_path):
    lines = [HEADER, *rows()]
    lines[10] = lines[10] + "7" * 200_000
    with pytest.raises(LogError) as err:
        read(tmp_path, "\n".join(lines).encode())
    assert "log.csv: line 11" in str(err.value) and "\n" not in str(err.value)


def test_a_column_named_twice_is_an_error(tmp_path):
    with pytest.raises(LogError, match="column 'u' appears twice"):
        read(tmp_path, "\n".join(["t,u,engine_rpm,y,u", *(r + ",0" for r in rows())]).encode())


def test_a_byte_order_mark_is_allowed(tmp_path):
    table = read(tmp_path, b"\xef\xbb\xbf" + "\n".join([HEADER, *rows()]).encode())
    assert len(table) == 100
