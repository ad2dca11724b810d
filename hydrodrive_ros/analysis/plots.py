"""PNG figures of the analysis (matplotlib, Agg backend): Fig. 4, margin search, Fig. 7, Fig. 6."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hydrodrive_ros.analysis.bode import BodeResult
from hydrodrive_ros.analysis.comparison import PROFILES, Comparison
from hydrodrive_ros.analysis.describing_function import DEFAULT_DT, DescribingFunction, sensor_path
from hydrodrive_ros.analysis.margin import MarginResult

VARIANT_LABELS = {"stiff": "stiff only", "soft": "soft only", "three_mode": "three-mode", "gap_aware": "gap-aware"}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def describing_function_png(df: DescribingFunction, path: Path, example_amplitude: float = 1.0,
                            example_omega: float = 2.0) -> Path:
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    t = np.arange(int(2 * 2 * np.pi / example_omega / DEFAULT_DT) + 1) * DEFAULT_DT
    v = example_amplitude * np.sin(example_omega * t)
    signed, unsigned = sensor_path(v[:, np.newaxis], DEFAULT_DT, df.backlash_m)
    left.plot(t, v, label="input: true speed v")
    left.plot(t, unsigned[:, 0], label="output: |d/dt play(∫v)|")
    left.plot(t, signed[:, 0], "--", label="output x sgn(v)")
    left.set(xlabel="t (s)", ylabel="m/s",
             title=f"sensor nonlinearity, A = {example_amplitude:g} m/s, ω = {example_omega:g} rad/s, "
                   f"gap {df.backlash_m:g} m")
    left.legend(fontsize=8)
    for i, omega in enumerate(df.omega_rad_s):
        right.semilogx(df.amplitude_m_s, df.gain[i], marker=".", label=f"ω = {omega:g} rad/s")
    right.set(xlabel="amplitude of v (m/s)", ylabel="first-harmonic gain |N|",
              title="amplitude response at several frequencies")
    right.grid(True, which="both", alpha=0.3)
    right.legend(fontsize=8)
    return _save(fig, path)


def margin_png(m: MarginResult, path: Path) -> Path:
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for j, level in enumerate(m.levels_m_s):
        left.plot(m.factors, m.amplitude_m_s[:, j], marker=".", label=f"hold r = {level:g} m/s")
    if m.margin_gain is not None:
        left.axvline(m.margin_gain, color="k", ls="--", label=f"margin G = {m.margin_gain:g}")
    left.set(xlabel="gain factor G on eq. 6 (k_i = G x 0.16)", ylabel="oscillation amplitude of v (m/s)",
             title="margin search: sustained oscillation 60-90 s after the kick")
    left.legend(fontsize=8)
    if m.example:
        ex = m.example
        right.plot(ex["t"], ex["r"], label="r")
        right.plot(ex["t"], ex["v"], label="true speed v")
        right.set(title=f"at G = {ex['factor']:g}: limit cycle {m.limit_cycle_rad_s:.2f} rad/s")
        right.legend(fontsize=8)
    right.set(xlabel="t (s)", ylabel="m/s")
    return _save(fig, path)


def bode_png(b: BodeResult, path: Path) -> Path:
    fig = plt.figure(figsize=(13, 9))
    grid = fig.add_gridspec(3, 2, width_ratios=[1.3, 1])
    axes = [fig.add_subplot(grid[0, 0])]
    axes += [fig.add_subplot(grid[i, 0], sharex=axes[0]) for i in (1, 2)]
    ex = b.example
    for i, omega in enumerate(ex["omega_rad_s"]):
        ax = fig.add_subplot(grid[i, 1])
        last = ex["t"] > ex["t"][-1] - 20.0
        ax.plot(ex["t"][last], ex["r"][last, i], color="k", lw=1, label="r")
        ax.plot(ex["t"][last], ex["v"][last, i], label="true speed v")
        ax.set(title=f"ω = {omega:.2f} rad/s (last 20 s)", ylabel="m/s")
        if i == 0:
            ax.legend(fontsize=8)
    ax.set_xlabel("t (s)")
    axes[0].semilogx(b.omega_rad_s, b.gain_db, marker=".", label="y = true speed v")
    axes[0].semilogx(b.omega_rad_s, b.measured_gain_db, marker=".", alpha=0.6, label="y = signed measurement")
    axes[0].set(ylabel="gain (dB)", title=f"closed loop r -> y, three-mode, sinusoids of {b.amplitude_m_s:g} m/s")
    axes[0].legend(fontsize=8)
    axes[1].semilogx(b.omega_rad_s, b.phase_deg, marker=".")
    axes[1].semilogx(b.omega_rad_s, b.measured_phase_deg, marker=".", alpha=0.6)
    axes[1].set(ylabel="phase (deg)")
    axes[2].semilogx(b.omega_rad_s, b.residual_ratio, marker=".", color="C3")
    axes[2].set(xlabel="ω (rad/s)", ylabel="residual / fundamental (rms)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)


def comparison_png(c: Comparison, path: Path) -> Path:
    rows = len(c.results)
    fig, axes = plt.subplots(rows, 2, figsize=(12, 8 * rows / 3), sharex="col", squeeze=False)
    figures = c.figures()
    for i, (variant, res) in enumerate(c.results.items()):
        for j, name in enumerate(PROFILES):
            n = c.profile_lengths[name]
            ax = axes[i, j]
            ax.plot(res.t[:n], res.r[:n, j], label="r", color="k", lw=1)
            ax.plot(res.t[:n], res.v[:n, j], label="true speed v", lw=2)
            ax.plot(res.t[:n], res.speed[:n, j], label="signed measurement", lw=0.8, alpha=0.7)
            p = figures[variant]["profiles"][name]
            ax.set_title(f"{VARIANT_LABELS[variant]}, {name}: IAE {p['iae_m']:.2f} m, "
                         f"{p['sign_changes']} sign changes", fontsize=9)
            ax.set_ylabel("m/s")
            if i == 0 and j == 0:
                ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return _save(fig, path)
