"""candump -L format: write / read round trip, can-utils line shapes, errors with line numbers."""

import can
import pytest

from hydrodrive_ros.can.candump import CandumpWriter, format_line, parse_line, read, write
from hydrodrive_ros.parameters import ParameterError


def test_format_matches_candump_l():
    msg = can.Message(timestamp=1700000000.123456, arbitration_id=0x0CF00400, is_extended_id=True,
                      data=bytes.fromhex("FFFFFF4817FFFFFF"))
    assert format_line(msg, "vcan0") == "(1700000000.123456) vcan0 0CF00400#FFFFFF4817FFFFFF"
    std = can.Message(timestamp=1.5, arbitration_id=0x123, is_extended_id=False, data=b"\x01")
    assert format_line(std, "can0") == "(1.500000) can0 123#01"


@pytest.mark.parametrize("line", [
    "(1700000000.123456) vcan0 0CF00400#FFFFFF4817FFFFFF",
    "(0.000001) can0 123#",
    "(12.000000) can0 7FF#R",
    "(12.000000) can0 18FF1020#R8",
    "(5.250000) vcan0 123##1DEADBEEF",
    "(5.250000) vcan0 20000080#0000000000000000",
])
def test_line_round_trip(line):
    assert format_line(parse_line(line)) == line


def test_file_round_trip(tmp_path):
    msgs = [can.Message(timestamp=1700000000 + k / 50, arbitration_id=0x18FF1020 + (k % 4 << 8),
                        is_extended_id=True, data=bytes([k % 256] * 8)) for k in range(100)]
    path = tmp_path / "bus.log"
    assert write(path, msgs, "vcan0") == 100
    back = list(read(path))
    assert len(back) == 100
    for a, b in zip(msgs, back, strict=True):
        assert (a.arbitration_id, bytes(a.data), a.is_extended_id) == (b.arbitration_id, bytes(b.data), True)
        assert b.timestamp == pytest.approx(a.timestamp, abs=1e-6) and b.channel == "vcan0"


def test_writer_listener(tmp_path):
    path = tmp_path / "bus.log"
    writer = CandumpWriter(path, channel="vcan0")
    writer.on_message_received(can.Message(timestamp=2.0, arbitration_id=0x1, is_extended_id=False, data=b"\xAA"))
    writer.stop()
    assert path.read_text() == "(2.000000) vcan0 001#AA\n"


def test_malformed_line_names_file_and_line(tmp_path):
    path = tmp_path / "bad.log"
    path.write_text("(1.0) can0 123#00\n# comment\n\n(2.0) can0 123#0G\n")
    with pytest.raises(ParameterError, match=r"bad.log:4: not a candump -L line"):
        list(read(path))
    with pytest.raises(ParameterError, match="timestamp"):
        parse_line("1.0 can0 123#00")


@pytest.mark.parametrize("line,why", [
    ("(nan) vcan0 18FF1020#0000", "not a finite number"),
    ("(inf) vcan0 18FF1020#0000", "not a finite number"),
    ("(1.0) vcan0 123#000000000000000000", "9 data bytes in a classic CAN frame"),
    ("(1.0) vcan0 123##0" + "00" * 10, "10 data bytes: not a CAN FD frame length"),
])
def test_lines_that_parse_but_are_no_frame_are_refused(line, why):
    """Regression (fuzz, issue 9): NaN/inf timestamps and over-long payloads were accepted."""
    with pytest.raises(ParameterError, match=why):
        parse_line(line, "bus.log:7")
