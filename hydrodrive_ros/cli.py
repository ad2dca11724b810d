"""``hydrodrive``: the package's command-line tool (``./run <subcommand>`` forwards here).

Each subcommand is a module in ``hydrodrive_ros.commands`` with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``; they are discovered, not listed here.
Errors the user can fix (bad file, bad parameter) print one line and exit 2, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from hydrodrive_ros import commands
from hydrodrive_ros.parameters import ParameterError


class UserError(Exception):
    """A problem with the user's input, reported as one line without a traceback."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hydrodrive", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        command = sub.add_parser(info.name.replace("_", "-"), help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(handler=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (UserError, ParameterError) as exc:
        print(f"hydrodrive {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hydrodrive {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # Run the imported module's main: under ``python -m`` this file is ``__main__``, and its UserError
    # would be a different class from the ``hydrodrive_ros.cli.UserError`` the subcommands raise.
    from hydrodrive_ros.cli import main as _main

    sys.exit(_main())
