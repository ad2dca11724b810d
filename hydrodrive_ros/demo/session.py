"""Runs the closed-loop demo: plant_sim, can_bridge and controller on one bus, fed through the
setpoint topic by the demo's setpoint player, observed by its recorder, on ROS sim time
published by plant_sim.

Two bus modes:

* ``virtual`` (default): python-can's in-process ``virtual`` bus, every node in this process.
  All nodes share ONE SingleThreadedExecutor spun by the main thread.  Why one and not one per
  node in threads: every node is written for single-threaded callbacks, and the GIL lets only one
  Python callback run at a time anyway, so threads would add GIL hand-offs (5 ms switch interval)
  to the tick-to-frame path without adding parallelism; one executor keeps the order of callbacks
  deterministic and the shutdown simple (``bench/bench_nodes.py`` measures the resulting latency).
* ``socketcan:<channel>``: the three nodes as separate OS processes on a real SocketCAN channel
  (vcan0 in tests), as on the vehicle; only the player, recorder and bus log run in this process.

Either way the bus log is a python-can listener on its own bus handle writing candump format.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import can
import yaml

from hydrodrive_ros.can.candump import CandumpWriter
from hydrodrive_ros.commands.simulate import summarize
from hydrodrive_ros.demo.plots import plot_demo
from hydrodrive_ros.demo.recorder import DemoRecorder, summarize_demo
from hydrodrive_ros.demo.setpoint_player import SetpointSchedule
from hydrodrive_ros.parameters import DEFAULT_CONFIG, load_system
from hydrodrive_ros.simulation import simulate_closed_loop

NODE_NAMES = ("plant_sim", "can_bridge", "controller")
EFFECT_NAMES = ("deadzone", "saturation", "reverse_gain_ratio", "rate_limit", "extra_delay")
STOP_ORDER = ("controller", "can_bridge", "plant_sim")  # controller neutral first, the pump side last


class DemoError(RuntimeError):
    """The demo could not run (reported to the user as one line)."""


@dataclass
class DemoOptions:
    out: Path = Path("demo-output")
    bus: str = "virtual"
    profile: str = "paper_ramp_step"
    duration_s: float | None = None  # None: the whole profile
    time_scale: float = 2.0  # sim-s per wall-s
    engine_rpm: float = 1500.0
    seed: int = 0  # plant_sim noise seed (-1: random)
    plant_params: dict[str, object] = field(default_factory=dict)
    config: Path = DEFAULT_CONFIG
    startup_timeout_s: float = 20.0
    progress: Callable[[str], None] = lambda line: print(line, file=sys.stderr, flush=True)


@dataclass
class DemoOutcome:
    summary: dict
    table: str
    wall_s: float
    paths: dict[str, Path]


def parse_bus(spec: str) -> tuple[str, str | None]:
    """'virtual' -> ('virtual', None); 'socketcan:vcan0' -> ('socketcan', 'vcan0')."""
    interface, _, channel = spec.partition(":")
    if interface == "virtual" and not channel:
        return "virtual", None
    if interface == "socketcan" and channel:
        return "socketcan", channel
    raise DemoError(f"--bus {spec!r}: expected 'virtual' or 'socketcan:<channel>' (e.g. socketcan:vcan0)")


def node_parameters(opts: DemoOptions, interface: str, channel: str) -> dict[str, dict]:
    """Per-node parameter overrides (a ROS params file, on top of config/hydrodrive.yaml)."""
    bus = {"interface": interface, "channel": channel}
    plant = {**bus, "use_sim_time": False, "publish_clock": True, "time_scale": float(opts.time_scale),
             "engine_rpm": float(opts.engine_rpm), "seed": int(opts.seed),
             **{plant_parameter_name(k): v for k, v in opts.plant_params.items()}}
    return {
        "plant_sim": {"ros__parameters": plant},
        "can_bridge": {"ros__parameters": {**bus, "use_sim_time": True}},
        "controller": {"ros__parameters": {"use_sim_time": True}},
    }


def ros_arguments(opts: DemoOptions, params_file: Path) -> list[str]:
    return ["--ros-args", "--params-file", str(opts.config), "--params-file", str(params_file)]


def run_demo(opts: DemoOptions) -> DemoOutcome:
    interface, channel = parse_bus(opts.bus)
    system = load_system(opts.config)
    schedule = SetpointSchedule.from_profile(opts.profile, system.sample_time, system.wheel_names, opts.duration_s)
    opts.out.mkdir(parents=True, exist_ok=True)
    channel = channel or f"hydrodrive-demo-{os.getpid()}"
    params_file = opts.out / "demo_params.yaml"
    params_file.write_text(yaml.safe_dump(node_parameters(opts, interface, channel), sort_keys=False))
    recorder = DemoRecorder(schedule)
    log_bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False)
    bus_log = CandumpWriter(opts.out / "bus.log", channel=channel)
    notifier = can.Notifier(log_bus, [bus_log], timeout=0.05)
    opts.progress(f"demo: {opts.profile} ({schedule.duration_s:.0f} s sim, x{opts.time_scale:g} real time) "
                  f"on {interface}:{channel}, engine {opts.engine_rpm:.0f} rpm, output in {opts.out}/")
    start = time.monotonic()
    try:
        if interface == "virtual":
            _run_in_process(opts, schedule, recorder, params_file)
        else:
            _run_processes(opts, schedule, recorder, params_file)
    finally:
        notifier.stop()
        bus_log.stop()
        log_bus.shutdown()
    wall_s = time.monotonic() - start
    return _write_outputs(opts, system, schedule, recorder, wall_s, bus_log.count)


class _Progress:
    def __init__(self, opts: DemoOptions, schedule: SetpointSchedule, recorder: DemoRecorder):
        self.opts, self.schedule, self.recorder = opts, schedule, recorder
        self.start = time.monotonic()
        self.next_report = self.start + 5.0

    def __call__(self, player) -> None:
        now = time.monotonic()
        if player.start_s is None and now - self.start > self.opts.startup_timeout_s:
            why = ("plant_sim published no /clock" if player.now_s() <= 0.0 else
                   "the controller kept a wheel in neutral (no fresh encoder data or engine speed)")
            raise DemoError(f"the closed loop did not come up within {self.opts.startup_timeout_s:.0f} s: {why}")
        if now >= self.next_report:
            self.next_report += 5.0
            self.opts.progress(f"demo: sim {player.elapsed_s:5.1f} / {self.schedule.duration_s:.0f} s, "
                               f"wall {now - self.start:4.1f} s, controller ticks {self.recorder.tick_count}")

    def done(self, player) -> bool:
        # One tick past the end so the last sample is recorded.
        return player.start_s is not None and player.elapsed_s >= self.schedule.duration_s + 0.15


def create_system_nodes(context) -> dict[str, object]:
    """plant_sim, can_bridge and controller in ``context`` (parameters from its global arguments)."""
    from hydrodrive_ros.nodes.can_bridge import CanBridgeNode
    from hydrodrive_ros.nodes.controller import ControllerNode
    from hydrodrive_ros.nodes.plant_sim import PlantSimNode

    nodes: dict[str, object] = {}
    try:
        nodes["plant_sim"] = PlantSimNode(context=context)
        nodes["can_bridge"] = CanBridgeNode(context=context)
        nodes["controller"] = ControllerNode(context=context)
    except BaseException:
        for node in nodes.values():
            node.destroy_node()
        raise
    return nodes


def stop_system_nodes(executor, nodes: dict[str, object]) -> None:
    """Controller neutral first (and forwarded by the bridge), then the bridge's neutral frames, then the plant."""
    for name in STOP_ORDER:
        node = nodes.get(name)
        if node is None:
            continue
        if hasattr(node, "stop"):
            node.stop("demo finished")
            _spin_for(executor, 0.2)
        executor.remove_node(node)
        node.destroy_node()


