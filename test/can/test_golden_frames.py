"""Golden frames: the byte layout and CRC-8 of every message of config/hydrodrive.dbc, pinned by
bytes written out here, in both directions (encode gives these bytes, decoding them gives the
values). The checksums were computed with the bit-by-bit CRC-8/SAE-J1850 below, which shares no
code with the package's table-driven ``crc8_j1850`` / ``CanMap.checksum``: changing the id's byte
order, the init/xor-out value or which bytes the checksum covers breaks these tests.

Layout (DBC, little-endian, J1939: unused bits sent as 1):
  encoder:  PulseCount b0-1 | SampleTime b2-3 | 0xFF 0xFF | 0xF0 + AliveCounter | CRC
  command:  DutyA b0 | DutyB b1 | 0xFF x4 | 0xF0 + AliveCounter | CRC
  EEC1:     0xFF x3 | EngSpeed (0.125 rpm/bit) b3-4 | 0xFF x3 (no CRC)
CRC: over data bytes 0-6, then the 29-bit id as 4 bytes little-endian.
"""

import pytest

from bench.fuzz_targets import crc8_bitwise  # the independent, bit-by-bit reference CRC
from hydrodrive_ros.can.can_map import CanMap, CommandFrame, EncoderFrame, EngineSpeed

# (message, id, decoded fields, bytes on the bus)
ENCODER_GOLDEN = [
    ("WheelEncoder1", 0x18FF1020, EncoderFrame(0, 0x1234, 0xBEEF, 5), "3412EFBEFFFFF550"),
    ("WheelEncoder2", 0x18FF1120, EncoderFrame(1, 0x2345, 0xBEEE, 10), "4523EEBEFFFFFAE4"),
    ("WheelEncoder3", 0x18FF1220, EncoderFrame(2, 0x3456, 0xBEED, 15), "5634EDBEFFFFFFFE"),
    ("WheelEncoder4", 0x18FF1320, EncoderFrame(3, 0x4567, 0xBEEC, 4), "6745ECBEFFFFF43F"),
]
COMMAND_GOLDEN = [
    ("PumpCommand1", 0x0CFF2027, CommandFrame(0, 200, 0, 0), "C800FFFFFFFFF07B"),
    ("PumpCommand1", 0x0CFF2027, CommandFrame(0, 0, 255, 15), "00FFFFFFFFFFFF36"),
    ("PumpCommand2", 0x0CFF2127, CommandFrame(1, 200, 0, 0), "C800FFFFFFFFF0F4"),
    ("PumpCommand2", 0x0CFF2127, CommandFrame(1, 0, 255, 15), "00FFFFFFFFFFFFB9"),
    ("PumpCommand3", 0x0CFF2227, CommandFrame(2, 200, 0, 0), "C800FFFFFFFFF078"),
    ("PumpCommand3", 0x0CFF2227, CommandFrame(2, 0, 255, 15), "00FFFFFFFFFFFF35"),
    ("PumpCommand4", 0x0CFF2327, CommandFrame(3, 200, 0, 0), "C800FFFFFFFFF0F7"),
    ("PumpCommand4", 0x0CFF2327, CommandFrame(3, 0, 255, 15), "00FFFFFFFFFFFFBA"),
]
# (rpm or None, status, raw SPN 190, bytes)
ENGINE_GOLDEN = [
    (1500.0, "ok", 12000, "FFFFFFE02EFFFFFF"),
    (745.0, "ok", 5960, "FFFFFF4817FFFFFF"),
    (8031.875, "ok", 0xFAFF, "FFFFFFFFFAFFFFFF"),
    (None, "error", 0xFE00, "FFFFFF00FEFFFFFF"),
    (None, "not_available", 0xFFFF, "FFFFFFFFFFFFFFFF"),
]


@pytest.fixture(scope="module")
def cmap():
    return CanMap()


def test_independent_crc_has_the_catalogue_check_value():
    assert crc8_bitwise(b"123456789") == 0x4B


@pytest.mark.parametrize("name,frame_id,fields,golden", ENCODER_GOLDEN + COMMAND_GOLDEN)
def test_golden_checksum_is_crc8_over_data_then_id_le(name, frame_id, fields, golden):
    data = bytes.fromhex(golden)
    assert data[7] == crc8_bitwise(data[:7] + frame_id.to_bytes(4, "little"))


def test_every_dbc_message_has_golden_frames(cmap):
    names = {m.name for m in cmap.db.messages}
    golden = {g[0] for g in ENCODER_GOLDEN + COMMAND_GOLDEN} | {"EEC1"}
    assert names == golden
    assert {m.name: m.frame_id for m in cmap.db.messages} == {
        "EEC1": 0x0CF00400, **{g[0]: g[1] for g in ENCODER_GOLDEN + COMMAND_GOLDEN}}


@pytest.mark.parametrize("name,frame_id,fields,golden", ENCODER_GOLDEN)
def test_encoder_frames_both_directions(cmap, name, frame_id, fields, golden):
    msg = cmap.encode_encoder(fields.index, fields.count, fields.sample_time_ms, fields.alive)
    assert (msg.arbitration_id, msg.is_extended_id, msg.data.hex().upper()) == (frame_id, True, golden)
    assert cmap.decode(frame_id, bytes.fromhex(golden)) == fields


@pytest.mark.parametrize("name,frame_id,fields,golden", COMMAND_GOLDEN)
def test_command_frames_both_directions(cmap, name, frame_id, fields, golden):
    msg = cmap.encode_command(fields.index, fields.duty_a, fields.duty_b, fields.alive)
    assert (msg.arbitration_id, msg.is_extended_id, msg.data.hex().upper()) == (frame_id, True, golden)
    assert cmap.decode(frame_id, bytes.fromhex(golden)) == fields


@pytest.mark.parametrize("rpm,status,raw,golden", ENGINE_GOLDEN)
def test_eec1_frames_both_directions(cmap, rpm, status, raw, golden):
    msg = cmap.encode_engine_speed(rpm, status)
    assert (msg.arbitration_id, msg.is_extended_id, msg.data.hex().upper()) == (0x0CF00400, True, golden)
    assert cmap.decode(0x0CF00400, bytes.fromhex(golden)) == EngineSpeed(rpm, status, raw)


@pytest.mark.parametrize("name,frame_id,fields,golden", ENCODER_GOLDEN + COMMAND_GOLDEN)
def test_golden_frame_with_any_single_byte_changed_is_dropped(cmap, name, frame_id, fields, golden):
    from hydrodrive_ros.can.can_map import FrameDropped

    data = bytes.fromhex(golden)
    for i in range(8):
        bad = bytearray(data)
        bad[i] ^= 0x01
        with pytest.raises(FrameDropped, match="checksum"):
            cmap.decode(frame_id, bytes(bad))
