"""Fig. 6: the closed loop on the paper's ramp and step setpoints, three controller variants
(and any further ones asked for, e.g. gap_aware, beside them).

Each variant (stiff only, soft only, three-mode) runs on ``profiles.load('paper_ramp')`` and
``profiles.load('paper_steps')`` (both as columns of one batch run per variant) with the
full plant and noise at the paper's test engine speed. Figures of merit from ``metrics``:
IAE of the true speed (m), command sign changes, and the limit-cycle flag (``metrics.
limit_cycle`` with its default rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import ControlParams, EncoderParams, GapAwareParams, WheelParams
from hydrodrive_ros.sim import metrics, profiles
from hydrodrive_ros.sim.closed_loop import ClosedLoopResult, simulate_closed_loop

PROFILES = ("paper_ramp", "paper_steps")
VARIANTS_COMPARED = ("stiff", "soft", "three_mode")


@dataclass
class Comparison:
    results: dict[str, ClosedLoopResult]  # per variant; columns: PROFILES
    profile_lengths: dict[str, int]  # samples of each profile (the shorter is padded with its last value)

    def figures(self) -> dict[str, dict]:
        """Per variant: totals over both profiles and a per-profile breakdown."""
        out = {}
        for variant, res in self.results.items():
            per = {}
            for j, name in enumerate(PROFILES):
                n = self.profile_lengths[name]
                r, v, u = res.r[:n, j], res.v[:n, j], res.u[:n, j]
                per[name] = {
                    "iae_m": round(float(metrics.iae(r, v, res.dt)), 4),
                    "sign_changes": int(metrics.sign_changes(u)[0]),
                    "limit_cycle": bool(metrics.limit_cycle(r, v, res.dt)[0]),
                }
            out[variant] = {
                "iae_m": round(sum(p["iae_m"] for p in per.values()), 4),
                "sign_changes": sum(p["sign_changes"] for p in per.values()),
                "limit_cycle": any(p["limit_cycle"] for p in per.values()),
                "profiles": per,
            }
        return out


def compare(
    wheel: WheelParams,
    control: ControlParams,
    *,
    engine_rpm: float = 745.0,
    dt: float = 0.1,
    encoder: EncoderParams | None = None,
    seed: int = 3,
    variants: tuple[str, ...] = VARIANTS_COMPARED,
    gap_aware: GapAwareParams | None = None,
) -> Comparison:
    series = [profiles.load(name, dt) for name in PROFILES]
    steps = max(len(s) for s in series)
    r = np.column_stack([np.pad(s, (0, steps - len(s)), mode="edge") for s in series])
    results = {
        variant: simulate_closed_loop(r, engine_rpm / 60.0, [wheel] * len(PROFILES), control, dt=dt,
                                      variant=variant, encoder=encoder, noise=True, seed=seed, gap_aware=gap_aware)
        for variant in variants
    }
    return Comparison(results, {name: len(s) for name, s in zip(PROFILES, series, strict=True)})
