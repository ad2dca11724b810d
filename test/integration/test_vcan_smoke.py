"""Smoke tests of the vcan harness itself: SocketCAN works, and the link can be cycled.

Marked ``vcan``: on a host without CAN they run inside the QEMU VM (see conftest.py).
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import can
import pytest
import vcan_vm

CHANNEL = "vcan0"
pytestmark = pytest.mark.vcan


@pytest.fixture
def bus_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    with can.Bus(interface="socketcan", channel=CHANNEL) as tx, \
            can.Bus(interface="socketcan", channel=CHANNEL) as rx:
        yield tx, rx


def roundtrip(tx: can.BusABC, rx: can.BusABC, arbitration_id: int, data: bytes) -> None:
    tx.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))
    got = rx.recv(timeout=5.0 * vcan_vm.timeout_scale())
    assert got is not None, "no frame received"
    assert got.arbitration_id == arbitration_id
    assert bytes(got.data) == data


def link_is_up() -> bool:
    return bool(int(Path(f"/sys/class/net/{CHANNEL}/flags").read_text(), 16) & 0x1)


def ip_link_set(state: str) -> subprocess.CompletedProcess[str]:
    ip = shutil.which("ip") or "/usr/sbin/ip"
    return subprocess.run([ip, "link", "set", CHANNEL, state], capture_output=True, text=True,
                          check=False)


def test_frame_roundtrip(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    tx, rx = bus_pair
    roundtrip(tx, rx, 0x123, bytes([0xDE, 0xAD, 0xBE, 0xEF, 0x01, 0x02, 0x03, 0x04]))
    roundtrip(rx, tx, 0x7FF, b"\x00")  # and the other way round


def test_link_down_and_up(bus_pair: tuple[can.BusABC, can.BusABC]) -> None:
    """Scenario tests cut the bus this way; open sockets must work again after `up`."""
    tx, rx = bus_pair
    down = ip_link_set("down")
    if down.returncode != 0 and "not permitted" in down.stderr:
        pytest.skip(f"ip link set {CHANNEL} down needs CAP_NET_ADMIN: {down.stderr.strip()}")
    try:
        assert down.returncode == 0, down.stderr
        assert not link_is_up()
        with pytest.raises(can.CanError):  # ENETDOWN while the link is down
            tx.send(can.Message(arbitration_id=0x10, data=b"\x01", is_extended_id=False))
    finally:
        up = ip_link_set("up")
    assert up.returncode == 0, up.stderr
    assert link_is_up()
    # The kernel flags the drop (ENETDOWN) on every socket bound to the link; a socket that
    # did not send meanwhile reports it once, on its next recv. Bridges must ride over that.
    with pytest.raises(can.CanOperationError, match="Network is down"):
        rx.recv(timeout=1.0)
    roundtrip(tx, rx, 0x10, b"\x02\x03")
    roundtrip(rx, tx, 0x11, b"\x04")
