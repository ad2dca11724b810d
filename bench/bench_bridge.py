"""can_bridge decode throughput with zero loss (target: >= 8,000 frames/s sustained, 30 s), and the
bridge's CPU with and without the CAN map's filters on a bus loaded with unrelated frames.

Throughput rows. ``core``: the decoder the node uses (CanMap.decode with checksum + PulseCounter)
on pre-built frames, as fast as it goes, one thread. ``node``: a CanBridgeNode on a python-can
virtual bus, spun by a SingleThreadedExecutor, fed by a sender thread paced at the target rate
(4 encoder frames + EEC1, all valid); every frame the bridge's reader receives is counted
(rx_frames) and must decode (decoded), and what it decodes is published to ROS as in
operation. Loss = sent - counted after the run (the virtual bus queue never drops, so a slow
reader shows up as backlog and, at the end, as frames still queued). The rate is counted frames
over the sender's active time; the target is met only at >= 8,000 frames/s with zero loss
(no allowance).

Filter rows (``filters on`` / ``filters off``): an active bridge on a virtual bus carrying the
vehicle's own traffic (4 encoders at 50 Hz, EEC1 at 20 Hz) plus ``UNRELATED_FPS`` frames/s of
J1939 ids that are not on the CAN map; CPU = the bridge's reader thread plus its executor thread
(thread CPU clocks; the sender is another thread) over the run, in percent of one core. On the
python-can virtual bus the filters run in python-can (software). The ``socketcan`` filter rows
measure the same on a real SocketCAN vcan0, where the kernel applies the filters: on this host's
vcan0 if it has one, else in the QEMU VM of test/integration/vcan_vm.py (TCG: its CPU is many times
slower than the host's, so its percentages compare with each other, not with the host rows); there
the sender is a separate process and the CPU is the whole bridge process.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
import uuid
from pathlib import Path

TITLE = "can_bridge decode throughput, zero loss (target >= 8000 frames/s for 30 s)"
TARGET_FPS = 8000.0
UNRELATED_FPS = 3000.0  # frames/s of ids not on the CAN map (a busy J1939 tractor bus)
REPO = Path(__file__).resolve().parents[1]
SOCKETCAN_CHANNEL = "vcan0"
UNRELATED_PGNS = (0xFEF1, 0xFEEE, 0xFEF2, 0xFEF5, 0xF003, 0xFECA, 0xFEE5, 0xFEFC)  # CCVS, ET1, LFE, AMB, EEC2, DM1...


def _frames(cmap, n: int) -> list:
    """n valid frames cycling wheel 1-4 encoders and EEC1, counters advancing like a real ECU."""
    out = []
    k = 0
    while len(out) < n:
        for i in range(4):
            out.append(cmap.encode_encoder(i, 5 * k * (i + 1), 20 * k, k))
        out.append(cmap.encode_engine_speed(745.0 + (k % 100)))
        k += 1
    return out[:n]


def bench_core(n: int) -> dict:
    from hydrodrive_ros.can.can_map import CanMap, EncoderFrame
    from hydrodrive_ros.can.pulse_counter import PulseCounter

    cmap = CanMap()
    frames = _frames(cmap, n)
    counters = [PulseCounter(4.7 / 2500) for _ in range(4)]
    start = time.perf_counter()
    decoded = 0
    for msg in frames:
        d = cmap.decode(msg.arbitration_id, msg.data)
        if isinstance(d, EncoderFrame):
            counters[d.index].update(d.count, d.sample_time_ms, d.alive)
        decoded += d is not None
    elapsed = time.perf_counter() - start
    return {"path": "core decode + pulse counter", "target_fps": "-", "duration_s": elapsed, "sent": n,
            "counted": decoded, "lost": n - decoded, "frames_per_s": decoded / elapsed, "max_backlog": 0,
            "ok": decoded == n}


def bench_node(seconds: float, fps: float) -> dict:
    import can
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from hydrodrive_ros.can.can_map import CanMap
    from hydrodrive_ros.nodes.can_bridge import CanBridgeNode
    from hydrodrive_ros.nodes.managed import bring_up

    channel = f"bench-{uuid.uuid4().hex[:8]}"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "43")))
    node = CanBridgeNode(context=context, parameter_overrides=[
        Parameter("interface", value="virtual"), Parameter("channel", value=channel)])
    bring_up(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sender = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    frames = _frames(CanMap(), 50_000)
    chunk = max(1, int(fps / 200))  # send in 5 ms bursts
    sent = [0]
    backlog = [0]
    window = [0.0, 0.0]  # sender's first and last send, perf_counter s
    done = threading.Event()

    def send() -> None:
        t0 = window[0] = time.perf_counter()
        k = 0
        while not done.is_set():
            due = t0 + sent[0] / fps
            now = time.perf_counter()
            if due > now:
                time.sleep(due - now)
            for _ in range(chunk):
                sender.send(frames[k])
                k = (k + 1) % len(frames)
                sent[0] += 1
            window[1] = time.perf_counter()

    def watch() -> None:
        queue = node.connection.bus.queue  # the virtual bus's receive queue
        while not done.is_set():
            backlog[0] = max(backlog[0], queue.qsize())
            time.sleep(0.05)

    threads = [threading.Thread(target=send, daemon=True), threading.Thread(target=watch, daemon=True)]
    start = time.perf_counter()
    for t in threads:
        t.start()
    while time.perf_counter() - start < seconds:
        executor.spin_once(timeout_sec=0.01)
    done.set()
    for t in threads:
        t.join()
    elapsed = time.perf_counter() - start
    drain_end = time.perf_counter() + 2.0
    while node.stats.snapshot()["rx_frames"] < sent[0] and time.perf_counter() < drain_end:
        executor.spin_once(timeout_sec=0.01)
    snap = node.stats.snapshot()
    node.destroy_node()
    executor.shutdown()
    sender.shutdown()
    rclpy.shutdown(context=context)
    counted = int(snap["decoded"])
    lost = sent[0] - int(snap["rx_frames"])
    rate = counted / (window[1] - window[0])
    return {"path": "node receive path (virtual bus, publishing)", "target_fps": fps, "duration_s": elapsed,
            "sent": sent[0], "counted": counted, "lost": lost, "frames_per_s": rate,
            "max_backlog": backlog[0], "ok": lost == 0 and counted == sent[0] and rate >= fps}


def _thread_cpu_s(thread: threading.Thread) -> float:
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


def _traffic(cmap, tick: int, unrelated: list, k: int, per_tick: int) -> tuple[list, int]:
    """The frames of one 10 ms tick: encoders every 20 ms, EEC1 every 50 ms, ``per_tick`` unrelated."""
    frames = []
    if tick % 2 == 0:
        frames += [cmap.encode_encoder(i, 7 * tick * (i + 1), 10 * tick, tick // 2) for i in range(4)]
    if tick % 5 == 0:
        frames.append(cmap.encode_engine_speed(1500.0))
    for _ in range(per_tick):
        frames.append(unrelated[k % len(unrelated)])
        k += 1
    return frames, k


def _unrelated_frames() -> list:
    import can

    from hydrodrive_ros.can import j1939

    return [can.Message(arbitration_id=j1939.make_id(6, pgn, sa), data=bytes(8), is_extended_id=True)
            for pgn in UNRELATED_PGNS for sa in (0x00, 0x03, 0x0B, 0x17)]


TICK_S = 0.01


def send_traffic(interface: str, channel: str, seconds: float, unrelated_fps: float, done=None) -> dict:
    """Send the own traffic plus ``unrelated_fps`` unrelated frames/s for ``seconds`` (or until ``done``)."""
    import can

    from hydrodrive_ros.can.can_map import CanMap

    bus = can.Bus(interface=interface, channel=channel, receive_own_messages=False)
    cmap, unrelated = CanMap(), _unrelated_frames()
    per_tick = int(unrelated_fps * TICK_S)
    sent, k, t0 = 0, 0, time.perf_counter()
    try:
        while time.perf_counter() - t0 < seconds and not (done is not None and done.is_set()):
            tick = int((time.perf_counter() - t0) / TICK_S)
            frames, k = _traffic(cmap, tick, unrelated, k, per_tick)
            for frame in frames:
                bus.send(frame)
            sent += len(frames)
            time.sleep(max(0.0, t0 + (tick + 1) * TICK_S - time.perf_counter()))
    finally:
        bus.shutdown()
    return {"sent": sent, "seconds": time.perf_counter() - t0}


SENDER = """
import json, sys
sys.path.insert(0, sys.argv[1])
from bench.bench_bridge import send_traffic
print(json.dumps(send_traffic("socketcan", sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))))
"""


def bench_filters(seconds: float, filters: bool, unrelated_fps: float = UNRELATED_FPS, interface: str = "virtual",
                  channel: str | None = None) -> dict:
    """CPU of an active bridge with or without the CAN map's filters, under unrelated traffic.

    virtual: the sender is a thread of this process; CPU = the bridge's reader thread + the
    executor (this) thread. socketcan: the sender is another process; CPU = this whole process.
    """
    import subprocess

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from hydrodrive_ros.nodes.can_bridge import CanBridgeNode
    from hydrodrive_ros.nodes.managed import bring_up

    channel = channel or f"bench-filters-{uuid.uuid4().hex[:8]}"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "43")))
    node = CanBridgeNode(context=context, parameter_overrides=[
        Parameter("interface", value=interface), Parameter("channel", value=channel),
        Parameter("can_filters", value=filters)])
    bring_up(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    done = threading.Event()
    result: dict = {}
    if interface == "virtual":
        sender = threading.Thread(target=lambda: result.update(send_traffic(interface, channel, seconds + 1.0,
                                                                            unrelated_fps, done)), daemon=True)
        sender.start()
    else:
        sender = subprocess.Popen([sys.executable, "-c", SENDER, str(REPO), channel, str(seconds + 1.0),
                                   str(unrelated_fps)], stdout=subprocess.PIPE, text=True)
    reader = node._reader

    def cpu_now() -> float:
        if interface == "virtual":
            return time.thread_time() + _thread_cpu_s(reader)
        return time.process_time()

    start, cpu0 = time.perf_counter(), cpu_now()
    while time.perf_counter() - start < seconds:
        executor.spin_once(timeout_sec=0.01)
    cpu, elapsed = cpu_now() - cpu0, time.perf_counter() - start
    done.set()
    if interface == "virtual":
        sender.join()
    else:
        result = json.loads(sender.communicate(timeout=60 + seconds)[0].strip().splitlines()[-1])
    snap = node.stats.snapshot()
    node.destroy_node()
    executor.shutdown()
    rclpy.shutdown(context=context)
    where = "virtual bus" if interface == "virtual" else f"{interface} {channel}" + (
        " in the QEMU VM" if os.environ.get("HYDRODRIVE_IN_VM") == "1" else "")
    return {"path": f"{where}, filters {'on' if filters else 'off'}: own traffic + {unrelated_fps:g} unrelated/s",
            "target_fps": "-", "duration_s": elapsed, "sent": result["sent"],
            "counted": int(snap["decoded"]), "lost": "-", "frames_per_s": snap["rx_frames"] / elapsed,
            "max_backlog": "-", "ok": "-", "cpu_percent": 100.0 * cpu / elapsed,
            "received": int(snap["rx_frames"]), "unknown_ids": int(snap["unknown_ids"]),
            "offered_fps": result["sent"] / result["seconds"]}


def run(args) -> list[dict]:
    quick = bool(getattr(args, "quick", False))
    seconds = float(getattr(args, "seconds", None) or (3.0 if quick else 30.0))
    fps = float(getattr(args, "fps", None) or TARGET_FPS)
    filter_s = 3.0 if quick else 20.0
    rows = [bench_core(20_000 if quick else 200_000), bench_node(seconds, fps),
            bench_filters(filter_s, filters=True), bench_filters(filter_s, filters=False)]
    if not quick:
        rows += socketcan_rows(filter_s)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    return [{k: row.get(k, "-") for k in columns} for row in rows]


def socketcan_rows(seconds: float, channel: str = SOCKETCAN_CHANNEL) -> list[dict]:
    """The filter rows on SocketCAN (kernel filters): here if vcan0 exists, else run in the QEMU VM."""
    sys.path.insert(0, str(REPO / "test" / "integration"))
    import vcan_vm

    if vcan_vm.in_vm() or vcan_vm.host_vcan_available(channel):
        return [bench_filters(seconds, f, interface="socketcan", channel=channel) for f in (True, False)]
    ok, why = vcan_vm.vm_possible()
    if not ok:
        return [{"path": f"socketcan {channel}: not measured", "ok": why}]
    out = REPO / ".cache" / "bench-bridge-socketcan.json"
    out.unlink(missing_ok=True)
    rc, text = vcan_vm.run_in_vm([sys.executable, str(Path(__file__).resolve()), "--socketcan-rows", str(out),
                                  "--filter-seconds", str(seconds)], cwd=REPO)
    if rc != 0 or not out.exists():
        last = text.strip().splitlines()[-1] if text.strip() else ""
        return [{"path": f"socketcan {channel} in the QEMU VM: not measured", "ok": f"exit {rc}: {last}"}]
    return json.loads(out.read_text())


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    parser = argparse.ArgumentParser(description=TITLE)
    parser.add_argument("--socketcan-rows", type=Path, help="only the SocketCAN filter rows, written as JSON here")
    parser.add_argument("--filter-seconds", type=float, default=20.0, help="duration of each filter row")
    parser.add_argument("--quick", action="store_true", help="3 s instead of 30 s")
    parser.add_argument("--seconds", type=float, help="duration of the node run")
    parser.add_argument("--fps", type=float, help=f"target frames/s (default {TARGET_FPS:g})")
    from bench.__main__ import format_table

    options = parser.parse_args()
    if options.socketcan_rows:
        rows = socketcan_rows(options.filter_seconds)
        options.socketcan_rows.write_text(json.dumps(rows, indent=2))
        print(format_table(rows))
    else:
        print(format_table(run(options)))
