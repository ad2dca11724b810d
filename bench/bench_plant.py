"""Batch simulator throughput: the full plant (``Plant.run``) against lfilter on eq. 1 alone.

Both get the same arrays: commands u of shape (steps, wheels) (a random walk in [-1, 1], so
the wheels reverse and the backlash gap opens and closes) and the engine speed of the paper's
tests (745 rpm). The baseline is ``scipy.signal.lfilter`` running only the linear part, eq. 1
H(z) = K (1 - a) / (1 - a z^-1) on omega * u, one call per distinct pole, along the time axis
of the same (steps, wheels) array. The plant adds everything else: 8-bit quantisation and
saturation, the dead time, wheel position, the play operator (backlash), eq. 3 noise with
Gaussian draws, the unsigned sensor travel (abs) and pulse counting. What is timed is
``Plant.run`` itself, which returns speed, position, sensor position and cumulative pulses
(four (steps, wheels) arrays); turning pulses into m/s is left out, as it is for lfilter.

Each side runs three times (quick: twice), alternating, and the best time of each is
reported: first touch of the large arrays and other load on the machine make single runs
noisy. ratio = best plant wall time / best lfilter wall time (the target: <= 3 at 1,000
wheels x 36,000 steps); ratio_cpu is the same with process CPU time, which other processes
on a busy machine disturb less.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.signal import lfilter

from hydrodrive_ros.parameters import load_system
from hydrodrive_ros.plant.wheel_plant import Plant

TITLE = "plant: batch simulator vs lfilter (eq. 1 only), wheel-steps per second"

ENGINE_RPM = 745.0  # the paper's open-loop test speed
FULL = (1000, 36000)  # wheels x steps: one hour at 10 Hz for 1,000 wheels
QUICK = (100, 3000)
TARGET_RATIO = 3.0


def commands(steps: int, wheels: int, seed: int = 1) -> np.ndarray:
    """Random-walk commands in [-1, 1], shape (steps, wheels), crossing zero now and then."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0.0, 0.05, (steps, wheels)), axis=0)
    return np.clip(walk, -1.0, 1.0)


def linear_part(x: np.ndarray, K: np.ndarray, a: np.ndarray) -> list[np.ndarray]:
    """eq. 1 alone with lfilter: one call per distinct pole on its (contiguous) columns of x = omega * u.

    The per-pole outputs are returned as they are, not copied into one array, so the
    baseline does no more than lfilter itself.
    """
    out = []
    for pole in np.unique(a):
        cols = np.flatnonzero(a == pole)
        sl = slice(cols[0], cols[-1] + 1)  # the wheels of one pole share K and are contiguous (see fleet)
        out.append(lfilter([K[cols[0]] * (1.0 - pole)], [1.0, -pole], x[:, sl], axis=0))
    return out


def fleet(n: int):
    """n wheels: the four Table 1 wheels, each for a contiguous quarter of the columns."""
    system = load_system()
    table = system.wheel_list
    return system, [table[i * len(table) // n] for i in range(n)]


def measure(wheels_n: int, steps: int, repeats: int) -> dict:
    system, wheels = fleet(wheels_n)
    u = commands(steps, wheels_n)
    omega = ENGINE_RPM / 60.0
    K = np.array([w.K for w in wheels])
    a = np.array([w.a for w in wheels])
    best = {"lfilter": [np.inf, np.inf], "plant": [np.inf, np.inf]}  # [wall s, cpu s]

    def timed(name: str, work) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        work()
        best[name][0] = min(best[name][0], time.perf_counter() - wall)
        best[name][1] = min(best[name][1], time.process_time() - cpu)

    def full_plant() -> None:
        Plant(wheels, system.sample_time, encoder=system.encoder, noise=True, rng=0).run(u, omega)

    x = u * omega  # the input of eq. 1, made outside the timing
    for _ in range(repeats):
        timed("lfilter", lambda: linear_part(x, K, a))
        timed("plant", full_plant)
    best_lfilter, best_plant = best["lfilter"][0], best["plant"][0]
    work = wheels_n * steps
    ratio = best_plant / best_lfilter
    return {
        "wheels": wheels_n,
        "steps": steps,
        "lfilter_s": round(best_lfilter, 3),
        "plant_s": round(best_plant, 3),
        "lfilter_wsteps_per_s": float(f"{work / best_lfilter:.4g}"),
        "plant_wsteps_per_s": float(f"{work / best_plant:.4g}"),
        "ratio": round(ratio, 2),
        "ratio_cpu": round(best["plant"][1] / best["lfilter"][1], 2),
        "target": f"<= {TARGET_RATIO:g}",
        "met": bool(ratio <= TARGET_RATIO),
    }


def run(args: argparse.Namespace) -> list[dict]:
    wheels_n, steps = QUICK if getattr(args, "quick", False) else FULL
    repeats = 2 if getattr(args, "quick", False) else 3
    return [measure(wheels_n, steps, repeats)]
