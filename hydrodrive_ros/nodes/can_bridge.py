"""can_bridge: the CAN bus <-> ROS 2 topics (python-can + the CAN map of hydrodrive_ros.can).

Bus to ROS (reader thread, never blocks the executor): encoder frames -> unsigned wheel speed
(m/s) on topics.MEASURED_SPEED, EEC1 -> engine speed (rev/s, NaN when J1939 says error / not
available) on topics.ENGINE_SPEED. Stamps are the frames' bus timestamps (wall time), or the
node clock at reception when use_sim_time is true.

ROS to bus (executor): each pump command (topics.PUMP_COMMAND, effort[i] = u) is quantised to
the two 8-bit duties and sent once per pump with the next alive counter; a command whose header
stamp is older than ``command_timeout`` on arrival is dropped (counted). A command is never
repeated: when no new command arrived for ``command_timeout`` s the bridge sends neutral
(duties 0) every ``neutral_period`` s. On shutdown, SIGINT and SIGTERM it sends neutral first.

The bus reconnects by itself (backoff) after an interface error. Health (frames/s, drops,
errors, reconnects, stale inputs) goes to topics.BUS_HEALTH and /diagnostics every
``diagnostics_period`` s.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any

import can
import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from hydrodrive_ros.can.bus_stats import BusStats
from hydrodrive_ros.can.can_map import CanMap, CommandFrame, EncoderFrame, EngineSpeed, FrameDropped
from hydrodrive_ros.can.connection import BusConnection, BusFactory, make_bus_factory
from hydrodrive_ros.can.pulse_counter import PulseCounter
from hydrodrive_ros.can.pump_link import CommandSender
from hydrodrive_ros.nodes import topics
from hydrodrive_ros.nodes.node_parameters import Spec, check_changes, declare, declare_can_map, declare_system
from hydrodrive_ros.nodes.runner import run_node

INTERFACES = tuple(sorted(can.interfaces.VALID_INTERFACES))
SPECS = [
    Spec("interface", "socketcan", "python-can interface (socketcan on the vehicle, virtual in-process)",
         choices=INTERFACES, read_only=True),
    Spec("channel", "can0", "CAN channel: can0, vcan0, or any name for the virtual interface", read_only=True),
    Spec("bitrate", 250000, "bit/s, for interfaces that set it (socketcan: set with ip link)", 10000, 1000000,
         read_only=True),
    Spec("command_timeout", 0.3, "s without a new pump command before neutral is sent", 0.02, 5.0),
    Spec("neutral_period", 0.1, "s between neutral frames while commands are stale", 0.01, 1.0),
    Spec("stale_timeout", 0.3, "s after which encoder / engine data count as stale", 0.02, 10.0),
    Spec("speed_window", 0.1, "s of pump-ECU time a wheel speed is averaged over (0: last frame)", 0.0, 2.0),
    Spec("max_wheel_speed", 30.0, "m/s; a faster count jump is a counter reset", 0.1, 200.0),
    Spec("diagnostics_period", 1.0, "s between bus-health / diagnostics messages", 0.05, 60.0, read_only=True),
    Spec("reconnect_backoff_max", 2.0, "s, longest wait between reconnect attempts", 0.05, 60.0, read_only=True),
]
RECV_TIMEOUT = 0.05  # s; the reader checks its stop flag this often
BATCH = 64  # frames decoded before one publish when frames queue up (flood)


def stamp_from_seconds(seconds: float) -> TimeMsg:
    sec = math.floor(seconds)
    return TimeMsg(sec=int(sec), nanosec=min(int(round((seconds - sec) * 1e9)), 999_999_999))


class CanBridgeNode(Node):
    """The bridge; ``bus`` (a python-can bus) or ``bus_factory`` replace the configured interface.

    An injected ``bus`` is never shut down by the node (after an error it is simply retried);
    a ``bus_factory`` is called again to reconnect. ``**kwargs`` go to rclpy Node
    (e.g. ``parameter_overrides``, ``context``).
    """

    def __init__(self, *, bus: can.BusABC | None = None, bus_factory: BusFactory | None = None,
                 node_name: str = "can_bridge", start: bool = True, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.system = declare_system(self)
        self.wheel_names = self.system.wheel_names
        self.n = len(self.wheel_names)
        self.can_map = CanMap(declare_can_map(self, self.n))
        self.specs = {s.name: s for s in SPECS}
        self.p = declare(self, SPECS)
        self.use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.stats = BusStats()
        if bus is not None:
            factory, owns = (lambda: bus), False
        else:
            factory = bus_factory or make_bus_factory(self.p["interface"], self.p["channel"], self.p["bitrate"])
            owns = True
        self.hardware_id = f"{self.p['interface']}:{self.p['channel']}"
        self.connection = BusConnection(factory, self.stats, backoff_max=self.p["reconnect_backoff_max"],
                                        on_state=self._on_bus_state, owns_bus=owns)
        pulse_length = self.system.encoder.pulse_length
        self.counters = [PulseCounter(pulse_length, self.p["speed_window"], max_speed=self.p["max_wheel_speed"])
                         for _ in range(self.n)]
        self.sender = CommandSender(self.can_map, self.n)
        self._lock = threading.Lock()
        self.last_speed_ns = [None] * self.n  # node-clock time of the last speed per wheel
        self.engine: EngineSpeed | None = None
        self.last_engine_ns: int | None = None
        self.last_command_ns: int | None = None
        self.last_neutral_ns: int | None = None
        self.commands_sent = 0
        self.neutral_sent = 0
        self._closed = False

        self.pub_speed = self.create_publisher(JointState, topics.MEASURED_SPEED, topics.MEASUREMENTS_QOS)
        self.pub_engine = self.create_publisher(JointState, topics.ENGINE_SPEED, topics.MEASUREMENTS_QOS)
        self.pub_health = self.create_publisher(DiagnosticArray, topics.BUS_HEALTH, topics.STATE_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, topics.STATE_QOS)
        self.create_subscription(JointState, topics.PUMP_COMMAND, self._on_command, topics.COMMANDS_QOS)
        self.create_timer(0.02, self._check_command_timeout)
        self.create_timer(self.p["diagnostics_period"], self._publish_health)

        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name=f"{node_name}-reader", daemon=True)
        if not self.connection.open():
            self.get_logger().warn(f"CAN {self.hardware_id} not available ({self.connection.last_error}); retrying")
        self.get_logger().info(f"bridging {self.hardware_id} for {', '.join(self.wheel_names)}")
        if start:
            self._reader.start()

    # ---- parameters --------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]):
        result = check_changes(self.specs, params)
        if result.successful:
            for param in params:
                if param.name in self.p:
                    self.p[param.name] = param.value
                if param.name == "speed_window":
                    for counter in self.counters:
                        counter.window_ms = param.value * 1000.0
                if param.name == "max_wheel_speed":
                    for counter in self.counters:
                        counter.max_speed = param.value
        return result

    # ---- bus -> ROS (reader thread) ----------------------------------------------------------
    def _on_bus_state(self, up: bool, reason: str) -> None:
        if up:
            if self.stats.counts["reconnects"]:
                self.get_logger().info(f"CAN {self.hardware_id} reconnected "
                                       f"(reconnect {self.stats.counts['reconnects']})")
            for counter in self.counters:  # the ECU clock may have moved on during the outage
                counter.reset()
        else:
            self.get_logger().error(f"CAN {self.hardware_id} down: {reason}; reconnecting")

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            if not self.connection.up and not self.connection.poll_reconnect():
                self._stop.wait(RECV_TIMEOUT)
                continue
            msg = self.connection.recv(RECV_TIMEOUT)
            if msg is None:
                continue
            batch = [msg]
            while len(batch) < BATCH:
                more = self.connection.recv(0.0)
                if more is None:
                    break
                batch.append(more)
            try:
                self.process(batch)
            except Exception as exc:
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    return
                self.get_logger().error(f"reader: {exc!r}")

    def process(self, frames: list[can.Message]) -> None:
        """Decode frames (one reader batch) and publish what they updated: the node's receive path."""
        speeds: dict[int, float] = {}
        speed_stamp = engine_stamp = 0.0
        engine: EngineSpeed | None = None
        for msg in frames:
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            try:
                decoded = self.can_map.decode(msg.arbitration_id, msg.data)
            except FrameDropped as drop:
                self.stats.count(f"dropped_{drop.reason}")
                continue
            if decoded is None:
                self.stats.count("unknown_ids")
            elif isinstance(decoded, EncoderFrame):
                self.stats.count("decoded")
                if decoded.index < self.n:
                    speed = self.counters[decoded.index].update(decoded.count, decoded.sample_time_ms, decoded.alive)
                    if speed is not None:
                        speeds[decoded.index] = speed
                        speed_stamp = msg.timestamp
            elif isinstance(decoded, EngineSpeed):
                self.stats.count("decoded")
                engine, engine_stamp = decoded, msg.timestamp
            elif isinstance(decoded, CommandFrame):
                self.stats.count("own_ids")  # never act on command frames (ours or anybody's)
        now = self.get_clock().now()
        if speeds:
            with self._lock:
                for i in speeds:
                    self.last_speed_ns[i] = now.nanoseconds
            out = JointState()
            out.header.stamp = now.to_msg() if self.use_sim_time else stamp_from_seconds(speed_stamp)
            out.name = [self.wheel_names[i] for i in sorted(speeds)]
            out.velocity = [float(speeds[i]) for i in sorted(speeds)]
            self.pub_speed.publish(out)
        if engine is not None:
            with self._lock:
                self.engine, self.last_engine_ns = engine, now.nanoseconds
            out = JointState()
            out.header.stamp = now.to_msg() if self.use_sim_time else stamp_from_seconds(engine_stamp)
            out.name = [topics.ENGINE_JOINT]
            out.velocity = [float(engine.rev_s)]
            self.pub_engine.publish(out)

    # ---- ROS -> bus (executor) -----------------------------------------------------------------
    def command_vector(self, msg: JointState) -> np.ndarray | None:
        """u per wheel from a pump command message (by name, or by index without names)."""
        effort = list(msg.effort)
        if not msg.name:
            return np.asarray(effort, dtype=float) if len(effort) == self.n else None
        if len(msg.name) != len(effort):
            return None
        by_name = dict(zip(msg.name, effort, strict=True))
        if any(name not in by_name for name in self.wheel_names):
            return None
        return np.asarray([by_name[name] for name in self.wheel_names], dtype=float)

    def _on_command(self, msg: JointState) -> None:
        u = self.command_vector(msg)
        if u is None:
            self.stats.count("rejected_inputs")
            self.get_logger().warn(f"pump command rejected: names {list(msg.name)}, {len(msg.effort)} efforts "
                                   f"(expected {self.wheel_names})", throttle_duration_sec=5.0)
            return
        now = self.get_clock().now().nanoseconds
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if stamp and now - stamp > self.p["command_timeout"] * 1e9:
            # queued while this process was stopped (SIGSTOP) or delayed: sending it now would
            # repeat an old command with a fresh alive counter
            self.stats.count("stale_commands")
            self.get_logger().warn(f"pump command {(now - stamp) / 1e9:.3f} s old on arrival: not sent",
                                   throttle_duration_sec=5.0)
            return
        self.last_command_ns = now
        self._send(self.sender.frames(u, time.time()))
        self.commands_sent += 1

    def _check_command_timeout(self) -> None:
        now = self.get_clock().now().nanoseconds
        timeout_ns = self.p["command_timeout"] * 1e9
        if self.last_command_ns is not None and now - self.last_command_ns <= timeout_ns:
            return
        if self.last_neutral_ns is not None and 0 <= now - self.last_neutral_ns < self.p["neutral_period"] * 1e9:
            return
        self.last_neutral_ns = now
        self.send_neutral()

    def send_neutral(self) -> None:
        """One neutral frame per pump (fresh alive counter: neutral is never stale)."""
        self._send(self.sender.neutral_frames(time.time()))
        self.neutral_sent += 1

    def _send(self, frames: list[can.Message]) -> None:
        for frame in frames:
            self.connection.send(frame)

    @property
    def command_stale(self) -> bool:
        if self.last_command_ns is None:
            return True
        return self.get_clock().now().nanoseconds - self.last_command_ns > self.p["command_timeout"] * 1e9

    # ---- health --------------------------------------------------------------------------------
    def health(self) -> list[DiagnosticStatus]:
        """Bus status and input status (stale encoder / engine data, command state)."""
        self.stats.rate()
        snap = self.stats.snapshot()
        conn = self.connection
        bus = DiagnosticStatus(name=f"{self.get_name()}: bus", hardware_id=self.hardware_id)
        if not conn.up:
            bus.level = DiagnosticStatus.ERROR
            bus.message = f"down ({conn.last_error}); reconnecting"
        else:
            bus.level = DiagnosticStatus.OK
            bus.message = f"up, {snap['frames_per_s']:.0f} frames/s"
            if snap["dropped"] or snap["bus_errors"]:
                bus.message += f", {snap['dropped']} dropped, {snap['bus_errors']} errors, " \
                               f"{snap['reconnects']} reconnects"
        values = {**snap, "state": "up" if conn.up else "down", "outages": conn.outages,
                  "last_error": conn.last_error, "commands_sent": self.commands_sent,
                  "neutral_sent": self.neutral_sent}
        bus.values = [KeyValue(key=k, value=_text(v)) for k, v in values.items()]

        now = self.get_clock().now().nanoseconds
        stale_ns = self.p["stale_timeout"] * 1e9
        inputs = DiagnosticStatus(name=f"{self.get_name()}: inputs", hardware_id=self.hardware_id)
        problems, kv = [], []
        with self._lock:
            last_speed, engine, last_engine = list(self.last_speed_ns), self.engine, self.last_engine_ns
        for i, name in enumerate(self.wheel_names):
            age = math.inf if last_speed[i] is None else (now - last_speed[i]) / 1e9
            st = self.counters[i].stats
            kv += [KeyValue(key=f"{name}.age_s", value=f"{age:.3f}"),
                   KeyValue(key=f"{name}.missed_frames", value=str(st.missed)),
                   KeyValue(key=f"{name}.counter_resets", value=str(st.resets))]
            if last_speed[i] is None or now - last_speed[i] > stale_ns:
                problems.append(f"{name} stale")
        engine_age = math.inf if last_engine is None else (now - last_engine) / 1e9
        engine_state = "none" if engine is None else engine.status
        kv += [KeyValue(key="engine.status", value=engine_state),
               KeyValue(key="engine.age_s", value=f"{engine_age:.3f}")]
        if last_engine is None or now - last_engine > stale_ns:
            problems.append("engine speed stale")
        elif engine is not None and not engine.valid:
            problems.append(f"engine speed {engine.status}")
        kv.append(KeyValue(key="command", value="stale (sending neutral)" if self.command_stale else "ok"))
        inputs.values = kv
        inputs.level = DiagnosticStatus.ERROR if problems else DiagnosticStatus.OK
        inputs.message = ", ".join(problems) if problems else "encoder and engine data fresh"
        return [bus, inputs]

    def _publish_health(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = self.health()
        self.pub_health.publish(msg)
        self.pub_diag.publish(msg)

    # ---- shutdown ------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the reader, send neutral frames (reconnecting once if needed), release the bus."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._reader.is_alive():
            self._reader.join(timeout=1.0)
        if not self.connection.up:
            self.connection.open()
        self.send_neutral()
        self.connection.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def _text(value: object) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)


def main(args: list[str] | None = None) -> int:
    """Console entry ``can_bridge``: run until SIGINT/SIGTERM, send neutral frames, exit 0."""
    return run_node("can_bridge", CanBridgeNode, args)


if __name__ == "__main__":
    sys.exit(main())
