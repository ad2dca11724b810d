"""Linear pump-motor dynamics: eq. 1 of the paper, with transfer delay and engine scaling.

eq. 1:  H(z) = K (1 - a) / (1 - a z^-1)

With the 0.1 s transfer delay and the engine speed omega (rev/s) scaling the flow, the wheel
speed over sample k is  v[k] = a v[k-1] + K (1 - a) omega[k-d] u[k-d]  (d = delay / dt; d = 1
for the paper's 0.1 s at 100 ms). ``a`` is identified at the 0.1 s sample time; at another
step ``dt`` the same time constant gives a_dt = a ** (dt / 0.1).
"""

from __future__ import annotations

import numpy as np

# From this many channels on, FirstOrderLag.run steps rows instead of calling lfilter per pole.
ROW_RECURSION_MIN_CHANNELS = 64


def pole_at(a: np.ndarray | float, dt: float, sample_time: float) -> np.ndarray:
    """The pole of eq. 1 for step ``dt`` s, keeping the time constant of ``a`` at ``sample_time``."""
    return np.asarray(a, dtype=float) ** (dt / sample_time)


class FirstOrderLag:
    """eq. 1, H(z) = K (1 - a) / (1 - a z^-1), for ``n`` channels with their own K and a.

    ``step`` advances one sample; ``run`` filters a whole series (time on axis 0) with
    scipy's lfilter and leaves the state as ``step`` would. The state is kept at unit gain
    so that channels sharing a pole share one lfilter call.
    """

    def __init__(self, gain: np.ndarray | float, a: np.ndarray | float, n: int) -> None:
        self.gain = np.broadcast_to(np.asarray(gain, dtype=float), (n,)).copy()
        self.a = np.broadcast_to(np.asarray(a, dtype=float), (n,)).copy()
        self.state = np.zeros(n)

    def reset(self) -> None:
        self.state[:] = 0.0

    def step(self, x: np.ndarray) -> np.ndarray:
        self.state = self.a * self.state + (1.0 - self.a) * x
        return self.gain * self.state

    def run(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Filter ``x`` of shape (steps, n), into ``out`` if given."""
        if x.shape[1] >= ROW_RECURSION_MIN_CHANNELS:
            return self._run_rows(x, out)
        # Imported here: scipy.signal is over half the import time of every node, which only
        # ever calls ``step`` (seconds per process start in the emulated vcan test VM).
        from scipy.signal import lfilter

        unit = np.empty_like(x, dtype=float)
        for a in np.unique(self.a):
            cols = np.flatnonzero(self.a == a)
            zi = (a * self.state[cols])[np.newaxis, :]
            unit[:, cols], _ = lfilter([1.0 - a], [1.0, -a], x[:, cols], axis=0, zi=zi)
        if len(x):
            self.state = unit[-1].copy()
        if out is None:
            return unit * self.gain
        return np.multiply(unit, self.gain, out=out)


    def _run_rows(self, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``run`` as the recursion of ``step``, one whole row (all channels) per sample.

        For many channels this beats lfilter, which walks each column of a (steps, n)
        array with a stride of n; it also rounds exactly as ``step`` does.
        """
        unit = np.empty_like(x, dtype=float) if out is None else out
        drive = (1.0 - self.a) * x
        state = self.state
        for k in range(len(x)):
            np.multiply(self.a, state, out=unit[k])
            state = np.add(unit[k], drive[k], out=unit[k])
        if len(x):
            self.state = unit[-1].copy()
        unit *= self.gain
        return unit


class DelayLine:
    """Pure transport delay, ``steps[i]`` samples for channel i (zeros initially)."""

    def __init__(self, steps: np.ndarray | int, n: int) -> None:
        self.steps = np.broadcast_to(np.asarray(steps, dtype=int), (n,)).copy()
        self.history = np.zeros((int(self.steps.max(initial=0)), n))  # oldest first
        self._cols = np.arange(n)

    def reset(self) -> None:
        self.history[:] = 0.0

    def step(self, x: np.ndarray) -> np.ndarray:
        return self.run(np.asarray(x, dtype=float)[np.newaxis, :])[0]

    def run(self, x: np.ndarray) -> np.ndarray:
        """Delay a series (time on axis 0), continuing from the stored history."""
        depth = len(self.history)
        if depth == 0:
            return x
        joined = np.concatenate([self.history, x], axis=0)
        rows = np.arange(len(x))[:, np.newaxis] + (depth - self.steps)[np.newaxis, :]
        self.history = joined[len(joined) - depth:].copy()
        return joined[rows, self._cols]
