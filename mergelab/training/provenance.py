"""Which ``mergelab`` command is running: recorded by :func:`mergelab.ui.cli.main`, written into result files.

Kept free of heavy imports, because the command line records it before anything else runs.
"""

from __future__ import annotations

import shlex
import sys

_INVOCATION: list[str] | None = None


def record_invocation(argv: list[str]) -> None:
    """Remember the arguments of the ``mergelab`` command being run (called by :func:`mergelab.ui.cli.main`)."""
    global _INVOCATION
    _INVOCATION = list(argv)


def invocation() -> str:
    """The ``mergelab ...`` command being run, as typed, for the provenance in result files; the
    interpreter's command line when mergelab was not started through the command line."""
    if _INVOCATION is not None:
        return shlex.join(["mergelab", *_INVOCATION])
    return shlex.join(sys.argv)
