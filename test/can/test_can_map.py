"""CAN map: DBC ids and layout, encode/decode round trip, EEC1 error / not available, drops."""

import math

import cantools
import pytest

from hydrodrive_ros.can.can_map import (
    CanMap,
    CanMapConfig,
    CommandFrame,
    EncoderFrame,
    EngineSpeed,
    FrameDropped,
    crc8_j1850,
    engine_speed_from_raw,
)
from hydrodrive_ros.parameters import ParameterError


@pytest.fixture(scope="module")
def cmap():
    return CanMap()


def test_ids_follow_j1939(cmap):
    assert cmap.engine.message.frame_id == 0x0CF00400  # EEC1, PGN 61444, SA 0
    assert [e.message.frame_id for e in cmap.encoders] == [0x18FF1020, 0x18FF1120, 0x18FF1220, 0x18FF1320]
    assert [e.message.frame_id for e in cmap.commands] == [0x0CFF2027, 0x0CFF2127, 0x0CFF2227, 0x0CFF2327]
    speed = cmap.engine.message.get_signal_by_name("EngSpeed")
    assert (speed.start, speed.length, speed.byte_order, speed.scale) == (24, 16, "little_endian", 0.125)


def test_crc8_j1850_check_value():
    assert crc8_j1850(b"123456789") == 0x4B  # the catalogue check value of CRC-8/SAE-J1850


def test_engine_speed_round_trip_and_bytes(cmap):
    frame = cmap.encode_engine_speed(745.0)
    assert frame.is_extended_id and frame.arbitration_id == 0x0CF00400
    raw = int.from_bytes(frame.data[3:5], "little")  # J1939 bytes 4-5
    assert raw == 745.0 / 0.125
    decoded = cmap.decode_message(frame)
    assert decoded == EngineSpeed(745.0, "ok", raw)
    assert decoded.rev_s == pytest.approx(745.0 / 60.0)
    # cantools reading the same DBC sees the same physical value
    db = cantools.database.load_file(str(cmap.config.dbc_path))
    assert db.decode_message(frame.arbitration_id, frame.data)["EngSpeed"] == 745.0


@pytest.mark.parametrize("raw,status", [(0xFE00, "error"), (0xFE7F, "error"), (0xFEFF, "error"),
                                        (0xFF00, "not_available"), (0xFFFF, "not_available"),
                                        (0xFB00, "reserved")])
def test_engine_speed_invalid_ranges_never_give_a_number(cmap, raw, status):
    data = bytearray(cmap.encode_engine_speed(745.0).data)
    data[3:5] = raw.to_bytes(2, "little")
    decoded = cmap.decode(0x0CF00400, data)
    assert decoded.status == status and decoded.rpm is None and not decoded.valid
    assert math.isnan(decoded.rev_s)


def test_engine_speed_edges():
    assert engine_speed_from_raw(0).rpm == 0.0
    assert engine_speed_from_raw(0xFAFF).rpm == pytest.approx(8031.875)
    assert engine_speed_from_raw(0xFDFF).status == "reserved"


def test_encode_engine_fault_modes(cmap):
    assert cmap.decode_message(cmap.encode_engine_speed(745.0, "error")).status == "error"
    assert cmap.decode_message(cmap.encode_engine_speed(745.0, "not_available")).status == "not_available"
    assert cmap.decode_message(cmap.encode_engine_speed(None)).status == "not_available"


def test_encoder_round_trip_wraps_fields(cmap):
    frame = cmap.encode_encoder(2, 65536 + 17, 70000, 18)
    assert cmap.decode_message(frame) == EncoderFrame(2, 17, 70000 - 65536, 2)
    assert frame.data[4] == frame.data[5] == 0xFF  # unused bits sent as 1 (J1939)


def test_command_round_trip(cmap):
    frame = cmap.encode_command(3, 0, 255, 15)
    assert cmap.decode_message(frame) == CommandFrame(3, 0, 255, 15)
    with pytest.raises(ValueError, match="both solenoids"):
        cmap.encode_command(0, 10, 10, 0)


def test_bad_checksum_dropped_every_bit(cmap):
    frame = cmap.encode_encoder(0, 1234, 5678, 3)
    for byte in range(8):
        for bit in range(8):
            data = bytearray(frame.data)
            data[byte] ^= 1 << bit
            with pytest.raises(FrameDropped) as drop:
                cmap.decode(frame.arbitration_id, data)
            assert drop.value.reason == "checksum" and drop.value.kind == "encoder" and drop.value.index == 0


def test_checksum_covers_the_id(cmap):
    """A wheel-1 payload on the wheel-2 id is refused: the id is part of the checksum."""
    frame = cmap.encode_encoder(0, 1234, 5678, 3)
    with pytest.raises(FrameDropped, match="checksum"):
        cmap.decode(cmap.encoders[1].message.frame_id, frame.data)


@pytest.mark.parametrize("length", [0, 1, 7, 9])
def test_wrong_length_dropped(cmap, length):
    for frame in (cmap.encode_engine_speed(800.0), cmap.encode_encoder(1, 1, 1, 1), cmap.encode_command(1, 1, 0, 1)):
        data = (bytes(frame.data) + b"\0\0")[:length]
        with pytest.raises(FrameDropped) as drop:
            cmap.decode(frame.arbitration_id, data)
        assert drop.value.reason == "length"


def test_unknown_id_ignored(cmap):
    assert cmap.decode(0x123, b"\x01\x02") is None
    assert cmap.decode(0x18FEF100, bytes(8)) is None  # CCVS: J1939 but not on our map
    assert not cmap.is_known(0x123) and cmap.kind_of(0x0CF00400) == "engine"


def test_names_are_configuration(tmp_path, cmap):
    """Another vehicle: different message / signal names and ids in its own DBC, same code."""
    text = cmap.config.dbc_path.read_text().replace("EngSpeed", "EngineRPM").replace("PulseCount", "Ticks")
    text = text.replace("2566852640 WheelEncoder1", "2566852641 FrontLeft")  # SA 0x21
    dbc = tmp_path / "other.dbc"
    dbc.write_text(text)
    other = CanMap(CanMapConfig(dbc_file=str(dbc), engine_speed_signal="EngineRPM", pulse_count_signal="Ticks",
                                encoder_messages=("FrontLeft", "WheelEncoder2", "WheelEncoder3", "WheelEncoder4")))
    frame = other.encode_encoder(0, 42, 100, 1)
    assert frame.arbitration_id == 0x18FF1021
    assert other.decode_message(frame) == EncoderFrame(0, 42, 100, 1)
    assert other.decode_message(other.encode_engine_speed(1000.0)).rpm == 1000.0


def test_configuration_errors_name_the_problem(tmp_path):
    with pytest.raises(ParameterError, match="dbc_file.*not found"):
        CanMap(CanMapConfig(dbc_file=str(tmp_path / "missing.dbc")))
    with pytest.raises(ParameterError, match="'Nope' is not in"):
        CanMap(CanMapConfig(engine_message="Nope"))
    with pytest.raises(ParameterError, match="has no signal 'Rpm'"):
        CanMap(CanMapConfig(engine_speed_signal="Rpm"))
    bad = tmp_path / "bad.dbc"
    bad.write_text("this is not a dbc")
    with pytest.raises(ParameterError, match="not a valid DBC"):
        CanMap(CanMapConfig(dbc_file=str(bad)))
