"""A python-can bus that survives the interface going down and up.

``BusConnection`` wraps a bus factory: an error from ``recv``/``send`` (e.g. ENETDOWN when
``ip link set vcan0 down``) marks the link down and closes the bus; ``poll_reconnect`` (called
by the node's reader loop) re-opens it with exponential backoff. ``state_log`` keeps what
happened for the node's diagnostics. Creation of the bus itself can fail the same way (the
interface does not exist yet): that is retried too.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import can

from hydrodrive_ros.can.bus_stats import BusStats

BusFactory = Callable[[], can.BusABC]


IFF_UP = 0x1


def interface_down(channel: str, sys_net: Path = Path("/sys/class/net")) -> bool:
    """True when the Linux network interface ``channel`` exists and is administratively down.

    A SocketCAN socket can be bound to a down interface without error, so without this check
    a reconnect during ``ip link set vcan0 down`` would "succeed" and fail again at once.
    """
    try:
        flags = int((sys_net / channel / "flags").read_text().strip(), 16)
    except (OSError, ValueError):
        return False  # unknown: let python-can try and report
    return not flags & IFF_UP


def make_bus_factory(interface: str, channel: str, bitrate: int, can_filters: list[dict] | None = None) -> BusFactory:
    """Factory for a python-can bus that never receives its own transmissions.

    ``can_filters`` (python-can format, e.g. ``CanMap.can_filters()``): only matching frames are
    received; SocketCAN applies them in the kernel, other interfaces in python-can.
    """
    def make() -> can.BusABC:
        if interface == "socketcan" and interface_down(channel):
            raise OSError(f"{channel} is down")
        kwargs: dict = {"interface": interface, "channel": channel, "receive_own_messages": False,
                        "can_filters": can_filters}
        if interface not in ("socketcan", "virtual"):  # socketcan's bitrate is set with `ip link`
            kwargs["bitrate"] = bitrate
        return can.Bus(**kwargs)

    return make


class BusConnection:
    """The current bus of a node, with reconnect and counters in ``stats``."""

    def __init__(self, factory: BusFactory, stats: BusStats | None = None, *, backoff_initial: float = 0.1,
                 backoff_max: float = 2.0, clock: Callable[[], float] = time.monotonic,
                 on_state: Callable[[bool, str], None] | None = None, owns_bus: bool = True,
                 count_rx: bool = True) -> None:
        self.factory = factory
        # False: the caller counts rx_frames / error_frames where it classifies the frames, so that a
        # stats snapshot never sees a frame received but not yet classified (can_bridge's batches)
        self.count_rx = count_rx
        self.owns_bus = owns_bus  # False for an injected bus: never shut it down, just retry it
        self.stats = stats or BusStats()
        self.backoff_initial, self.backoff_max = backoff_initial, backoff_max
        self._clock = clock
        self._on_state = on_state or (lambda up, reason: None)
        self._lock = threading.Lock()
        self.bus: can.BusABC | None = None
        self.last_error = ""
        self.down_since: float | None = clock()
        self.outages = 0
        self._backoff = backoff_initial
        self._next_try = clock()
        self._ever_up = False

    @property
    def up(self) -> bool:
        return self.bus is not None

    def open(self) -> bool:
        """Try to create the bus now; True when it is up."""
        try:
            bus = self.factory()
        except Exception as exc:
            self._failed(f"open: {exc}")
            return False
        with self._lock:
            self.bus = bus
        if self._ever_up:
            self.stats.count("reconnects")
        self._ever_up = True
        self.down_since = None
        self._backoff = self.backoff_initial
        self._on_state(True, "connected")
        return True

    def poll_reconnect(self) -> bool:
        """If down and the backoff has elapsed, try to re-open; True when up."""
        if self.bus is not None:
            return True
        if self._clock() < self._next_try:
            return False
        return self.open()

    def _failed(self, reason: str) -> None:
        self.last_error = reason
        self._next_try = self._clock() + self._backoff
        self._backoff = min(self._backoff * 2.0, self.backoff_max)

    def mark_down(self, reason: str) -> None:
        """Close the bus after an error; the reader loop re-opens it."""
        with self._lock:
            bus, self.bus = self.bus, None
        if bus is None:
            return
        self.stats.count("bus_errors")
        self.outages += 1
        self.down_since = self._clock()
        self._failed(reason)
        if not self.owns_bus:
            self._on_state(False, reason)
            return
        try:
            bus.shutdown()
        except Exception:
            pass
        self._on_state(False, reason)

    def recv(self, timeout: float) -> can.Message | None:
        """Next frame or None (timeout, or bus down: then sleeps ``timeout`` instead)."""
        bus = self.bus
        if bus is None:
            time.sleep(timeout)
            return None
        try:
            msg = bus.recv(timeout)
        except (can.CanError, OSError, ValueError, AttributeError) as exc:
            self.mark_down(f"recv: {exc}")
            return None
        if msg is not None and self.count_rx:
            self.stats.count("rx_frames")
            if msg.is_error_frame:
                self.stats.count("error_frames")
        return msg

    def send(self, msg: can.Message) -> bool:
        """Send one frame; False (counted) when the bus is down or the send fails."""
        bus = self.bus
        if bus is None:
            self.stats.count("tx_failed")
            return False
        try:
            bus.send(msg)
        except (can.CanError, OSError, ValueError, AttributeError) as exc:
            self.stats.count("tx_failed")
            self.mark_down(f"send: {exc}")
            return False
        self.stats.count("tx_frames")
        return True

    def close(self) -> None:
        with self._lock:
            bus, self.bus = self.bus, None
        if bus is not None and self.owns_bus:
            try:
                bus.shutdown()
            except Exception:
                pass
