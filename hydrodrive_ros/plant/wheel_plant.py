"""Pulse-level plant of ``n`` wheels: the paper's Fig. 1 model, stepped or run as a batch.

Chain per wheel (every array has one entry per wheel; batch arrays add time on axis 0):

    u --pump stage--> u_eff --x omega gain(rpm)--> dead time --eq. 1--> v (m/s) --integrate--> p (m)
      --play (backlash)--> s (m) --|ds|, eq. 3 noise--> encoder pulse count

``step(u, omega)`` holds the command ``u`` and engine speed ``omega`` (rev/s) for one step of
``dt`` seconds and returns the state at its end; ``run`` does the same for a whole series at
numpy speed (in cache-sized blocks of time) and is what analysis and fitting use.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import EncoderParams, PlantEffects, WheelParams
from hydrodrive_ros.plant.backlash import play, play_step
from hydrodrive_ros.plant.drive import DelayLine, FirstOrderLag, pole_at
from hydrodrive_ros.plant.encoder import Encoder, accumulate
from hydrodrive_ros.plant.pump import PumpStage, engine_gain

# Plant.run works in blocks of about this many samples (wheels x steps), 1 MB per float array:
# small enough for the cache and for the allocator to reuse the block temporaries.
BLOCK_SAMPLES = 131072


@dataclass
class PlantTrace:
    """Plant outputs at the end of each step; shape (n,) for ``step``, (steps, n) for ``run``.

    speed: true signed wheel speed over the step, m/s; position: wheel position, m;
    sensor: encoder-side (plate) position, m; pulses: cumulative encoder count.
    """

    speed: np.ndarray
    position: np.ndarray
    sensor: np.ndarray
    pulses: np.ndarray


def _column(values: Sequence[float]) -> np.ndarray:
    return np.asarray(values, dtype=float)


class Plant:
    """Simulated drivetrain of ``len(wheels)`` wheels at step ``dt`` s.

    ``sample_time`` is the step at which the parameters were identified (0.1 s): the pole,
    the dead time and the eq. 3 noise level are converted to ``dt`` so that the 100 ms
    behaviour is kept at a finer step. ``initial_gap`` in [-1, 1] places the sensor in the
    backlash gap at start (0: centred, +1: gap closed for forward travel).
    """

    def __init__(
        self,
        wheels: Sequence[WheelParams],
        dt: float,
        *,
        sample_time: float = 0.1,
        encoder: EncoderParams | None = None,
        effects: PlantEffects | None = None,
        noise: bool = True,
        rng: np.random.Generator | int | None = None,
        initial_gap: float = 0.0,
    ) -> None:
        n = len(wheels)
        self.n, self.dt = n, dt
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self.K = _column([w.K for w in wheels])
        self.backlash = _column([w.backlash for w in wheels])
        noise_scale = math.sqrt(sample_time / dt) if noise else 0.0
        self.k_noise = _column([w.k_noise for w in wheels]) * noise_scale
        self.pump = PumpStage(effects or PlantEffects(), n, dt)
        self.dead_time = DelayLine([w.dead_steps(dt, sample_time) for w in wheels], n)
        self.lag = FirstOrderLag(self.K, pole_at([w.a for w in wheels], dt, sample_time), n)
        self.encoder = Encoder(encoder or EncoderParams(), n)
        self.initial_gap = initial_gap
        self.reset()

    def reset(self) -> None:
        """Back to standstill at position 0 with the sensor at ``initial_gap`` in the gap."""
        for part in (self.pump, self.dead_time, self.lag, self.encoder):
            part.reset()
        self.position = np.zeros(self.n)
        self.sensor = -0.5 * self.initial_gap * self.backlash

    def step(self, u: np.ndarray | float, omega: np.ndarray | float) -> PlantTrace:
        """Advance one step of ``dt`` with command ``u`` and engine speed ``omega`` (rev/s)."""
        u = np.broadcast_to(np.asarray(u, dtype=float), (self.n,))
        omega = np.broadcast_to(np.asarray(omega, dtype=float), (self.n,))
        speed = self.lag.step(self.dead_time.step(self.pump.step(u) * omega * engine_gain(self.pump.effects, omega)))
        self.position = self.position + speed * self.dt
        sensor = play_step(self.sensor, self.position, self.backlash)
        w = self.rng.standard_normal(self.n)
        pulses = self.encoder.step(np.abs(sensor - self.sensor), self.k_noise, w)
        self.sensor = sensor
        return PlantTrace(speed, self.position.copy(), sensor.copy(), pulses)

    def run(self, u: np.ndarray, omega: np.ndarray | float) -> PlantTrace:
        """``step`` for every row of ``u`` (shape (steps, n)); ``omega`` broadcasts to it.

        Works through the series in blocks of ``BLOCK_SAMPLES`` // n rows so that the
        intermediate arrays stay in cache; the noise is drawn block by block in the order
        ``step`` draws it, so ``run`` gives exactly what ``step`` in a loop gives.
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != self.n:
            raise ValueError(f"u must have shape (steps, {self.n}), got {u.shape}")
        omega = np.broadcast_to(np.asarray(omega, dtype=float), u.shape)
        out = PlantTrace(*(np.empty(u.shape, dtype=dtype) for dtype in (float, float, float, np.int64)))
        for array in (out.speed, out.position, out.sensor, out.pulses):
            array.fill(0)  # touch the new memory in one pass: much cheaper than page by page in the blocks
        block = max(1, BLOCK_SAMPLES // self.n)
        w = np.empty((min(len(u), block), self.n))
        for start in range(0, len(u), block):
            rows = slice(start, min(start + block, len(u)))
            self._run_block(u[rows], omega[rows], w[: rows.stop - start], out, rows)
        return out

    def _run_block(self, u: np.ndarray, omega: np.ndarray, w: np.ndarray, out: PlantTrace, rows: slice) -> None:
        flow = self.pump.run(u) * omega
        if self.pump.effects.gain_rpm_c1 or self.pump.effects.gain_rpm_c2:
            flow = flow * engine_gain(self.pump.effects, omega)
        speed = self.lag.run(self.dead_time.run(flow), out=out.speed[rows])
        # position[k] = position[k-1] + speed[k] dt, added in the order ``step`` adds
        position = out.position[rows]
        accumulate(self.position, np.multiply(speed, self.dt, out=position), out=position)
        sensor = play(position, self.backlash, self.sensor, out=out.sensor[rows])
        travel = np.empty_like(sensor)  # |sensor[k] - sensor[k-1]|, unsigned: one encoder channel
        np.subtract(sensor[0], self.sensor, out=travel[0])
        np.subtract(sensor[1:], sensor[:-1], out=travel[1:])
        np.abs(travel, out=travel)
        self.rng.standard_normal(out=w)
        self.encoder.run(travel, self.k_noise, w, out=out.pulses[rows])
        self.position, self.sensor = position[-1].copy(), sensor[-1].copy()
