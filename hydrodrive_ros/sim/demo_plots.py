"""The demo's figure: per wheel, setpoint / true / measured speed (m/s) and mode / beta."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from hydrodrive_ros.control.switching import Mode
from hydrodrive_ros.sim.closed_loop import ClosedLoopResult
from hydrodrive_ros.sim.demo_record import NEUTRAL


def plot_demo(result: ClosedLoopResult, names: list[str], path: Path, title: str = "") -> Path:
    """One row per wheel: speeds on the left, mode (steps) and beta on the right. Writes a PNG."""
    n = len(names)
    fig, axes = plt.subplots(n, 2, figsize=(15, 2.6 * n + 0.8), sharex=True, squeeze=False,
                             gridspec_kw={"width_ratios": [2.2, 1]})
    for j, name in enumerate(names):
        left, right = axes[j]
        left.plot(result.t, result.r[:, j], "k--", lw=1.2, label="setpoint r")
        left.plot(result.t, result.v[:, j], lw=1.2, label="true speed v")
        left.plot(result.t, result.y[:, j], lw=0.8, alpha=0.7, label="measured |v| (encoder)")
        left.plot(result.t, result.speed[:, j], lw=0.8, alpha=0.8, label="estimate (signed)")
        left.set_ylabel(f"{name}\nspeed (m/s)")
        left.grid(alpha=0.3)
        right.step(result.t, result.mode[:, j], where="post", color="tab:purple", lw=1.0, label="mode")
        right.set_yticks([NEUTRAL, *(m.value for m in Mode)], ["neutral", *(m.name.lower() for m in Mode)],
                         fontsize=7)
        right.set_ylim(NEUTRAL - 0.3, max(m.value for m in Mode) + 0.3)
        beta_axis = right.twinx()
        beta_axis.plot(result.t, result.beta[:, j], color="tab:green", lw=0.8, label="beta")
        beta_axis.axhline(1.0, color="tab:green", ls=":", lw=0.8)
        beta_axis.set_ylabel("beta", color="tab:green")
        right.grid(alpha=0.3)
        if j == 0:
            left.legend(loc="upper right", fontsize=7, ncol=2)
            right.legend(loc="upper left", fontsize=7)
            beta_axis.legend(loc="upper right", fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
