"""Rolling encoder counters to unsigned wheel speed (m/s).

Each encoder frame carries a rolling pulse count and the pump ECU's rolling sample time (ms)
at which the count was latched. Speed comes from count and time *differences of the ECU*,
so it is immune to bus jitter and works in simulated time:

    speed = (pulses over the window) * pulse_length / (ECU time over the window)

The window (default 0.1 s, the controller's sample) is the paper's measurement y[k]:
the pulses counted over the last sample. Handled: wrap-around of both counters (modulo
arithmetic), missed frames (the differences just span more time; the alive counter says
how many frames were missed), and a counter reset (ECU restart, or a gap too long to
unwrap unambiguously): the history restarts and no speed is given until the next frame.
A frame of an ECU instant already seen (a replay, or a frozen ECU whose sample time stopped)
carries no new measurement and gives no speed, so a stuck ECU makes the data go stale.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass
class PulseCounterStats:
    frames: int = 0
    missed: int = 0  # frames missing according to the alive counter
    resets: int = 0  # history restarted: counter reset, long gap or implausible jump
    duplicates: int = 0  # same ECU sample time again


class PulseCounter:
    """Speed of one wheel from its rolling (count, sample time) pairs.

    pulse_length: m per pulse; window: s of ECU time the speed is averaged over (0: from the
    last frame only); count_span / time_span / alive_span: number of values of the rolling
    fields; max_gap: s of ECU time beyond which the wrap count is ambiguous (reset);
    max_speed: m/s above which a count jump is a counter reset, not motion.
    """

    def __init__(self, pulse_length: float, window: float = 0.1, *, count_span: int = 1 << 16,
                 time_span: int = 1 << 16, alive_span: int = 16, max_gap: float = 1.0,
                 max_speed: float = 30.0) -> None:
        self.pulse_length = pulse_length
        self.window_ms = window * 1000.0
        self.count_span, self.time_span, self.alive_span = count_span, time_span, alive_span
        self.max_gap_ms = min(max_gap * 1000.0, time_span / 2)
        self.max_speed = max_speed
        self.stats = PulseCounterStats()
        self.speed: float | None = None
        self._last: tuple[int, int, int | None] | None = None  # raw count, raw time, alive
        self._history: deque[tuple[float, int]] = deque()  # unwrapped (time ms, count)

    def reset(self) -> None:
        """Forget the history (e.g. after a reconnect); the next frame starts a new one."""
        self._last = None
        self._history.clear()
        self.speed = None

    def update(self, count: int, sample_time_ms: int, alive: int | None = None) -> float | None:
        """Add one frame; return the speed in m/s, or None while there is no valid difference."""
        self.stats.frames += 1
        if self._last is None:
            return self._restart(count, sample_time_ms, alive)
        last_count, last_time, last_alive = self._last
        dt = (sample_time_ms - last_time) % self.time_span
        dc = (count - last_count) % self.count_span
        if dt == 0:
            if dc == 0:
                self.stats.duplicates += 1
                return None  # nothing new was measured: never re-publish the last speed as fresh
            return self._reset(count, sample_time_ms, alive)  # new count at the same time: a restart
        if dt > self.max_gap_ms or dc * self.pulse_length / (dt / 1000.0) > self.max_speed:
            return self._reset(count, sample_time_ms, alive)
        if alive is not None and last_alive is not None:
            self.stats.missed += max(0, (alive - last_alive) % self.alive_span - 1)
        self._last = (count, sample_time_ms, alive)
        t_prev, c_prev = self._history[-1]
        now = (t_prev + dt, c_prev + dc)
        self._history.append(now)
        # keep one entry at or before the window start
        while len(self._history) > 2 and self._history[1][0] <= now[0] - self.window_ms:
            self._history.popleft()
        t0, c0 = self._history[0]
        self.speed = (now[1] - c0) * self.pulse_length / ((now[0] - t0) / 1000.0)
        return self.speed

    def _reset(self, count: int, sample_time_ms: int, alive: int | None) -> None:
        self.stats.resets += 1
        return self._restart(count, sample_time_ms, alive)

    def _restart(self, count: int, sample_time_ms: int, alive: int | None) -> None:
        self._last = (count, sample_time_ms, alive)
        self._history.clear()
        self._history.append((0.0, 0))
        self.speed = None
        return None
