"""Node timing on the in-process bus: plant_sim + can_bridge + controller on python-can's
``virtual`` bus in one process, as ``./run demo`` runs them, for both ways of spinning them
(``hydrodrive_ros.nodes.demo_session.NodeSpinner``: one SingleThreadedExecutor for all nodes, or one
per node in its own thread); wall-clock time (no sim time), the paper's ramp-and-step setpoints through the
setpoint topic.

Measured, per 10 Hz controller tick:
* tick-to-frame latency: from the start of the controller's timer callback (time.time()) to the
  bus timestamps (python-can virtual: time.time() at send) of that tick's pump command frames,
  first and last of the four;
* encoder data age: tick start minus the bus timestamp of the newest measured-speed message the
  controller had processed before the tick (its header stamp is the encoder frame's bus time);
* timer jitter: |lateness - median lateness| of each tick against the ideal grid t0 + k * period;
* controller tick callback duration (its share of the latency);
* CPU per node: thread CPU time (time.thread_time) spent in each node's callbacks, plus the
  bridge's reader thread and plant_sim's simulation thread (/proc/self/task/<tid>/stat), as % of
  one core over the run; "whole process" includes the executor and DDS overhead.
The first WARMUP_S seconds (discovery, first calls) are not counted.
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
from pathlib import Path

import can
import numpy as np
import yaml

from hydrodrive_ros.nodes.demo_session import EXECUTOR_MODES
from hydrodrive_ros.parameters import DEFAULT_CONFIG, load_system
from hydrodrive_ros.sim.setpoint_schedule import SetpointSchedule

TITLE = "ROS nodes on the in-process bus: tick-to-frame latency, encoder data age, timer jitter, CPU"
TARGET_LATENCY_P99_MS = 5.0
TARGET_JITTER_P99_MS = 5.0
WARMUP_S = 1.0


class _FrameLog(can.Listener):
    """Timestamps of the pump command frames seen on the bus."""

    def __init__(self, command_ids: set[int]):
        self.command_ids = command_ids
        self.stamps: list[float] = []
        self.lock = threading.Lock()

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id in self.command_ids:
            with self.lock:
                self.stamps.append(msg.timestamp)


class _CpuMeter:
    """Thread CPU time spent in the callbacks of one node (wraps its timers and subscriptions)."""

    def __init__(self, node):
        self.seconds = 0.0
        for entity in [*node.timers, *node.subscriptions]:
            entity.callback = self._wrap(entity.callback)

    def _wrap(self, callback):
        def wrapped(*args):
            start = time.thread_time()
            try:
                return callback(*args)
            finally:
                self.seconds += time.thread_time() - start
        return wrapped


def _thread_cpu_s(native_id: int) -> float:
    fields = Path(f"/proc/self/task/{native_id}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _percentiles(x, unit_scale=1e3) -> dict[str, float]:
    x = np.asarray(x, dtype=float) * unit_scale
    if len(x) == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": round(float(np.percentile(x, 50)), 3), "p99": round(float(np.percentile(x, 99)), 3),
            "max": round(float(x.max()), 3)}


def measure(duration_s: float, mode: str = "single", domain_id: int | None = None) -> dict:
    """Run the three nodes for duration_s (wall) and return the raw measurements."""
    from hydrodrive_ros.can.can_map import KIND_COMMAND, CanMap
    from hydrodrive_ros.nodes import topics
    from hydrodrive_ros.nodes.demo_session import (
        MANAGED,
        NodeSpinner,
        create_system_nodes,
        init_context,
        stop_system_nodes,
    )
    from hydrodrive_ros.nodes.managed import bring_up
    from hydrodrive_ros.nodes.setpoint_player import SetpointPlayerNode

    system = load_system(DEFAULT_CONFIG)
    channel = f"hydrodrive-bench-{os.getpid()}"
    bus_params = {"interface": "virtual", "channel": channel}
    params = {"plant_sim": {"ros__parameters": {**bus_params, "publish_clock": False, "use_sim_time": False,
                                                "engine_rpm": 1500.0}},
              "can_bridge": {"ros__parameters": bus_params}}
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as fh:
        yaml.safe_dump(params, fh)
    can_map = CanMap()
    frames = _FrameLog({fid for fid in can_map.frame_ids if can_map.kind_of(fid) == KIND_COMMAND})
    log_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    notifier = can.Notifier(log_bus, [frames], timeout=0.01)
    context = init_context(["--ros-args", "--params-file", str(DEFAULT_CONFIG), "--params-file", fh.name],
                           domain_id=domain_id)
    spinner = NodeSpinner(context, mode)
    nodes: dict = {}
    ticks: list[float] = []
    ages: list[float] = []
    durations: list[float] = []
    try:
        nodes = create_system_nodes(context)
        for name in MANAGED:  # what autostart does: configure, then activate
            assert bring_up(nodes[name]), f"{name}: {nodes[name].configure_error}"
        schedule = SetpointSchedule.from_profile("paper_ramp_step", system.sample_time, system.wheel_names)
        player = SetpointPlayerNode(schedule, use_sim_time=False, context=context)
        meters = {name: _CpuMeter(node) for name, node in nodes.items()}
        controller = nodes["controller"]
        latest = {"stamp": None}
        for sub in controller.subscriptions:
            if sub.topic_name == topics.MEASURED_SPEED:
                inner = sub.callback

                def on_speed(msg, inner=inner):
                    inner(msg)
                    latest["stamp"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                sub.callback = on_speed
        tick = controller.timer.callback

        def on_tick():
            start = time.time()
            ticks.append(start)
            if latest["stamp"] is not None:
                ages.append(start - latest["stamp"])
            tick()
            durations.append(time.time() - start)
        controller.timer.callback = on_tick
        for node in [*nodes.values(), player]:
            spinner.add(node)
        threads = {"can_bridge reader thread": nodes["can_bridge"]._reader,
                   "plant_sim simulation thread": nodes["plant_sim"]._thread}
        if mode == "threads":  # the executor threads: CPU of each node's callbacks plus its executor overhead
            threads.update({f"{name} executor thread": spinner.thread_of(node) for name, node in nodes.items()})
        threads_cpu0 = {name: _thread_cpu_s(t.native_id) for name, t in threads.items()}
        wall0, cpu0 = time.monotonic(), time.process_time()
        while time.monotonic() - wall0 < duration_s:
            spinner.spin_once(0.05)
        wall = time.monotonic() - wall0
        cpu = {name: meter.seconds for name, meter in meters.items()}
        for name, thread in threads.items():
            cpu[name] = _thread_cpu_s(thread.native_id) - threads_cpu0[name]
        process_cpu = time.process_time() - cpu0
    finally:
        stop_system_nodes(spinner, nodes)
        spinner.shutdown()
        context.try_shutdown()
        notifier.stop()
        log_bus.shutdown()
        os.unlink(fh.name)
    return {"ticks": np.array(ticks), "ages": np.array(ages), "durations": np.array(durations),
            "frames": np.array(sorted(frames.stamps)),
            "period": system.sample_time, "pumps": len(system.wheel_names), "wall": wall, "cpu": cpu,
            "process_cpu": process_cpu, "load": os.getloadavg()[0]}


def tick_frame_latency(ticks: np.ndarray, frames: np.ndarray, pumps: int) -> tuple[np.ndarray, np.ndarray, int]:
    """(first, last) frame latency per tick, s, from the command frames sent in [tick, next tick);
    ticks without a full set of ``pumps`` frames are counted as missed."""
    first, last, missed = [], [], 0
    bounds = np.append(ticks[1:], np.inf)
    for start, stop in zip(ticks, bounds, strict=True):
        a, b = np.searchsorted(frames, start), np.searchsorted(frames, stop)
        if b - a < pumps:
            missed += 1
            continue
        first.append(frames[a] - start)
        last.append(frames[a + pumps - 1] - start)
    return np.array(first), np.array(last), missed


def timer_jitter(ticks: np.ndarray, period: float) -> np.ndarray:
    """|lateness - median lateness| of each tick against the grid ticks[0] + k * period, s."""
    k = np.round((ticks - ticks[0]) / period)
    late = ticks - (ticks[0] + k * period)
    return np.abs(late - np.median(late))


def run(args) -> list[dict]:
    duration = 8.0 if args.quick else 60.0
    rows = []
    for mode in EXECUTOR_MODES:
        rows += _rows(mode, measure(duration, mode))
    return rows


def _rows(mode: str, m: dict) -> list[dict]:
    # Steady state: the first WARMUP_S include DDS discovery and first-call imports.
    ticks = m["ticks"][m["ticks"] >= m["ticks"][0] + WARMUP_S]
    first, last, missed = tick_frame_latency(ticks, m["frames"], m["pumps"])
    jitter = timer_jitter(ticks, m["period"])
    rows = []

    def row(quantity, unit, stats, target=None, n=""):
        met = "" if target is None else ("yes" if stats["p99"] < target else "NO")
        rows.append({"executor": mode, "quantity": quantity, "unit": unit, **stats,
                     "target p99": target if target else "", "met": met, "n": n})

    def value(quantity, unit, v):
        row(quantity, unit, {"p50": v, "p99": "", "max": ""})

    row("tick -> last command frame", "ms", _percentiles(last), TARGET_LATENCY_P99_MS, len(last))
    row("tick -> first command frame", "ms", _percentiles(first), None, len(first))
    row("encoder data age at tick", "ms", _percentiles(m["ages"]), None, len(m["ages"]))
    row("timer jitter", "ms", _percentiles(jitter), TARGET_JITTER_P99_MS, len(jitter))
    row("controller tick callback", "ms", _percentiles(m["durations"]), None, len(m["durations"]))
    for name, seconds in m["cpu"].items():
        value(f"CPU {name}", "% core", round(100 * seconds / m["wall"], 2))
    value("CPU whole process", "% core", round(100 * m["process_cpu"] / m["wall"], 2))
    value("ticks without 4 command frames", "count", missed)
    value("machine load average (1 min) after the run", "procs", round(m["load"], 2))
    return rows
