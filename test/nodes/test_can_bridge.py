"""can_bridge in-process on python-can virtual buses: frames -> topics, commands -> frames,
neutral on command timeout and on shutdown, own frames ignored, reconnect after bus errors."""

import itertools
import math
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import can
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hydrodrive_ros.can.can_map import CommandFrame
from hydrodrive_ros.nodes import topics
from hydrodrive_ros.nodes.can_bridge import CanBridgeNode
from hydrodrive_ros.parameters import ParameterError

DOMAIN = 60
ROOT = Path(__file__).resolve().parents[2]
WHEELS = ["wheel_1", "wheel_2", "wheel_3", "wheel_4"]
PULSE = 4.7 / 2500


class Rig:
    """A bridge on its own virtual channel, a test bus on the same channel, a probe node."""

    def __init__(self, ctx, overrides=(), **node_kwargs):
        self.channel = f"bridge-{uuid.uuid4().hex[:8]}"
        params = [Parameter("interface", value="virtual"), Parameter("channel", value=self.channel), *overrides]
        self.bus = can.Bus(interface="virtual", channel=self.channel, receive_own_messages=False)
        self.node = CanBridgeNode(context=ctx, parameter_overrides=params, **node_kwargs)
        self.probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
        self.speed, self.engine, self.health = [], [], []
        self.probe.create_subscription(JointState, topics.MEASURED_SPEED, self.speed.append, topics.MEASUREMENTS_QOS)
        self.probe.create_subscription(JointState, topics.ENGINE_SPEED, self.engine.append, topics.MEASUREMENTS_QOS)
        self.command = self.probe.create_publisher(JointState, topics.PUMP_COMMAND, topics.COMMANDS_QOS)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.probe)
        self.frames = []  # everything the bridge sent, as received on the test bus

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)
            self.drain()

    def spin_until(self, cond, timeout=3.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=0.005)
            self.drain()
        return cond()

    def drain(self):
        while (msg := self.bus.recv(0.0)) is not None:
            self.frames.append(msg)

    def close(self):
        self.node.destroy_node()
        self.drain()
        self.probe.destroy_node()
        self.executor.shutdown()
        self.bus.shutdown()


@pytest.fixture()
def rig(ctx):
    r = Rig(ctx)
    r.spin_until(lambda: r.probe.count_publishers(topics.MEASURED_SPEED) and r.node.count_subscribers(
        topics.MEASURED_SPEED) and r.node.count_publishers(topics.PUMP_COMMAND))
    yield r
    r.close()


def commands(cmap, frames):
    return [d for d in (cmap.decode_message(f) for f in frames) if isinstance(d, CommandFrame)]


def send_encoders(rig, cmap, k, pulses_per_frame=(10, 20, 0, 5)):
    for i, dp in enumerate(pulses_per_frame):
        rig.bus.send(cmap.encode_encoder(i, 1000 + k * dp, 60000 + 20 * k, k))


def test_encoder_and_engine_frames_to_topics(rig, cmap):
    sent_at = []
    for k in range(10):
        sent_at.append(time.time())
        send_encoders(rig, cmap, k)
        rig.bus.send(cmap.encode_engine_speed(745.0))
        rig.spin(0.02)  # 50 Hz, the counters wrap the ECU time field (60000 + 200 ms > 65535? no: stays)
    assert rig.spin_until(lambda: any(len(m.name) == 4 or m.name == ["wheel_4"] for m in rig.speed[-2:]))
    latest = {}
    for m in rig.speed:
        latest.update(zip(m.name, m.velocity, strict=True))
    expected = [dp * PULSE / 0.02 for dp in (10, 20, 0, 5)]
    assert [latest[w] for w in WHEELS] == pytest.approx(expected)
    stamp = rig.speed[-1].header.stamp.sec + rig.speed[-1].header.stamp.nanosec * 1e-9
    assert sent_at[-1] - 0.001 <= stamp <= time.time()  # the frame's bus timestamp, not the publish time
    assert rig.engine[-1].name == ["engine"] and rig.engine[-1].velocity[0] == pytest.approx(745.0 / 60.0)
    snap = rig.node.stats.snapshot()
    assert snap["decoded"] == 50 and snap["dropped"] == 0


@pytest.mark.parametrize("status", ["error", "not_available"])
def test_engine_error_and_not_available_publish_nan(rig, cmap, status):
    rig.bus.send(cmap.encode_engine_speed(745.0, status))
    assert rig.spin_until(lambda: rig.engine)
    assert math.isnan(rig.engine[-1].velocity[0])
    rig.node._publish_health()
    inputs = rig.node.health()[1]
    assert inputs.level == inputs.ERROR and f"engine speed {status}" in inputs.message


