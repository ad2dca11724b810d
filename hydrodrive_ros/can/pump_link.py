"""Both ends of the pump-command link: the bridge's sender and the pump ECU's receiver.

Sender (can_bridge): every new command becomes one frame per pump with the next alive
counter; a command is sent once, never repeated. The bridge sends neutral (duties 0) when
no new command arrived for ``timeout`` s, so a stale command never goes out with a fresh
alive counter.

Receiver (plant_sim, like a real pump ECU): a pump goes neutral when no valid frame arrived
for ``timeout`` s, and at once on a frame with a bad checksum or length (dropped by the
CanMap), a repeated alive counter (the sender is stuck) or a counter jump larger than
``max_counter_jump``, or both solenoids energised. The next valid frame resumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
import numpy as np

from hydrodrive_ros.can.can_map import CanMap, CommandFrame
from hydrodrive_ros.plant.pwm import command_to_duties, duties_to_command


class CommandSender:
    """Pump commands u (n,) to command frames with per-pump alive counters."""

    def __init__(self, can_map: CanMap, n: int | None = None) -> None:
        self.can_map = can_map
        self.n = n if n is not None else len(can_map.commands)
        if self.n > len(can_map.commands):
            raise ValueError(f"{self.n} pumps but the CAN map has {len(can_map.commands)} command messages")
        self.alive_span = can_map.counter_span("command", can_map.config.alive_counter_signal)
        self.alive = [0] * self.n  # counter of the next frame per pump
        self.last_duties: list[tuple[int, int]] = [(0, 0)] * self.n

    def frames(self, u: np.ndarray | list[float], timestamp: float = 0.0) -> list[can.Message]:
        """One frame per pump for command ``u`` (saturated, NaN neutral, 8-bit duties)."""
        duty_a, duty_b = command_to_duties(np.asarray(u, dtype=float).reshape(self.n))
        out = []
        for i in range(self.n):
            out.append(self.can_map.encode_command(i, int(duty_a[i]), int(duty_b[i]), self.alive[i], timestamp))
            self.alive[i] = (self.alive[i] + 1) % self.alive_span
            self.last_duties[i] = (int(duty_a[i]), int(duty_b[i]))
        return out

    def neutral_frames(self, timestamp: float = 0.0) -> list[can.Message]:
        return self.frames(np.zeros(self.n), timestamp)


@dataclass
class PumpState:
    """What one pump does now: ``u`` applied and why (``status``), time of the last valid frame."""

    u: float = 0.0
    status: str = "no command"
    last_valid: float = -math.inf
    last_seen: float = -math.inf  # last checksum-valid frame, accepted or not
    last_alive: int | None = None
    accepted: int = 0
    rejected: int = 0


class PumpEcu:
    """Receiver side for ``n`` pumps; ``now`` is the ECU's clock in s (sim time in plant_sim)."""

    def __init__(self, n: int, timeout: float = 0.3, max_counter_jump: int = 3, alive_span: int = 16) -> None:
        self.n, self.timeout, self.max_counter_jump, self.alive_span = n, timeout, max_counter_jump, alive_span
        self.pumps = [PumpState() for _ in range(n)]

    def receive(self, frame: CommandFrame, now: float) -> bool:
        """Apply a decoded (checksum-valid) frame; False when refused (pump goes neutral)."""
        if frame.index >= self.n:
            return False
        pump = self.pumps[frame.index]
        previous, pump.last_alive = pump.last_alive, frame.alive
        fresh = now - pump.last_seen <= self.timeout  # after a silence any counter starts a new sequence
        pump.last_seen = now
        if previous is not None and fresh:
            step = (frame.alive - previous) % self.alive_span
            if step == 0:
                return self._refuse(pump, "repeated alive counter")
            if step > self.max_counter_jump:
                return self._refuse(pump, f"alive counter jumped by {step}")
        u = float(duties_to_command(frame.duty_a, frame.duty_b))
        if math.isnan(u):
            return self._refuse(pump, "both solenoids energised")
        pump.u, pump.status, pump.last_valid = u, "ok", now
        pump.accepted += 1
        return True

    def reject(self, index: int, reason: str) -> None:
        """A frame for pump ``index`` was dropped (bad checksum / length): neutral now."""
        if 0 <= index < self.n:
            self._refuse(self.pumps[index], reason)

    def _refuse(self, pump: PumpState, reason: str) -> bool:
        pump.u, pump.status = 0.0, f"neutral: {reason}"
        pump.last_valid = -math.inf
        pump.rejected += 1
        return False

    def command(self, now: float) -> np.ndarray:
        """Commands applied at ``now``: neutral for every pump without a valid frame in ``timeout``."""
        out = np.zeros(self.n)
        for i, pump in enumerate(self.pumps):
            if now - pump.last_valid > self.timeout:
                if pump.status == "ok":
                    pump.status = "neutral: command timeout"
                pump.u = 0.0
            out[i] = pump.u
        return out
