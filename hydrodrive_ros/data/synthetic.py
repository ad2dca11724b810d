"""Simulated logs from the truth plant (the core pulse-level plant with its own effect chain).

Used by the tests, the benchmark and ``./run experiment --simulate``: the workflows must find
effects hidden here, so nothing in this module shares code with data/effects.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrodrive_ros.data.log_table import LogTable, build_table
from hydrodrive_ros.parameters import EncoderParams, PlantEffects, WheelParams
from hydrodrive_ros.sim.closed_loop import simulate_open_loop


def open_loop_table(t: np.ndarray, u: np.ndarray, rpm: np.ndarray, wheel: WheelParams, *,
                    effects: PlantEffects | None = None, seed: int = 0, noise: bool = True,
                    source: str = "simulated") -> tuple[LogTable, np.ndarray]:
    """Simulate the plant on an experiment; returns the log table and the signed true speed v (m/s)."""
    result = simulate_open_loop(u, rpm / 60.0, [wheel], effects=effects, noise=noise, seed=seed)
    columns = {"t": t, "u": u, "engine_rpm": rpm, "y": result.y[:, 0], "v_ref": result.v[:, 0]}
    return build_table(source, columns), result.v[:, 0]


def write_bus_log(path: str | Path, u: np.ndarray, rpm: np.ndarray, wheel: WheelParams, *,
                  effects: PlantEffects | None = None, seed: int = 0, substeps: int = 10,
                  encoder: EncoderParams | None = None, t0: float = 1_700_000_000.0) -> int:
    """A candump log of the bus for open-loop commands: the core plant inside the CAN tractor model.

    The plant (wheel on pump 1) steps at 0.1 s / ``substeps`` as plant_sim does; the commands go
    out as pump command frames every 0.1 s; encoder and EEC1 frames come from TractorSim.
    Returns the number of frames written.
    """
    from hydrodrive_ros.can.can_map import CanMap
    from hydrodrive_ros.can.candump import write
    from hydrodrive_ros.can.pump_link import CommandSender
    from hydrodrive_ros.can.tractor import EngineProfile, TractorSim
    from hydrodrive_ros.plant.wheel_plant import Plant

    dt = 0.1 / substeps
    plant = Plant([wheel], dt, sample_time=0.1, encoder=encoder, effects=effects, rng=seed)
    can_map = CanMap()
    times = tuple(float(x) for x in np.arange(len(rpm)) * 0.1)
    tractor = TractorSim(plant, can_map, engine=EngineProfile(times, tuple(float(r) for r in rpm)))
    sender = CommandSender(can_map, 1)
    frames = []
    for k, uk in enumerate(u):
        stamp = t0 + k * 0.1 + 0.002  # the command of sample k just after the sample instant
        for msg in sender.frames([uk], stamp):
            msg.timestamp = stamp
            frames.append(msg)
            tractor.receive(msg)
        for j in range(substeps):
            for msg in tractor.step(t0 + k * 0.1 + (j + 1) * dt):
                msg.timestamp = t0 + k * 0.1 + (j + 1) * dt
                frames.append(msg)
    return write(path, frames, "vcan0")
