"""Fitting machinery shared by identification and discrepancy: noise weights and grid searches.

The model output is linear in K except through the backlash, so every candidate column gets
its best gain in closed form (c = <w y, y_hat> / <w y_hat, y_hat>) and the grids only span the
other parameters. Grids are refined coarse-to-fine; all searches of one round are evaluated
together as parallel columns of one batch simulation (effects.simulate).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hydrodrive_ros.data.effects import ParamSpec


def noise_sigma(y_model: np.ndarray, y: np.ndarray, k_noise: float, quantum: float, y_floor: float = 0.3
                ) -> np.ndarray:
    """Standard deviation (m/s) of a measured sample under eq. 3 plus pulse quantisation.

    eq. 3 gives k_noise * speed; the count of whole pulses adds a differenced uniform error of
    variance quantum^2 / 6 (quantum = one pulse per sample, m/s). The speed scale is the mean of
    the model's and the measured value so that neither a wrong model nor the noise dominates,
    and never below ``y_floor`` m/s: k_noise estimated from a wrong model is large, and the
    floor then keeps the (exact) standstill samples from outweighing everything else.
    """
    scale = np.maximum(0.5 * (np.abs(y_model) + np.abs(y)), y_floor)
    return np.sqrt((k_noise * scale) ** 2 + quantum**2 / 6.0)


def relative_noise(y: np.ndarray, y_model: np.ndarray, quantum: float, y_min: float) -> tuple[float, float, int]:
    """eq. 3's k_noise from the relative residual (y - y_model) / y_model where y_model > y_min.

    The quantisation variance is removed first. Returns (k_noise, standard error, samples used).
    """
    use = y_model > y_min
    n = int(use.sum())
    if n < 10:
        return math.nan, math.nan, n
    rel2 = ((y[use] - y_model[use]) ** 2 - quantum**2 / 6.0) / y_model[use] ** 2
    k2 = max(float(np.mean(rel2)), 0.0)
    k = math.sqrt(k2)
    se = float(np.std(rel2) / math.sqrt(n)) / (2.0 * k) if k > 0 else math.nan
    return k, se, n


def scaled_sse(y: np.ndarray, y_hat: np.ndarray, weight: np.ndarray, *, scale_gain: bool = True,
               gain_range: tuple[float, float] = (0.5, 2.0)) -> tuple[np.ndarray, np.ndarray]:
    """Weighted SSE of each column of ``y_hat`` (n, m) against ``y`` (n,), with the best gain.

    ``weight`` = 1 / sigma^2 (0 where a sample is not used). Returns (sse, gain) per column.
    """
    wy = (weight * y)[:, np.newaxis]
    if scale_gain:
        num = np.sum(wy * y_hat, axis=0)
        den = np.sum(weight[:, np.newaxis] * y_hat**2, axis=0)
        gain = np.clip(np.divide(num, den, out=np.ones_like(num), where=den > 0), *gain_range)
    else:
        gain = np.ones(y_hat.shape[1])
    r = y[:, np.newaxis] - gain[np.newaxis, :] * y_hat
    return np.sum(weight[:, np.newaxis] * r**2, axis=0), gain


@dataclass
class Dim:
    """A searched parameter; ``half_span`` None = the whole range of ``spec`` at level 0."""

    spec: ParamSpec
    points: int = 7
    half_span: float | None = None


@dataclass
class GridSearch:
    """Coarse-to-fine grid search of ``dims`` around ``params`` (a full parameter mapping).

    Each level proposes a full grid (the product of the dims' points); after scoring, the best
    point becomes the centre and the spacing shrinks to one previous grid step. ``K`` follows
    the closed-form gain of the best column when ``scale_gain``.
    """

    params: dict[str, float]
    dims: list[Dim]
    levels: int = 5
    scale_gain: bool = True
    level: int = 0
    best_score: float = math.inf
    history: list[tuple[dict[str, float], float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._spacing: dict[str, float | None] = {d.spec.name: d.half_span for d in self.dims}
        self._proposed: list[dict[str, float]] = []

    @property
    def done(self) -> bool:
        return self.level >= self.levels

    def _axis(self, dim: Dim) -> np.ndarray:
        spec = dim.spec
        to = np.log if spec.log else (lambda x: x)
        back = np.exp if spec.log else (lambda x: x)
        lo, hi = to(spec.lo), to(spec.hi)
        half = self._spacing[spec.name]
        if half is None:
            values = np.linspace(lo, hi, dim.points)
        else:
            center = float(to(self.params[spec.name])) if math.isfinite(self.params[spec.name]) else hi
            values = np.clip(np.linspace(center - half, center + half, dim.points), lo, hi)
        values = back(values)
        if spec.step:
            values = np.clip(np.round(values / spec.step) * spec.step, spec.lo, spec.hi)
            if half is not None and self.level > 0:
                c = round(self.params[spec.name] / spec.step) * spec.step
                values = np.concatenate([values, [c - spec.step, c, c + spec.step]])
                values = np.clip(values, spec.lo, spec.hi)
        return np.unique(np.round(values, 12))

    def propose(self) -> list[dict[str, float]]:
        axes = [self._axis(d) for d in self.dims]
        grid = np.meshgrid(*axes, indexing="ij")
        self._proposed = []
        for values in zip(*(g.ravel() for g in grid), strict=True):
            p = dict(self.params)
            p.update({d.spec.name: float(v) for d, v in zip(self.dims, values, strict=True)})
            self._proposed.append(p)
        self._axes = axes
        return self._proposed

    def update(self, scores: np.ndarray, gains: np.ndarray) -> None:
        best = int(np.argmin(scores))
        if scores[best] <= self.best_score or self.level == 0:
            self.params = dict(self._proposed[best])
            if self.scale_gain:
                self.params["K"] *= float(gains[best])
            self.best_score = float(scores[best])
        self.history.append((dict(self._proposed[best]), float(scores[best])))
        for dim, axis in zip(self.dims, self._axes, strict=True):
            spec = dim.spec
            to = np.log if spec.log else (lambda x: x)
            steps = np.diff(to(axis)) if len(axis) > 1 else np.array([0.0])
            spacing = float(np.max(steps)) if len(steps) else 0.0
            self._spacing[spec.name] = max(spacing, 1e-9)
        self.level += 1


def run_searches(searches: Sequence[GridSearch],
                 evaluate: Callable[[list[Mapping[str, float]]], tuple[np.ndarray, np.ndarray]],
                 progress: Callable[[int, int], None] | None = None) -> None:
    """Advance all searches level by level, evaluating every proposal of a level in one batch."""
    total = max((s.levels for s in searches), default=0)
    step = 0
    while any(not s.done for s in searches):
        active = [s for s in searches if not s.done]
        proposals = [s.propose() for s in active]
        flat = [p for group in proposals for p in group]
        scores, gains = evaluate(flat)
        start = 0
        for search, group in zip(active, proposals, strict=True):
            stop = start + len(group)
            search.update(scores[start:stop], gains[start:stop])
            start = stop
        step += 1
        if progress:
            progress(step, total)


@dataclass
class LeastSquares:
    """One problem of :func:`batched_lm`: ``params`` (full mapping) with the ``free`` specs fitted."""

    params: dict[str, float]
    free: list[ParamSpec]
    cost: float = math.inf
    damping: float = 1e-2
    converged: bool = False

    def vector(self) -> np.ndarray:
        return np.array([_to(s, self.params[s.name]) for s in self.free])

    def with_vector(self, x: np.ndarray) -> dict[str, float]:
        p = dict(self.params)
        for s, v in zip(self.free, x, strict=True):
            p[s.name] = _back(s, float(np.clip(v, _to(s, s.lo), _to(s, s.hi))))
        return p


def _to(spec: ParamSpec, value: float) -> float:
    return math.log(value) if spec.log else value


def _back(spec: ParamSpec, value: float) -> float:
    return math.exp(value) if spec.log else value


def batched_lm(problems: Sequence[LeastSquares],
               residuals: Callable[[list[dict[str, float]]], np.ndarray],
               iterations: int = 12, tol: float = 1e-7,
               progress: Callable[[int, int], None] | None = None) -> None:
    """Levenberg-Marquardt on many problems at once; each iteration is two batch evaluations.

    ``residuals(param_sets)`` returns the weighted residuals (samples, len(param_sets)). The
    Jacobian is by forward differences, its columns simulated together with every problem's.
    Parameters stay inside their spec bounds (log-scaled specs are fitted in log).
    """
    active = [p for p in problems if p.free]
    if not active:
        return
    base = residuals([p.params for p in active])
    for j, p in enumerate(active):
        p.cost = float(base[:, j] @ base[:, j])
    for it in range(iterations):
        todo = [p for p in active if not p.converged]
        if not todo:
            break
        columns, index = [], []
        for p in todo:
            x = p.vector()
            steps = [1e-3 * max(abs(v), 0.05 * (_to(s, s.hi) - _to(s, s.lo))) for s, v in zip(p.free, x, strict=True)]
            start = len(columns)
            columns.append(p.params)
            for i, h in enumerate(steps):
                xi = x.copy()
                xi[i] += h
                columns.append(p.with_vector(xi))
            index.append((start, np.array(steps)))
        R = residuals(columns)
        trials = []
        for p, (start, steps) in zip(todo, index, strict=True):
            r = R[:, start]
            J = (R[:, start + 1:start + 1 + len(steps)] - r[:, np.newaxis]) / steps[np.newaxis, :]
            A = J.T @ J
            g = J.T @ r
            try:
                delta = np.linalg.solve(A + p.damping * np.diag(np.diag(A) + 1e-12), -g)
            except np.linalg.LinAlgError:
                delta = np.zeros(len(steps))
            trials.append(p.with_vector(p.vector() + delta))
        Rt = residuals(trials)
        for j, (p, trial) in enumerate(zip(todo, trials, strict=True)):
            cost = float(Rt[:, j] @ Rt[:, j])
            if cost < p.cost:
                gain = (p.cost - cost) / max(p.cost, 1e-300)
                p.params, p.cost = trial, cost
                p.damping = max(p.damping / 3.0, 1e-6)
                p.converged = gain < tol
            else:
                p.damping *= 4.0
                p.converged = p.damping > 1e4
        if progress:
            progress(it + 1, iterations)
