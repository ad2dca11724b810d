"""The model-discrepancy workflow: find where model and data disagree and name the missing effect.

1. Simulate the model on the logged inputs; the later ``holdout`` (30 %) of the scored samples is
   never used for fitting, only for scoring (the simulation itself runs through the whole log).
2. Locate the disagreement (signatures.py): residual by regime, residual-input cross-correlation
   against lag, the time windows where it concentrates.
3. Fit every candidate effect (effects.EFFECTS) on the fitting part: its own parameters plus K
   and a, coarse-to-fine on a grid whose points are parallel columns of one batch simulation.
   The reference is the current structure with K and a refitted the same way, so a candidate
   is credited only for what its own parameter adds.
4. Score on the held-out part: chi2 = sum((y - y_hat) / sigma)^2 with sigma the eq. 3 noise
   (k_noise re-estimated from the reference's fitting residual, so chi2 / n = 1 is the noise
   floor), plus a BIC penalty ln(n_fit) per fitted parameter. The best candidate is accepted if
   its penalised score beats the reference's and its held-out chi2 improvement is at least
   ``margin`` times the noise floor (the held-out chi2 pure noise would leave, i.e. n_holdout).
   Repeat on the augmented model until nothing is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from hydrodrive_ros.data import effects, signatures
from hydrodrive_ros.data.fitting import (
    Dim,
    GridSearch,
    LeastSquares,
    batched_lm,
    noise_sigma,
    relative_noise,
    run_searches,
    scaled_sse,
)
from hydrodrive_ros.data.identification import WARMUP_S, nrmse_fit, scored_mask
from hydrodrive_ros.data.log_table import LogError, LogTable
from hydrodrive_ros.parameters import EncoderParams, WheelModel

A_SPEC = effects.ParamSpec("a", 0.3, 0.98, 0.0, "")
K_SPEC = effects.ParamSpec("K", 1e-3, 10.0, 0.0, "m/rev")


@dataclass(frozen=True)
class DiscrepancySettings:
    """holdout: later fraction of the scored samples held out; margin: smallest held-out chi2 gain
    of an accepted effect, as a fraction of the noise floor; candidates: effect names tried."""

    holdout: float = 0.3
    margin: float = 0.02
    candidates: tuple[str, ...] = tuple(effects.EFFECTS)
    levels: int = 3
    a_points: int = 3
    a_half_span: float = 0.06
    param_points: int = 9
    lm_iterations: int = 12
    max_rounds: int = 4
    y_min: float = 0.3
    warmup_s: float = WARMUP_S


@dataclass
class Split:
    fit: np.ndarray
    holdout: np.ndarray
    t_split: float


def split(table: LogTable, holdout: float, warmup_s: float = WARMUP_S) -> Split:
    """Fitting part = the earlier (1 - holdout) of the scored samples, held-out part = the rest."""
    scored = scored_mask(table, warmup_s)
    index = np.flatnonzero(scored)
    if len(index) < 100:
        raise LogError(f"{table.source}: too short to fit: {len(index)} usable samples")
    cut = index[int(round((1.0 - holdout) * len(index)))]
    rows = np.arange(len(table))
    return Split(scored & (rows < cut), scored & (rows >= cut), float(table.t[cut]))


@dataclass
class Evaluation:
    """One parameter set scored: held-out fit %, chi2 on both parts, penalised score."""

    params: dict[str, float]
    free: int
    chi2_fit: float
    chi2_holdout: float
    fit_percent: float
    score: float
    y_hat: np.ndarray = field(repr=False)
    v_hat: np.ndarray = field(repr=False)


@dataclass
class Candidate:
    name: str
    evaluation: Evaluation
    delta_chi2: float  # held-out chi2 gain over the round's reference (positive = better)
    delta_score: float  # penalised score gain over the reference
    accepted: bool = False
    reason: str = ""

    def parameters(self) -> dict[str, float]:
        keys = effects.EFFECTS[self.name].keys
        return {k: round(self.evaluation.params[k], 6) for k in keys}


@dataclass
class Round:
    number: int
    k_noise: float
    reference: Evaluation
    candidates: list[Candidate]
    accepted: str | None
    noise_floor: float = math.nan


@dataclass
class Diagnostics:
    regimes: list[dict]
    xcorr: dict[str, dict]
    windows: list[dict]


@dataclass
class DiscrepancyResult:
    table: LogTable
    split: Split
    settings: DiscrepancySettings
    model_in: WheelModel
    model_out: WheelModel
    baseline: Evaluation
    final: Evaluation
    rounds: list[Round]
    sigma: np.ndarray = field(repr=False)
    baseline_diagnostics: Diagnostics | None = None
    final_diagnostics: Diagnostics | None = None
    noise_floor_k: float = math.nan

    @property
    def accepted(self) -> list[Candidate]:
        return [c for r in self.rounds for c in r.candidates if c.accepted]

    @property
    def effect_names(self) -> list[str]:
        return [c.name for c in self.accepted]


class Workflow:
    """The data of one discrepancy run and the batch evaluation on it."""

    def __init__(self, table: LogTable, settings: DiscrepancySettings, encoder: EncoderParams) -> None:
        self.table = table
        self.settings = settings
        self.dt = table.sample_time
        self.quantum = encoder.pulse_length / self.dt
        self.split = split(table, settings.holdout, settings.warmup_s)
        self.scored = self.split.fit | self.split.holdout
        self.n_fit = int(self.split.fit.sum())
        self.n_holdout = int(self.split.holdout.sum())

    def predict(self, param_sets: Sequence[dict[str, float]]) -> effects.Prediction:
        t = self.table
        return effects.simulate_parts(t.u, t.omega, t.parts, effects.columns(param_sets), self.dt)

    def sigma_for(self, y_model: np.ndarray, k_noise: float) -> np.ndarray:
        return noise_sigma(y_model, self.table.y, k_noise, self.quantum)

    def k_noise_of(self, y_model: np.ndarray, fallback: float) -> float:
        fit = self.split.fit
        k, _, _ = relative_noise(self.table.y[fit], y_model[fit], self.quantum, self.settings.y_min)
        return k if math.isfinite(k) and k > 0 else fallback

    def evaluate(self, param_sets: Sequence[dict[str, float]], free: Sequence[int], sigma: np.ndarray
                 ) -> list[Evaluation]:
        pred = self.predict(param_sets)
        y = self.table.y
        w = 1.0 / sigma**2
        out = []
        for j, params in enumerate(param_sets):
            r = y - pred.y[:, j]
            chi_fit = float(np.sum(w[self.split.fit] * r[self.split.fit] ** 2))
            chi_ho = float(np.sum(w[self.split.holdout] * r[self.split.holdout] ** 2))
            fit = nrmse_fit(y[self.split.holdout], pred.y[self.split.holdout, j])
            score = chi_ho + free[j] * math.log(max(self.n_fit, 2))
            out.append(Evaluation(dict(params), int(free[j]), chi_fit, chi_ho, fit, score,
                                  pred.y[:, j].copy(), pred.v[:, j].copy()))
        return out

    def noise_floor(self, y_model: np.ndarray, k_noise: float, sigma: np.ndarray) -> float:
        """Held-out chi2 that pure measurement noise would leave (eq. 3 + quantisation, no floor)."""
        ho = self.split.holdout
        pure = noise_sigma(y_model[ho], self.table.y[ho], k_noise, self.quantum, y_floor=0.0)
        return float(np.sum((pure / sigma[ho]) ** 2))

    def diagnostics(self, y_hat: np.ndarray, sigma: np.ndarray) -> Diagnostics:
        t = self.table
        r = t.y - y_hat
        masks = signatures.regimes(t.u, t.engine_rpm, self.dt)
        xcorr = {name: signatures.cross_correlation(r, x, self.scored)
                 for name, x in signatures.input_signals(t.u, t.omega).items()}
        return Diagnostics(signatures.by_regime(r, sigma, masks, self.scored), xcorr,
                           signatures.windows(t.t, r, sigma, self.scored, self.dt))


def _search_for(params: dict[str, float], name: str | None, s: DiscrepancySettings) -> GridSearch:
    dims = [Dim(A_SPEC, s.a_points, s.a_half_span)]
    if name is not None:
        for spec in effects.EFFECTS[name].params:
            points = int(round((spec.hi - spec.lo) / spec.step)) + 1 if spec.step else s.param_points
            dims.append(Dim(spec, points))
    return GridSearch(dict(params), dims, levels=s.levels)


def run_discrepancy(table: LogTable, model: WheelModel, *, settings: DiscrepancySettings | None = None,
                    encoder: EncoderParams | None = None,
                    progress: Callable[[str], None] | None = None,
                    step: Callable[[int, int], None] | None = None) -> DiscrepancyResult:
    """The whole workflow on one log and a starting model."""
    s = settings or DiscrepancySettings()
    say = progress or (lambda _m: None)
    wf = Workflow(table, s, encoder or EncoderParams())
    params = effects.model_params(model)
    say(f"discrepancy: baseline model on {table.describe()}; held out from t={wf.split.t_split:.1f} s")
    base_pred = wf.predict([params]).y[:, 0]
    k0 = wf.k_noise_of(base_pred, model.wheel.k_noise)
    sigma0 = wf.sigma_for(base_pred, k0)
    baseline = wf.evaluate([params], [2], sigma0)[0]
    rounds: list[Round] = []
    remaining = list(s.candidates)
    accepted_names: list[str] = []
    current = dict(params)
    for number in range(1, s.max_rounds + 1):
        if not remaining:
            break
        y_cur = wf.predict([current]).y[:, 0]
        k = wf.k_noise_of(y_cur, model.wheel.k_noise)
        sigma = wf.sigma_for(y_cur, k)
        weight = np.where(wf.split.fit, 1.0 / sigma**2, 0.0)
        say(f"discrepancy: round {number}: fitting the reference and {len(remaining)} candidates "
            f"({', '.join(remaining)})")
        searches = [_search_for(current, None, s)] + [_search_for(current, name, s) for name in remaining]

        def score_columns(props, weight=weight):
            return scaled_sse(table.y, wf.predict(props).y, weight)

        run_searches(searches, score_columns, step)
        # then all continuous parameters jointly: K, a, the accepted effects' and the candidate's own
        kept = [sp for name in accepted_names for sp in effects.EFFECTS[name].params if not sp.step]
        problems = [LeastSquares(g.params, [K_SPEC, A_SPEC, *kept, *(
            [sp for sp in effects.EFFECTS[name].params if not sp.step] if name else [])])
            for g, name in zip(searches, [None, *remaining], strict=True)]
        sqrt_w = np.sqrt(weight[wf.split.fit])

        def weighted_residuals(props, sqrt_w=sqrt_w):
            y_hat = wf.predict(props).y[wf.split.fit]
            return sqrt_w[:, np.newaxis] * (table.y[wf.split.fit][:, np.newaxis] - y_hat)

        batched_lm(problems, weighted_residuals, s.lm_iterations, progress=step)
        n_kept = sum(len(effects.EFFECTS[n].params) for n in accepted_names)
        free = [2 + n_kept] + [2 + n_kept + len(effects.EFFECTS[n].params) for n in remaining]
        evals = wf.evaluate([p.params for p in problems], free, sigma)
        reference, cands = evals[0], evals[1:]
        candidates = [Candidate(name, ev, reference.chi2_holdout - ev.chi2_holdout, reference.score - ev.score)
                      for name, ev in zip(remaining, cands, strict=True)]
        floor = wf.noise_floor(y_cur, k, sigma)
        need = s.margin * floor
        best = max(candidates, key=lambda c: c.delta_score)
        for c in candidates:
            if c.delta_score <= 0:
                c.reason = "penalised held-out score not better than the reference"
            elif c.delta_chi2 < need:
                c.reason = (f"held-out chi2 gain {c.delta_chi2:.1f} below the margin "
                            f"{need:.1f} ({s.margin:.0%} of the noise floor)")
            elif c is not best:
                c.reason = f"beaten by {best.name} this round"
        accepted = None
        if best.delta_score > 0 and best.delta_chi2 >= need:
            best.accepted, best.reason = True, "best penalised held-out score, above the noise-floor margin"
            accepted = best.name
            current = dict(best.evaluation.params)
            remaining.remove(best.name)
            accepted_names.append(best.name)
            say(f"discrepancy: round {number}: accepted {best.name} {best.parameters()}, "
                f"held-out fit {best.evaluation.fit_percent:.1f} %")
        else:
            say(f"discrepancy: round {number}: no candidate beats the noise floor by the margin")
        rounds.append(Round(number, k, reference, candidates, accepted, floor))
        if accepted is None:
            break
    model_out = effects.to_model({**current, "k_noise": model.wheel.k_noise}) if any(
        r.accepted for r in rounds) else model
    final_params = effects.model_params(model_out)
    final = wf.evaluate([final_params], [2 + sum(len(effects.EFFECTS[n].params) for n in accepted_names)],
                        sigma0)[0]
    k_final = wf.k_noise_of(final.y_hat, model.wheel.k_noise)
    if model_out is not model:
        model_out = effects.to_model({**effects.model_params(model_out), "k_noise": round(k_final, 4)})
    # both signatures against the noise level of the final model: the best estimate there is
    baseline_diag = wf.diagnostics(baseline.y_hat, wf.sigma_for(baseline.y_hat, k_final))
    final_diag = wf.diagnostics(final.y_hat, wf.sigma_for(final.y_hat, k_final))
    return DiscrepancyResult(table, wf.split, s, model, model_out, baseline, final, rounds, sigma0,
                             baseline_diag, final_diag, k0)


def settings_dict(s: DiscrepancySettings) -> dict:
    return asdict(s)
