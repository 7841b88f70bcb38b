"""The ``mergelab`` console command.

Every module in :mod:`mergelab.commands` is one subcommand: it defines
``register(subparsers)``, which adds its parser and sets ``func`` to the
function that runs it. New subcommands are new files; this module does not
change.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import mergelab
from mergelab import commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mergelab",
        description="Human-aligned safe RL for highway on-ramp merging: "
        "environment, fuzzy cost limits, MPC, action shield, Lagrangian SACD.",
    )
    parser.add_argument("--version", action="version", version=f"mergelab {mergelab.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"mergelab.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except (ValueError, FileNotFoundError) as exc:
        print(f"mergelab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
