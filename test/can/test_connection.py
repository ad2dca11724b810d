"""Reconnecting bus: errors mark it down, backoff, re-open counted, injected bus never shut down."""

import can
import pytest

from hydrodrive_ros.can.bus_stats import BusStats
from hydrodrive_ros.can.connection import BusConnection, interface_down, make_bus_factory


class FlakyBus(can.BusABC):
    """recv raises while ``broken``; records sends."""

    def __init__(self):
        self.broken = False
        self.sent = []
        self.shut = False
        super().__init__(channel="flaky")

    def _recv_internal(self, timeout):
        if self.broken:
            raise can.CanOperationError("Network is down [Error Code 100]")
        return can.Message(arbitration_id=1, data=b"\x00"), False

    def send(self, msg, timeout=None):
        if self.broken:
            raise can.CanOperationError("Network is down")
        self.sent.append(msg)

    def shutdown(self):
        self.shut = True
        super().shutdown()


def test_error_down_backoff_reconnect():
    now = [0.0]
    made = []

    def factory():
        if len(made) == 1:  # the second attempt finds no interface
            made.append(None)
            raise OSError("No such device")
        made.append(FlakyBus())
        return made[-1]

    events = []
    conn = BusConnection(factory, BusStats(), backoff_initial=0.1, backoff_max=0.4, clock=lambda: now[0],
                         on_state=lambda up, why: events.append(up))
    assert conn.open() and conn.recv(0.0) is not None
    made[0].broken = True
    assert conn.recv(0.0) is None and not conn.up and made[0].shut
    assert not conn.send(can.Message())  # counted, not raised
    assert not conn.poll_reconnect()  # backoff not elapsed
    now[0] = 0.11
    assert not conn.poll_reconnect()  # "No such device"
    now[0] = 0.2
    assert not conn.poll_reconnect()  # backoff doubled to 0.2 s after the failed try
    now[0] = 0.32
    assert conn.poll_reconnect() and conn.up
    snap = conn.stats.snapshot()
    assert snap["reconnects"] == 1 and snap["bus_errors"] == 1 and snap["tx_failed"] == 1
    assert events == [True, False, True]


def test_injected_bus_is_retried_not_shut_down():
    bus = FlakyBus()
    conn = BusConnection(lambda: bus, BusStats(), backoff_initial=0.0, owns_bus=False)
    conn.open()
    bus.broken = True
    assert not conn.send(can.Message(arbitration_id=5))
    bus.broken = False
    assert conn.poll_reconnect() and conn.send(can.Message(arbitration_id=5))
    conn.close()
    assert not bus.shut and len(bus.sent) == 1


def test_virtual_factory_never_receives_own_frames():
    make = make_bus_factory("virtual", "test_connection_own", 250000)
    a, b = make(), make()
    try:
        a.send(can.Message(arbitration_id=7, data=b"\x01"))
        assert a.recv(0.05) is None
        assert b.recv(0.5).arbitration_id == 7
    finally:
        a.shutdown()
        b.shutdown()


def test_missing_interface_is_not_fatal():
    conn = BusConnection(make_bus_factory("socketcan", "hydrodrive_nonexistent0", 250000), BusStats())
    assert not conn.open()
    assert conn.last_error
    with pytest.raises(AssertionError):
        assert conn.up


def test_interface_down_reads_the_iff_up_flag(tmp_path):
    (tmp_path / "vcan0").mkdir()
    (tmp_path / "vcan0" / "flags").write_text("0x1090\n")  # vcan0 after `ip link set vcan0 down`
    assert interface_down("vcan0", tmp_path)
    (tmp_path / "vcan0" / "flags").write_text("0x1091\n")  # up
    assert not interface_down("vcan0", tmp_path)
    assert not interface_down("nonexistent", tmp_path)
