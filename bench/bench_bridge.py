"""can_bridge decode throughput with zero loss (target: >= 8,000 frames/s sustained, 30 s).

Two rows. ``core``: the decoder the node uses (CanMap.decode with checksum + PulseCounter)
on pre-built frames, as fast as it goes, one thread. ``node``: a CanBridgeNode on a python-can
virtual bus, spun by a SingleThreadedExecutor, fed by a sender thread paced at the target rate
(4 encoder frames + EEC1, all valid); every frame the bridge's reader receives is counted
(rx_frames) and must decode (decoded), and what it decodes is published to ROS as in
operation. Loss = sent - counted after the run (the virtual bus queue never drops, so a slow
reader shows up as backlog and, at the end, as frames still queued).
"""

from __future__ import annotations

import argparse
import os
import threading
import time
import uuid

TITLE = "can_bridge decode throughput, zero loss (target >= 8000 frames/s for 30 s)"
TARGET_FPS = 8000.0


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

    channel = f"bench-{uuid.uuid4().hex[:8]}"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "43")))
    node = CanBridgeNode(context=context, parameter_overrides=[
        Parameter("interface", value="virtual"), Parameter("channel", value=channel)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sender = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    frames = _frames(CanMap(), 50_000)
    chunk = max(1, int(fps / 200))  # send in 5 ms bursts
    sent = [0]
    backlog = [0]
    done = threading.Event()

    def send() -> None:
        t0 = time.perf_counter()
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
    return {"path": "node receive path (virtual bus, publishing)", "target_fps": fps, "duration_s": elapsed,
            "sent": sent[0], "counted": counted, "lost": lost, "frames_per_s": counted / elapsed,
            "max_backlog": backlog[0], "ok": lost == 0 and counted == sent[0] and counted / elapsed >= 0.98 * fps}


def run(args) -> list[dict]:
    quick = bool(getattr(args, "quick", False))
    seconds = float(getattr(args, "seconds", None) or (3.0 if quick else 30.0))
    fps = float(getattr(args, "fps", None) or TARGET_FPS)
    return [bench_core(20_000 if quick else 200_000), bench_node(seconds, fps)]


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    parser = argparse.ArgumentParser(description=TITLE)
    parser.add_argument("--quick", action="store_true", help="3 s instead of 30 s")
    parser.add_argument("--seconds", type=float, help="duration of the node run")
    parser.add_argument("--fps", type=float, help=f"target frames/s (default {TARGET_FPS:g})")
    from bench.__main__ import format_table

    print(format_table(run(parser.parse_args())))
