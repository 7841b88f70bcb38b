"""The ``mergelab`` console command.

Every module in :mod:`mergelab.ui.commands` is one subcommand: it defines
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
from mergelab.ui import commands
from mergelab.run.provenance import record_invocation


def command_names() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_"))


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``only``, just that subcommand's module is imported (faster start-up)."""
    parser = argparse.ArgumentParser(
        prog="mergelab",
        description="Human-aligned safe RL for highway on-ramp merging: "
        "environment, fuzzy cost limits, MPC, action shield, Lagrangian SACD.",
    )
    parser.add_argument("--version", action="version", version=f"mergelab {mergelab.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in command_names():
        if only is None or name == only:
            importlib.import_module(f"mergelab.ui.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    record_invocation(argv)
    first = argv[0] if argv else None
    parser = build_parser(first if first in command_names() else None)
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