def init_context(args: list[str]):
    """A fresh rclpy context; no rclpy signal handler, so Ctrl-C becomes KeyboardInterrupt here and the
    nodes are still alive in ``finally`` to send their neutral commands."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context


def _run_in_process(opts: DemoOptions, schedule: SetpointSchedule, recorder: DemoRecorder, params_file: Path):
    from rclpy.executors import SingleThreadedExecutor

    context = init_context(ros_arguments(opts, params_file))
    executor = SingleThreadedExecutor(context=context)
    nodes: dict[str, object] = {}
    try:
        nodes = create_system_nodes(context)
        _check_plant_params(nodes["plant_sim"], opts.plant_params)
        player, recorder_node = _ros_nodes_in(context, schedule, recorder)
        for node in [*nodes.values(), player, recorder_node]:
            executor.add_node(node)
        progress = _Progress(opts, schedule, recorder)
        while not progress.done(player):
            executor.spin_once(timeout_sec=0.05)
            progress(player)
    finally:
        # The player keeps publishing (zeros after the profile) until the controller has stopped.
        stop_system_nodes(executor, nodes)
        executor.shutdown()
        context.try_shutdown()


def _ros_nodes_in(context, schedule, recorder):
    from hydrodrive_ros.nodes.recorder import RecorderNode
    from hydrodrive_ros.nodes.setpoint_player import SetpointPlayerNode

    holder: dict[str, RecorderNode] = {}
    player = SetpointPlayerNode(schedule, ready=lambda: holder["recorder"].loop_live, context=context)
    holder["recorder"] = RecorderNode(recorder, lambda: player.start_s, context=context)
    return player, holder["recorder"]


def _spin_for(executor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)


def plant_parameter_name(name: str) -> str:
    """Hidden effects are plant_sim's ``effects.*`` parameters: 'deadzone' means 'effects.deadzone'."""
    return name if "." in name or name not in EFFECT_NAMES else f"effects.{name}"