def test_bad_frames_dropped_and_counted_unknown_ignored(rig, cmap):
    good = cmap.encode_encoder(0, 10, 20, 1)
    bad_crc = cmap.encode_encoder(0, 11, 40, 2)
    bad_crc.data[7] ^= 0xFF
    short = can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, data=bytes(good.data[:7]))
    rig.bus.send(cmap.encode_encoder(0, 0, 0, 0))
    for msg in (bad_crc, short, can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False),
                cmap.encode_command(0, 255, 0, 0)):  # somebody else's command frame: ignored
        rig.bus.send(msg)
    rig.bus.send(good)
    assert rig.spin_until(lambda: rig.node.stats.snapshot()["rx_frames"] >= 6)
    rig.spin(0.05)
    snap = rig.node.stats.snapshot()
    assert (snap["dropped_checksum"], snap["dropped_length"], snap["unknown_ids"], snap["own_ids"]) == (1, 1, 1, 1)
    assert snap["decoded"] == 2
    assert rig.speed[-1].velocity[0] == pytest.approx(10 * PULSE / 0.02)  # good frame only, the bad never decoded


def test_commands_to_frames_with_alive_counter_and_checksum(rig, cmap):
    for k in range(5):
        rig.command.publish(JointState(name=WHEELS, effort=[1.0, -1.0, 0.5, -0.25 * k]))
        assert rig.spin_until(lambda k=k: sum(c.index == 0 and c.duty_a == 255 for c in commands(cmap, rig.frames))
                              == k + 1)
    rig.spin(0.05)
    cmds = commands(cmap, rig.frames)  # decode() verified checksum and length of every one
    moving = [c for c in cmds if c.duty_a or c.duty_b]
    last = moving[-4:]
    assert [(c.index, c.duty_a, c.duty_b) for c in last] == [(0, 255, 0), (1, 0, 255), (2, 128, 0), (3, 0, 255)]
    for pump in range(4):
        alive = [c.alive for c in cmds if c.index == pump]
        assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(alive))
    assert rig.node.stats.snapshot()["own_ids"] == 0  # its own transmissions never come back


def test_commands_by_index_and_rejected_inputs(rig, cmap):
    rig.command.publish(JointState(effort=[0.2, 0.2, 0.2, 0.2]))  # no names: by index
    rig.command.publish(JointState(name=["wheel_1"], effort=[0.5]))  # missing wheels: rejected
    assert rig.spin_until(lambda: rig.node.stats.snapshot()["rejected_inputs"] == 1)
    assert rig.spin_until(lambda: any(c.duty_a == 51 for c in commands(cmap, rig.frames)))


def test_neutral_on_command_timeout_never_repeats_a_command(rig, cmap):
    rig.command.publish(JointState(name=WHEELS, effort=[0.6] * 4))
    assert rig.spin_until(lambda: any(c.duty_a for c in commands(cmap, rig.frames)))
    t_cmd = time.monotonic()
    assert rig.spin_until(lambda: commands(cmap, rig.frames)[-1].duty_a == 0 and any(
        c.duty_a for c in commands(cmap, rig.frames)), timeout=2.0)
    elapsed = time.monotonic() - t_cmd
    assert 0.25 < elapsed < 0.3 + 0.2, f"neutral after {elapsed:.3f} s"  # timeout + timer tick + CI load
    rig.spin(0.4)
    cmds = commands(cmap, rig.frames)
    assert sum(1 for c in cmds if c.duty_a == 153) == 4  # the command went out once per pump, never again
    assert all(c.duty_a == 0 and c.duty_b == 0 for c in cmds[-8:])  # neutral keeps coming, fresh counters
    assert "stale" in {kv.key: kv.value for kv in rig.node.health()[1].values}["command"]


def test_old_command_is_never_sent(rig, cmap):
    """A command queued while the bridge was stopped (SIGSTOP) must not go out with a fresh counter."""
    now = rig.node.get_clock().now()
    old = JointState(name=WHEELS, effort=[0.6] * 4)
    old.header.stamp = (now - rclpy.duration.Duration(seconds=1.0)).to_msg()
    fresh = JointState(name=WHEELS, effort=[0.2] * 4)
    fresh.header.stamp = now.to_msg()
    rig.command.publish(old)
    rig.command.publish(fresh)
    assert rig.spin_until(lambda: any(c.duty_a == 51 for c in commands(cmap, rig.frames)))
    assert not any(c.duty_a == 153 for c in commands(cmap, rig.frames))
    assert rig.node.stats.snapshot()["stale_commands"] == 1


def test_neutral_frames_on_shutdown(ctx, cmap):
    r = Rig(ctx)
    r.command.publish(JointState(name=WHEELS, effort=[-0.9] * 4))
    assert r.spin_until(lambda: any(c.duty_b for c in commands(cmap, r.frames)))
    r.node.close()
    r.drain()
    last = commands(cmap, r.frames)[-4:]
    assert sorted(c.index for c in last) == [0, 1, 2, 3] and all(c.duty_a == c.duty_b == 0 for c in last)
    r.close()


