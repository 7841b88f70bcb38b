"""The ``mergelab`` console command.

Every module in :mod:`mergelab.ui.commands` is one subcommand: it defines
``register(subparsers)``, which adds its parser and sets ``func`` to the
function that runs it. Other installed packages add subcommands through the
entry-point group ``mergelab.commands`` (each entry names such a module; the
study package registers ``sweep``, ``table``, ``plot``, ``dial`` and
``collect`` there). New subcommands are new files; this module does not
change.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from importlib.metadata import entry_points

import mergelab
from mergelab.ui import commands
from mergelab.training.provenance import record_invocation


ENTRY_POINT_GROUP = "mergelab.commands"
"""Entry-point group through which other packages add ``mergelab`` subcommands (name -> module)."""


def command_modules() -> dict[str, str]:
    """Subcommand name -> the module that registers it: this package's, then the entry points'."""
    found = {m.name: f"mergelab.ui.commands.{m.name}"
             for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_")}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep.value)
    return dict(sorted(found.items()))


def command_names() -> list[str]:
    return list(command_modules())


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (exit code 2), naming the argument."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``only``, just that subcommand's module is imported (faster start-up)."""
    parser = Parser(
        prog="mergelab",
        description="Human-aligned safe RL for highway on-ramp merging: "
        "environment, fuzzy cost limits, MPC, action shield, Lagrangian SACD.",
    )
    parser.add_argument("--version", action="version", version=f"mergelab {mergelab.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in command_modules().items():
        if only is None or name == only:
            importlib.import_module(module).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``mergelab ARGV``; returns the exit code.

    Exit codes: 0 done; 2 bad input (argument, file or configuration), with one line on stderr
    naming what was wrong; 130 interrupted (Ctrl-C), with one line. Parse errors and ``--help``
    leave through ``SystemExit`` (codes 2 and 0), as argparse does.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    record_invocation(argv)
    first = argv[0] if argv else None
    name = f"mergelab {first}" if first in command_names() else "mergelab"
    try:
        parser = build_parser(first if first in command_names() else None)
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        result = args.func(args)
    except KeyboardInterrupt:
        print(f"\n{name}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:  # bad input: FileNotFoundError, IsADirectoryError, ... are OSErrors
        print(f"{name}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    return int(result or 0)


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (OS errors with the path they name)."""
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.strerror}: {exc.filename!r}" if exc.filename is not None else exc.strerror
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
