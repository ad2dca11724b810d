"""Run the benchmarks, print one table per benchmark and write all results as JSON.

Each module ``bench/bench_<name>.py`` provides ``TITLE`` (str) and ``run(args) -> list[dict]``
(one dict per table row; keys are the columns). They are discovered, not listed here.
``--quick`` asks every benchmark for a smaller, faster run (used by the tests).
"""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import platform
import sys
import time
from pathlib import Path

import bench


def discover() -> dict[str, object]:
    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__) if m.name.startswith("bench_"))
    return {name.removeprefix("bench_"): importlib.import_module(f"bench.{name}") for name in names}


def format_table(rows: list[dict]) -> str:
    if not rows:
        return "(no rows)"
    columns = list(rows[0])
    cells = [[_cell(row.get(c)) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    line = lambda values: "  ".join(v.rjust(w) for v, w in zip(values, widths, strict=False))  # noqa: E731
    return "\n".join([line(columns), line(["-" * w for w in widths]), *map(line, cells)])


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def main(argv: list[str] | None = None) -> int:
    modules = discover()
    parser = argparse.ArgumentParser(prog="./run bench", description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", choices=sorted(modules), help="run only these")
    parser.add_argument("--json", type=Path, default=Path("bench/results.json"), help="output (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="small sizes, for smoke tests")
    args = parser.parse_args(argv)
    report = {"machine": {"python": sys.version.split()[0], "platform": platform.platform(),
                          "processor": platform.processor()},
              "quick": args.quick, "benchmarks": {}}
    for name in args.only or sorted(modules):
        module = modules[name]
        print(f"\n== {module.TITLE} ==", flush=True)
        start = time.perf_counter()
        rows = module.run(args)
        print(format_table(rows))
        report["benchmarks"][name] = {"title": module.TITLE, "rows": rows,
                                      "wall_s": round(time.perf_counter() - start, 2)}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    if args.only and args.json.exists():  # keep the other benchmarks' entries (the file is shared)
        previous = json.loads(args.json.read_text())
        report["benchmarks"] = {**previous.get("benchmarks", {}), **report["benchmarks"]}
    args.json.write_text(json.dumps(report, indent=2))
    print(f"\nresults written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
