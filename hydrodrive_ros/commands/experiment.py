"""``./run experiment --out FILE``: the paper's open-loop excitation as a command file (t, u, engine_rpm).

With ``--simulate LOG.csv`` the excitation is also run on the simulated plant (core pulse-level
plant, optionally with hidden effects) and the resulting log written, e.g. to try the workflows.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hydrodrive_ros.commands.demo import parse_plant_params
from hydrodrive_ros.data.experiment import ExperimentSettings, excitation, excitation_for, write_experiment
from hydrodrive_ros.errors import UserError
from hydrodrive_ros.parameters import DEFAULT_CONFIG, PlantEffects, load_system

HELP = "write the paper's open-loop identification excitation (triangles, steps, several engine speeds) as CSV"


def _floats(text: str, name: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UserError(f"{name} {text!r}: expected comma-separated numbers") from None
    if not values:
        raise UserError(f"{name} {text!r}: expected at least one number")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = ExperimentSettings()
    parser.add_argument("--out", type=Path, required=True, help="experiment file to write (CSV t,u,engine_rpm)")
    parser.add_argument("--rpm", default=",".join(f"{r:g}" for r in d.rpm),
                        help="engine speeds of the blocks, rpm (default: %(default)s)")
    parser.add_argument("--amplitude", type=float, default=d.amplitude, help="largest |u| (default: %(default)s)")
    parser.add_argument("--slope", type=float, default=d.slope, help="triangle slope, 1/s (default: %(default)s)")
    parser.add_argument("--hold", type=float, default=d.hold, help="s per step level (default: %(default)s)")
    parser.add_argument("--duration", type=float, help="repeat the blocks (cycling the rpm list) to this many s")
    parser.add_argument("--simulate", type=Path, metavar="LOG.csv",
                        help="also simulate the excitation on the plant and write that log")
    parser.add_argument("--wheel", default="wheel_1", help="wheel of --config to simulate (default: %(default)s)")
    parser.add_argument("--effect", action="append", default=[], metavar="NAME=VALUE",
                        help="hidden plant effect for --simulate, e.g. deadzone=0.08 (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed for --simulate")
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="parameter YAML (default: %(default)s)")


def run(args: argparse.Namespace) -> int:
    rpm = _floats(args.rpm, "--rpm")
    if not 0.0 < args.amplitude <= 1.0:
        raise UserError(f"--amplitude {args.amplitude}: must be within (0, 1]")
    if args.slope <= 0 or args.hold <= 0 or any(r <= 0 for r in rpm):
        raise UserError("--slope, --hold and --rpm must be positive")
    settings = ExperimentSettings(rpm=rpm, amplitude=args.amplitude, slope=args.slope, hold=args.hold)
    t, u, engine = excitation_for(args.duration, settings) if args.duration else excitation(settings)
    write_experiment(args.out, t, u, engine)
    print(f"wrote {args.out}: {len(t)} rows of 0.1 s ({t[-1] + 0.1:.0f} s), engine speeds "
          f"{', '.join(f'{r:g}' for r in rpm)} rpm")
    if args.simulate:
        from hydrodrive_ros.data.csv_log import write_log
        from hydrodrive_ros.data.synthetic import open_loop_table

        system = load_system(args.config)
        if args.wheel not in system.wheels:
            raise UserError(f"--wheel {args.wheel!r}: not one of {', '.join(system.wheel_names)}")
        fx = PlantEffects.from_mapping(parse_plant_params(args.effect), "--effect")
        table, v = open_loop_table(t, u, engine, system.wheels[args.wheel], effects=fx, seed=args.seed)
        write_log(args.simulate, table.t, table.u, table.engine_rpm, table.y, v)
        hidden = ", ".join(args.effect) or "none"
        print(f"wrote {args.simulate}: simulated {args.wheel} with hidden effects: {hidden}")
    return 0
