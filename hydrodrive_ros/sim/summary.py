"""Per-wheel figures of a closed-loop result and their text table (shared by commands and the demo)."""

from __future__ import annotations

from hydrodrive_ros.sim import metrics


def summarize(result, names: list[str]) -> dict[str, dict[str, float | int | bool]]:
    """Per-wheel figures of a ClosedLoopResult: IAE (m), sign changes, mode switches, limit cycle,
    worst step overshoot (%, ``metrics.step_overshoot``)."""
    iae = metrics.iae(result.r, result.v, result.dt)
    changes = metrics.sign_changes(result.u)
    switches = metrics.mode_switches(result.mode)
    cycles = metrics.limit_cycle(result.r, result.v, result.dt)
    overshoot = metrics.step_overshoot(result.r, result.v)
    return {
        name: {"iae_m": round(float(iae[i]), 4), "sign_changes": int(changes[i]),
               "mode_switches": int(switches[i]), "limit_cycle": bool(cycles[i]),
               "overshoot_percent": round(100.0 * float(overshoot[i]), 1)}
        for i, name in enumerate(names)
    }


def format_table(rows: dict[str, dict]) -> str:
    """The per-wheel figures of ``summarize`` as a fixed-width text table."""
    lines = [f"{'wheel':<10} {'IAE m':>8} {'sign chg':>9} {'mode sw':>8} {'limit cycle':>12} {'overshoot %':>12}"]
    for name, row in rows.items():
        lines.append(f"{name:<10} {row['iae_m']:>8.3f} {row['sign_changes']:>9d} "
                     f"{row['mode_switches']:>8d} {'yes' if row['limit_cycle'] else 'no':>12} "
                     f"{row['overshoot_percent']:>12.1f}")
    return "\n".join(lines)
