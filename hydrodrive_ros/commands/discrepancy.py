"""``./run discrepancy LOG --model MODEL.yaml --report DIR``: find and name the effect a model is missing."""

from __future__ import annotations

import argparse
from pathlib import Path

from hydrodrive_ros.data import effects
from hydrodrive_ros.data.discrepancy import DiscrepancySettings, run_discrepancy
from hydrodrive_ros.data.logs import load_log
from hydrodrive_ros.data.progress import Progress
from hydrodrive_ros.data.report import write_discrepancy
from hydrodrive_ros.errors import UserError
from hydrodrive_ros.parameters import DEFAULT_CONFIG, load_system, read_yaml

HELP = "compare a model with a log, name the missing effects, refit and report (report.json, model.yaml, plots)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, help="log: .csv, candump .log or a rosbag2 directory")
    parser.add_argument("--model", type=Path, required=True, help="model file (YAML: K, a, backlash, delay, k_noise, "
                        "effect keys), e.g. from ./run identify")
    parser.add_argument("--report", type=Path, required=True, help="output directory")
    parser.add_argument("--wheel", default="wheel_1", help="wheel of a candump / rosbag log (default: %(default)s)")
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="parameter YAML (encoder, wheel names)")
    parser.add_argument("--holdout", type=float, default=DiscrepancySettings.holdout,
                        help="later fraction of the log held out for scoring (default: %(default)s)")
    parser.add_argument("--margin", type=float, default=DiscrepancySettings.margin,
                        help="held-out chi2 gain an effect needs, fraction of the noise floor (default: %(default)s)")
    parser.add_argument("--candidates", default=",".join(effects.EFFECTS),
                        help="comma-separated candidate effects (default: all: %(default)s)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def load_model(path: Path) -> effects.WheelModel:
    data = read_yaml(path)
    if isinstance(data, dict) and "/**" in data:
        raise UserError(f"{path}: this is a ROS parameter file; give one wheel's model file (./run identify --out)")
    return effects.model_from_file_mapping(data, str(path))


def run(args: argparse.Namespace) -> int:
    if not 0.05 <= args.holdout <= 0.5:
        raise UserError(f"--holdout {args.holdout}: must be within [0.05, 0.5]")
    if args.margin < 0:
        raise UserError(f"--margin {args.margin}: must be >= 0")
    names = effects.check_effect_names([n.strip() for n in args.candidates.split(",") if n.strip()], "--candidates")
    progress = Progress(enabled=not args.quiet)
    system = load_system(args.config)
    model = load_model(args.model)
    progress(f"discrepancy: reading {args.log}")
    table = load_log(args.log, wheel=args.wheel, wheel_names=system.wheel_names, encoder=system.encoder)
    for note in table.notes:
        progress(f"discrepancy: note: {note}")
    settings = DiscrepancySettings(holdout=args.holdout, margin=args.margin, candidates=tuple(names))
    result = run_discrepancy(table, model, settings=settings, encoder=system.encoder, progress=progress,
                             step=progress.step)
    progress("discrepancy: writing the report")
    paths = write_discrepancy(result, args.report)
    if not args.no_plots:
        from hydrodrive_ros.data.plots import plot_discrepancy

        progress("discrepancy: plotting")
        paths.update(plot_discrepancy(result, args.report))
    progress(f"discrepancy: done in {progress.elapsed():.1f} s")
    if result.accepted:
        for c in result.accepted:
            print(f"missing effect: {c.name} {c.parameters()}")
    else:
        print("no missing effect: the model is at the noise floor of this log")
    print(f"held-out fit: baseline {result.baseline.fit_percent:.2f} % -> final {result.final.fit_percent:.2f} %")
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0
