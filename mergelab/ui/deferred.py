"""Values for command-line parsers that are imported only when a parser needs them.

``mergelab --help`` builds every subcommand's parser, and the parsers name choices that live
beside torch or highway-env (the trainable methods, the hand-written agents). Importing those
modules would take seconds; :class:`DeferredChoices` and :func:`deferred_epilog`
import them only when a choice is checked or a subcommand's own help is shown.

Kept free of heavy imports, like :mod:`mergelab.training.provenance`.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable, Sequence
from typing import Any


class DeferredChoices(Sequence):
    """``module.attr`` (any iterable of names, or a callable returning one), read on first use.

    Parameters
    ----------
    module : str
        Module to import, e.g. ``"mergelab.training.trainer"``.
    attr : str
        Attribute of that module: an iterable of choices (a dict's keys count), or a function
        with no arguments that returns one.

    Examples
    --------
    >>> parser.add_argument("--algo", choices=DeferredChoices("mergelab.training.trainer", "METHODS"))
    """

    def __init__(self, module: str, attr: str) -> None:
        self._module, self._attr = module, attr
        self._items: list[Any] | None = None

    def _load(self) -> list[Any]:
        if self._items is None:
            value = getattr(importlib.import_module(self._module), self._attr)
            self._items = list(value() if callable(value) else value)
        return self._items

    def __getitem__(self, index):
        return self._load()[index]

    def __len__(self) -> int:
        return len(self._load())

    def __contains__(self, item: object) -> bool:
        return item in self._load()

    def __iter__(self):
        return iter(self._load())

    def __repr__(self) -> str:
        return f"DeferredChoices({self._module!r}, {self._attr!r})"


def deferred_epilog(make: Callable[[], str]) -> type[argparse.HelpFormatter]:
    """A help formatter class that writes ``make()`` as the parser's epilog, calling it only when
    that help is shown. Pass it as ``formatter_class`` and leave ``epilog`` unset."""

    class DeferredEpilogFormatter(argparse.HelpFormatter):
        _sections = False

        def start_section(self, heading) -> None:
            # a parser's full help has argument sections; its usage line (error messages) has none
            self._sections = True
            super().start_section(heading)

        def format_help(self) -> str:
            if self._sections:
                self.add_text(make())
            return super().format_help()

    return DeferredEpilogFormatter