class SwitchableBus(can.BusABC):
    """A virtual bus whose 'interface' can be taken down: recv/send/creation fail while down."""

    down = False

    def __init__(self, channel):
        if SwitchableBus.down:
            raise OSError("No such device")
        self.inner = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        super().__init__(channel=channel)

    def _recv_internal(self, timeout):
        if SwitchableBus.down:
            raise can.CanOperationError("Failed to receive: Network is down [Error Code 100]")
        return self.inner.recv(timeout), False

    def send(self, msg, timeout=None):
        if SwitchableBus.down:
            raise can.CanOperationError("Failed to transmit: Network is down [Error Code 100]")
        self.inner.send(msg, timeout)

    def shutdown(self):
        self.inner.shutdown()
        super().shutdown()


def test_reconnects_after_the_interface_goes_down_and_up(ctx, cmap):
    channel = f"flaky-{uuid.uuid4().hex[:8]}"
    made = []

    def factory():
        made.append(SwitchableBus(channel))
        return made[-1]

    r = Rig(ctx, overrides=[Parameter("reconnect_backoff_max", value=0.2)], bus_factory=factory)
    r.bus.shutdown()
    r.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    try:
        for k in range(3):
            send_encoders(r, cmap, k)
        assert r.spin_until(lambda: r.speed)
        SwitchableBus.down = True
        assert r.spin_until(lambda: not r.node.connection.up)
        assert r.node.health()[0].level == r.node.health()[0].ERROR
        r.spin(0.5)  # a few failed attempts while down
        SwitchableBus.down = False
        assert r.spin_until(lambda: r.node.connection.up, timeout=2.0)
        n_before = len(r.speed)
        for k in range(3, 8):
            send_encoders(r, cmap, k)
            r.spin(0.02)
        assert r.spin_until(lambda: len(r.speed) > n_before)  # data flows again
        snap = r.node.stats.snapshot()
        assert snap["reconnects"] >= 1 and snap["bus_errors"] >= 1 and r.node.connection.outages == 1
        assert len(made) >= 2
        r.node._publish_health()
    finally:
        SwitchableBus.down = False
        r.close()


def test_sim_time_stamps_from_the_node_clock(ctx, cmap):
    r = Rig(ctx, overrides=[Parameter("use_sim_time", value=True)])
    clock = r.probe.create_publisher(Clock, "/clock", 10)
    try:
        assert r.spin_until(lambda: r.node.count_subscribers("/clock") and r.probe.count_subscribers("/clock"))
        for _ in range(20):
            clock.publish(Clock(clock=rclpy.time.Time(seconds=100).to_msg()))
            r.spin(0.01)
        r.bus.send(cmap.encode_engine_speed(800.0))
        assert r.spin_until(lambda: r.engine)
        assert r.engine[-1].header.stamp.sec == 100
    finally:
        r.close()


def test_bad_parameter_stops_the_node_naming_the_range(ctx):
    with pytest.raises(ParameterError, match=r"command_timeout.*\[0.02, 5\]"):
        CanBridgeNode(context=ctx, parameter_overrides=[Parameter("command_timeout", value=9.0)])
    with pytest.raises(ParameterError, match="interface.*one of"):
        CanBridgeNode(context=ctx, parameter_overrides=[Parameter("interface", value="nope")])


def test_run_time_parameter_change_is_validated(rig):
    result = rig.node.set_parameters([Parameter("command_timeout", value=0.5)])[0]
    assert result.successful and rig.node.p["command_timeout"] == 0.5
    assert not rig.node.set_parameters([Parameter("command_timeout", value=-1.0)])[0].successful
    assert not rig.node.set_parameters([Parameter("channel", value="can1")])[0].successful  # read-only


def _env():
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return env


def test_main_bad_value_one_line_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "hydrodrive_ros.nodes.can_bridge", "--ros-args", "-p",
                           "command_timeout:=9.0"], capture_output=True, text=True, timeout=30, env=_env())
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "command_timeout" in lines[0] and "[0.02, 5]" in lines[0], proc.stderr


WRAPPER = """
import sys, can
from hydrodrive_ros.can.candump import CandumpWriter
from hydrodrive_ros.nodes import can_bridge
listener = can.Bus(interface="virtual", channel="sig", receive_own_messages=False)
writer = CandumpWriter(sys.argv[1])
ready = lambda msg: open(sys.argv[1] + ".ready", "a").close()
notifier = can.Notifier(listener, [writer, ready])
code = can_bridge.main(["--ros-args", "-p", "interface:=virtual", "-p", "channel:=sig"])
notifier.stop(); writer.stop()
sys.exit(code)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_main_signal_sends_neutral_and_exits_0(tmp_path, cmap, sig):
    from hydrodrive_ros.can.candump import read

    log = tmp_path / "bus.log"
    proc = subprocess.Popen([sys.executable, "-c", WRAPPER, str(log)], env=_env(), stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 20
        while time.monotonic() < end and not Path(f"{log}.ready").exists():
            time.sleep(0.1)  # neutral keep-alive frames show the node is up
        proc.send_signal(sig)
        assert proc.wait(timeout=15) == 0, proc.stderr.read()
    finally:
        proc.kill()
    cmds = commands(cmap, list(read(log)))
    assert len(cmds) >= 4 and all(c.duty_a == c.duty_b == 0 for c in cmds[-4:])
    assert "Traceback" not in proc.stderr.read()
