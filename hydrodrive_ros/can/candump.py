"""The ``candump -L`` log format (can-utils), one frame per line:

    (1700000000.123456) vcan0 0CF00400#FFFFFF40177DFFFF

Timestamp in seconds, interface, then the id (3 hex digits standard, 8 extended) and the
data in hex after ``#``. Also: remote frames ``123#R`` (optional DLC digit), CAN FD
``123##<flags><data>`` and error frames (8-digit id with the 0x20000000 error flag).
``canplayer`` and ``cansniffer`` read what ``write`` produces; ``read`` reads what
``candump -L`` and ``log2long`` produce.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

import can

from hydrodrive_ros.parameters import ParameterError

CAN_ERR_FLAG = 0x20000000
_ID_MASK = 0x1FFFFFFF
CAN_MAX_DLEN = 8  # classic CAN data bytes
CANFD_LENGTHS = frozenset((*range(9), 12, 16, 20, 24, 32, 48, 64))  # the DLC codes of CAN FD


def format_line(msg: can.Message, channel: str | None = None) -> str:
    """One ``candump -L`` line (no newline) for ``msg``; channel defaults to msg.channel or can0."""
    channel = channel or (str(msg.channel) if msg.channel is not None else "can0")
    if msg.is_error_frame:
        frame_id = f"{(msg.arbitration_id & _ID_MASK) | CAN_ERR_FLAG:08X}"
    elif msg.is_extended_id:
        frame_id = f"{msg.arbitration_id:08X}"
    else:
        frame_id = f"{msg.arbitration_id:03X}"
    if msg.is_remote_frame:
        body = f"R{msg.dlc}" if msg.dlc else "R"
    elif msg.is_fd:
        flags = (1 if msg.bitrate_switch else 0) | (2 if msg.error_state_indicator else 0)
        body = f"#{flags:X}{bytes(msg.data).hex().upper()}"
    else:
        body = bytes(msg.data).hex().upper()
    return f"({msg.timestamp:.6f}) {channel} {frame_id}#{body}"


def parse_line(line: str, where: str = "<line>") -> can.Message:
    """Parse one ``candump -L`` line; ParameterError naming ``where`` on a malformed line."""
    try:
        stamp, channel, frame = line.split()
        if not (stamp.startswith("(") and stamp.endswith(")")):
            raise ValueError("timestamp must be in parentheses")
        timestamp = float(stamp[1:-1])
        if not math.isfinite(timestamp):
            raise ValueError(f"timestamp {stamp} is not a finite number")
        frame_id, sep, body = frame.partition("#")
        if not sep or not frame_id:
            raise ValueError("expected <id>#<data>")
        raw_id = int(frame_id, 16)
        extended = len(frame_id) > 3
        error = extended and bool(raw_id & CAN_ERR_FLAG)
        kwargs: dict = {"timestamp": timestamp, "channel": channel, "is_extended_id": extended and not error,
                        "arbitration_id": raw_id & _ID_MASK, "is_error_frame": error, "is_rx": True}
        if body.upper().startswith("R"):
            dlc = int(body[1:] or "0", 16)
            return can.Message(is_remote_frame=True, dlc=dlc, **kwargs)
        if body.startswith("#"):
            flags = int(body[1], 16)
            data = bytes.fromhex(body[2:])
            if len(data) not in CANFD_LENGTHS:
                raise ValueError(f"{len(data)} data bytes: not a CAN FD frame length")
            return can.Message(is_fd=True, bitrate_switch=bool(flags & 1), error_state_indicator=bool(flags & 2),
                               data=data, **kwargs)
        data = bytes.fromhex(body)
        if len(data) > CAN_MAX_DLEN:
            raise ValueError(f"{len(data)} data bytes in a classic CAN frame (at most {CAN_MAX_DLEN})")
        return can.Message(data=data, **kwargs)
    except (ValueError, IndexError) as exc:
        shown = line.strip() if len(line.strip()) <= 100 else line.strip()[:100] + "..."
        raise ParameterError(f"{where}: not a candump -L line ({_short(str(exc))}): {shown!r}") from None


def _short(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[:limit] + "..."


def read(path: str | Path) -> Iterator[can.Message]:
    """Frames of a candump log file, in file order; blank lines and ``#`` comments skipped."""
    path = Path(path)
    try:
        fh = path.open()
    except FileNotFoundError as exc:
        raise ParameterError(f"{path}: file not found") from exc
    with fh:
        for number, line in enumerate(fh, start=1):
            if line.strip() and not line.lstrip().startswith("#"):
                yield parse_line(line, f"{path}:{number}")


def write(path: str | Path, messages: Iterable[can.Message], channel: str | None = None) -> int:
    """Write ``messages`` to ``path``; returns the number of lines written."""
    n = 0
    with Path(path).open("w") as fh:
        for msg in messages:
            fh.write(format_line(msg, channel) + "\n")
            n += 1
    return n


class CandumpWriter(can.Listener):
    """A python-can Listener that appends every frame to a candump log (thread-safe).

    Use with ``can.Notifier(bus, [CandumpWriter(path)])`` on a bus that sees all traffic
    (for the demo's ``bus.log``), or call ``on_message_received`` for frames you send.
    """

    def __init__(self, path: str | Path | IO[str], channel: str | None = None) -> None:
        self._own = not hasattr(path, "write")
        self._fh: IO[str] = Path(path).open("w") if self._own else path  # type: ignore[assignment]
        self.channel = channel
        self._lock = threading.Lock()
        self.count = 0

    def on_message_received(self, msg: can.Message) -> None:
        line = format_line(msg, self.channel) + "\n"
        with self._lock:
            if not self._fh.closed:
                self._fh.write(line)
                self.count += 1

    def stop(self) -> None:
        with self._lock:
            if self._own and not self._fh.closed:
                self._fh.close()
            elif not self._fh.closed:
                self._fh.flush()
