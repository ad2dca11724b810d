"""CPU of each node process on its own (no other node running), from /proc/<pid>/stat.

Answers: is a node's CPU in the emulated guest the work it does for its inputs, or a fixed cost
of the process (executor wake-ups, timers, DDS)? Each executable of the installed package runs
alone for ``--seconds`` on vcan0 with config/hydrodrive.yaml, then an empty rclpy node as the floor.
Run it where vcan0 exists (in the VM: ``test/integration/run_with_vcan.sh --vm ./run python
test/integration/measure_node_cpu.py --out docs/figures/vcan/node_cpu_alone.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import vcan_vm
from system import EXECUTABLES, installed_package

EMPTY_NODE = ("import rclpy, rclpy.node; rclpy.init(); n = rclpy.node.Node('empty'); "
              "rclpy.spin(n)")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(argv: list[str], env: dict[str, str], settle_s: float, seconds: float) -> dict:
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(settle_s)  # imports and start-up are not the steady state
        c0, t0 = cpu_s(proc.pid), time.monotonic()
        time.sleep(seconds)
        c1, t1 = cpu_s(proc.pid), time.monotonic()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    return {"cpu_s": round(c1 - c0, 2), "wall_s": round(t1 - t0, 1),
            "percent_of_one_cpu": round(100 * (c1 - c0) / (t1 - t0), 1)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--settle", type=float, default=40.0, help="s after start before measuring")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    install = installed_package()
    env = {**install.env, "ROS_DOMAIN_ID": "77"}
    out = {"in_vm": vcan_vm.in_vm(), "seconds": args.seconds, "nodes": {}}
    for name in EXECUTABLES:
        argv = [str(install.executable(name)), "--ros-args", "--params-file", str(install.config),
                "-p", "channel:=vcan0", "-p", "interface:=socketcan"]
        out["nodes"][name] = measure(argv, env, args.settle, args.seconds)
        print(name, out["nodes"][name], flush=True)
    out["nodes"]["empty_rclpy_node"] = measure([sys.executable, "-c", EMPTY_NODE], env, args.settle, args.seconds)
    print("empty_rclpy_node", out["nodes"]["empty_rclpy_node"], flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