def _check_plant_params(plant, params: dict[str, object]) -> None:
    unknown = [k for k in params if not plant.has_parameter(plant_parameter_name(k))]
    if unknown:
        raise DemoError(f"--plant-param: plant_sim has no parameter {', '.join(map(repr, unknown))}")


def _run_processes(opts: DemoOptions, schedule: SetpointSchedule, recorder: DemoRecorder, params_file: Path):
    from rclpy.executors import SingleThreadedExecutor

    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    context = init_context([])
    executor = SingleThreadedExecutor(context=context)
    try:
        for name in NODE_NAMES:
            logs[name] = (opts.out / f"{name}.log").open("w")
            code = f"import sys; from hydrodrive_ros.nodes.{name} import main; sys.exit(main())"
            procs[name] = subprocess.Popen([sys.executable, "-c", code, *ros_arguments(opts, params_file)],
                                           stdout=logs[name], stderr=subprocess.STDOUT)
        player, recorder_node = _ros_nodes_in(context, schedule, recorder)
        executor.add_node(player)
        executor.add_node(recorder_node)
        progress = _Progress(opts, schedule, recorder)
        while not progress.done(player):
            executor.spin_once(timeout_sec=0.05)
            progress(player)
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise DemoError(f"{name} exited with {proc.returncode} (log: {opts.out / (name + '.log')})")
    finally:
        for name in STOP_ORDER:
            proc = procs.get(name)
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        for log in logs.values():
            log.close()
        executor.shutdown()
        context.try_shutdown()
    bad = {name: p.returncode for name, p in procs.items() if p.returncode != 0}
    if bad:
        raise DemoError(f"node(s) did not exit cleanly: {bad} (logs in {opts.out}/)")


def _write_outputs(opts: DemoOptions, system, schedule: SetpointSchedule, recorder: DemoRecorder,
                   wall_s: float, frames: int) -> DemoOutcome:
    result = recorder.result()
    if len(result.t) < 2:
        raise DemoError(f"the controller published {recorder.tick_count} wheel states: no closed loop to report")
    demo = summarize_demo(result, schedule)
    core = simulate_closed_loop(schedule.values, opts.engine_rpm / 60.0, system.wheel_list, system.control,
                                dt=system.sample_time, encoder=system.encoder, seed=0)
    summary = {
        "wheels": demo.rows,
        "core_simulation": summarize(core, list(schedule.names)),
        "profile": opts.profile, "duration_s": schedule.duration_s, "engine_rpm": opts.engine_rpm,
        "bus": opts.bus, "time_scale": opts.time_scale, "plant_params": opts.plant_params,
        "setpoint_sign_changes": demo.setpoint_sign_changes,
        "controller_ticks": demo.ticks, "expected_ticks": demo.expected_ticks,
        "bus_frames": frames, "wall_s": round(wall_s, 2),
        "max_abs_u": [round(float(x), 4) for x in abs(result.u).max(axis=0)],
    }
    paths = {"summary": opts.out / "summary.json", "plot": opts.out / "demo.png", "bus_log": opts.out / "bus.log"}
    paths["summary"].write_text(json.dumps(summary, indent=2))
    plot_demo(result, list(schedule.names), paths["plot"],
              title=f"hydrodrive demo: {opts.profile}, {opts.bus} bus, engine {opts.engine_rpm:.0f} rpm")
    return DemoOutcome(summary=summary, table=demo.table(), wall_s=wall_s, paths=paths)
