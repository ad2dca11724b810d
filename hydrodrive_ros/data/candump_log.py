"""candump logs of the bus (as the demo and can_bridge write them) decoded into the log table.

Decoding uses the CAN map (config/hydrodrive.dbc through hydrodrive_ros.can.can_map): pump
command frames -> u (duties_to_command), EEC1 -> engine_rpm, encoder frames -> y.

The sample grid is the pump command frames of the chosen wheel: the controller sends one per
0.1 s cycle, so row k is the command u[k] sent at t[k]. y[k] is the speed from the latest
encoder frame at or before t[k] and the one latched 0.1 s of ECU time before it (pulse counts
and the ECU's own sample-time field, so bus jitter does not enter): the pulses counted over
the sample ending at t[k]. Rows without a fresh encoder frame or a valid engine speed become
gaps, reported with their reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrodrive_ros.can import candump
from hydrodrive_ros.can.can_map import CanMap, CanMapConfig, CommandFrame, EncoderFrame, EngineSpeed, FrameDropped
from hydrodrive_ros.data.log_table import LogError, LogTable, build_table
from hydrodrive_ros.parameters import EncoderParams, ParameterError
from hydrodrive_ros.pwm import duties_to_command

STALE_ENCODER_S = 0.25  # an encoder frame older than this at a command is no measurement
STALE_ENGINE_S = 0.5  # EEC1 older than this: no valid engine speed
WINDOW_MS = 100.0  # the measurement window (one controller sample)


@dataclass
class _Frames:
    cmd_t: list[float]
    cmd_u: list[float]
    cmd_line: list[int]
    enc_t: list[float]
    enc_count: list[int]
    enc_ms: list[int]
    eng_t: list[float]
    eng_rpm: list[float]
    dropped: dict[str, int]
    other: int = 0


def looks_like_candump(path: str | Path) -> bool:
    """True if the first non-comment line of ``path`` parses as a candump -L line."""
    try:
        with Path(path).open() as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    candump.parse_line(line)
                    return True
    except (OSError, UnicodeDecodeError, ParameterError):
        return False
    return False


def _collect(path: Path, can_map: CanMap, wheel: int) -> _Frames:
    f = _Frames([], [], [], [], [], [], [], [], {})
    try:
        handle = path.open()
    except FileNotFoundError as exc:
        raise LogError(f"{path}: file not found") from exc
    with handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            msg = candump.parse_line(line, f"{path}: line {number}")
            if msg.is_error_frame or msg.is_remote_frame:
                f.other += 1
                continue
            try:
                frame = can_map.decode_message(msg)
            except FrameDropped as drop:
                key = f"{drop.kind} {drop.index + 1} {drop.reason}"
                f.dropped[key] = f.dropped.get(key, 0) + 1
                continue
            if isinstance(frame, CommandFrame) and frame.index == wheel:
                f.cmd_t.append(msg.timestamp)
                f.cmd_u.append(float(duties_to_command(frame.duty_a, frame.duty_b)))
                f.cmd_line.append(number)
            elif isinstance(frame, EncoderFrame) and frame.index == wheel:
                f.enc_t.append(msg.timestamp)
                f.enc_count.append(frame.count)
                f.enc_ms.append(frame.sample_time_ms)
            elif isinstance(frame, EngineSpeed):
                f.eng_t.append(msg.timestamp)
                f.eng_rpm.append(frame.rpm if frame.valid else np.nan)
            else:
                f.other += 1
    return f


def _unwrap(values: np.ndarray, span: int) -> np.ndarray:
    steps = np.diff(values) % span
    return np.concatenate([[0], np.cumsum(steps)]).astype(float) + float(values[0]) if len(values) else values


def read_log(path: str | Path, *, wheel: int = 0, encoder: EncoderParams | None = None,
             can_map: CanMap | None = None, min_duration: float = 60.0, sample_time: float = 0.1) -> LogTable:
    """Decode a candump log into the log table of wheel index ``wheel`` (0-based)."""
    path = Path(path)
    encoder = encoder or EncoderParams()
    can_map = can_map or CanMap(CanMapConfig())
    f = _collect(path, can_map, wheel)
    name = f"wheel {wheel + 1}"
    if not f.cmd_t:
        raise LogError(f"{path}: no pump command frames of {name} (message "
                       f"{can_map.config.command_messages[wheel]}): column 'u' missing")
    if not f.enc_t:
        raise LogError(f"{path}: no encoder frames of {name}: column 'y' missing")
    if not f.eng_t:
        raise LogError(f"{path}: no EEC1 engine speed frames: column 'engine_rpm' missing")
    count_span = can_map.counter_span("encoder", can_map.config.pulse_count_signal)
    time_span = can_map.counter_span("encoder", can_map.config.sample_time_signal)
    t_cmd = np.asarray(f.cmd_t)
    enc_t = np.asarray(f.enc_t)
    counts = _unwrap(np.asarray(f.enc_count), count_span)
    ecu_ms = _unwrap(np.asarray(f.enc_ms), time_span)
    eng_t, eng_rpm = np.asarray(f.eng_t), np.asarray(f.eng_rpm)

    latest = np.searchsorted(enc_t, t_cmd + 1e-6, side="right") - 1  # encoder frame at or before t[k]
    y = np.full(len(t_cmd), np.nan)
    invalid_reason = np.array([""] * len(t_cmd), dtype=object)
    for k, j in enumerate(latest):
        if j < 0 or t_cmd[k] - enc_t[j] > STALE_ENCODER_S:
            invalid_reason[k] = "no fresh encoder frame"
            continue
        i = int(np.searchsorted(ecu_ms, ecu_ms[j] - WINDOW_MS + 0.5, side="right")) - 1  # latched a window earlier
        if i < 0 or ecu_ms[j] - ecu_ms[i] <= 0 or ecu_ms[j] - ecu_ms[i] > 2.5 * WINDOW_MS:
            invalid_reason[k] = "no encoder frame one sample earlier"
            continue
        y[k] = (counts[j] - counts[i]) * encoder.pulse_length / ((ecu_ms[j] - ecu_ms[i]) / 1000.0)
    e = np.searchsorted(eng_t, t_cmd + 1e-6, side="right") - 1
    rpm = np.where(e >= 0, eng_rpm[np.maximum(e, 0)], np.nan)
    stale = (e < 0) | (t_cmd - eng_t[np.maximum(e, 0)] > STALE_ENGINE_S)
    rpm = np.where(stale, np.nan, rpm)
    for k in np.flatnonzero(~np.isfinite(rpm)):
        invalid_reason[k] = invalid_reason[k] or "no valid engine speed (EEC1)"
    u = np.asarray(f.cmd_u)
    for k in np.flatnonzero(~np.isfinite(u)):
        invalid_reason[k] = invalid_reason[k] or "both solenoids energised"
    invalid = invalid_reason != ""
    notes = [f"{n} frame(s) dropped: {key}" for key, n in sorted(f.dropped.items())]
    reasons = sorted(set(invalid_reason[invalid]))
    t = np.round(t_cmd - t_cmd[0], 4)
    columns = {"t": t, "u": np.nan_to_num(u), "engine_rpm": np.nan_to_num(rpm), "y": np.nan_to_num(y)}
    return build_table(str(path), columns, f.cmd_line, sample_time=sample_time, invalid=invalid,
                       invalid_reason=f"sample(s) without a valid measurement ({', '.join(reasons)})",
                       min_duration=min_duration, notes=notes)
