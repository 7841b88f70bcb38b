"""Checks of command-line values, shared by the subcommands.

Every subcommand checks all of its arguments (type, range, finiteness, paths)
before it starts any work or writes anything. A failed check raises
``ValueError`` with one line that names the argument, its value and what was
expected; :func:`mergelab.ui.cli.main` prints it on stderr and exits with code 2. Counts and numbers
are checked by :func:`mergelab.core.checks.check_integer` and :func:`~mergelab.core.checks.check_number`
(:func:`integer` and :func:`number` name the flag).

The upper bounds are sanity limits, far above any useful value (the paper
evaluates 400 episodes), so that a typo such as ``--episodes 10000000000`` is
refused at once instead of running for years or overflowing.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

from mergelab.core.checks import check_integer, check_number
from mergelab.sim.density import DENSITY_NAMES
from mergelab.training.seeds import SEED_BOUND
from mergelab.training.run_files import LOG_FILE, eval_file_name

MAX_EPISODES = 100_000
"""Most evaluation episodes per run and density."""
MAX_SEED = SEED_BOUND - 1
"""Largest seed (and seed base)."""
MAX_COUNT = 10_000_000
"""Most decisions, problems, rounds or updates of a benchmark."""
MAX_JOBS = 1024
"""Most processes at once."""
DENSITY_HELP = f"{', '.join(DENSITY_NAMES)} or a number in [0.5, 1]"
"""What a density argument may be (the presets of :mod:`mergelab.sim.density`, or a rho)."""


def _bad(flag: str, value, expected: str) -> ValueError:
    return ValueError(f"{flag} {value!r}: expected {expected}")


def integer(flag: str, value, lo: int, hi: int) -> int:
    """``value`` as an int in ``lo..hi`` (booleans are not integers here), or ``--flag value: expected an
    integer in lo..hi``."""
    return check_integer(flag, value, lo, hi)


def number(flag: str, value, lo: float, hi: float, open_lo: bool = False, open_hi: bool = False) -> float:
    """``value`` as a finite float in the interval (brackets as given by ``open_lo`` / ``open_hi``)."""
    return check_number(flag, value, lo, hi, open_low=open_lo, open_high=open_hi)


def optional(check, flag: str, value, *args, **kwargs):
    """``check(flag, value, ...)`` unless ``value`` is None (the argument was not given)."""
    return None if value is None else check(flag, value, *args, **kwargs)


def seed(flag: str, value) -> int:
    return integer(flag, value, 0, MAX_SEED)


def risk(flag: str, value) -> float:
    """A risk preference in percent."""
    return number(flag, value, 0.0, 100.0)


def density(flag: str, text) -> str | float:
    """A density preset name, or a number rho in [0.5, 1] (returned as a float)."""
    from mergelab.sim.density import parse_density  # numpy only: no simulator start-up

    try:
        return parse_density(text)
    except ValueError:
        raise _bad(flag, text, DENSITY_HELP) from None


def names(flag: str, text: str, allowed: Sequence[str]) -> list[str]:
    """A comma-separated list of distinct names from ``allowed``."""
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    what = f"a comma-separated list of distinct names from {list(allowed)}"
    if not items or len(set(items)) != len(items):
        raise _bad(flag, text, what)
    unknown = [s for s in items if s not in allowed]
    if unknown:
        raise ValueError(f"{flag} {text!r}: {unknown[0]!r} is not one of {list(allowed)}")
    return items


def existing_file(flag: str, path) -> Path:
    p = Path(path)
    if not str(path) or not p.exists():
        raise _bad(flag, str(path), "an existing file (no such file)")
    if not p.is_file():
        raise _bad(flag, str(path), "a file, not a directory or special file")
    return p


def existing_dir(flag: str, path) -> Path:
    p = Path(path)
    if not str(path) or not p.exists():
        raise _bad(flag, str(path), "an existing directory (no such directory)")
    if not p.is_dir():
        raise _bad(flag, str(path), "a directory, not a file")
    return p


def output_file(flag: str, path, inputs: Iterable = ()) -> Path:
    """A path a file can be written to: not a directory, not one of the ``inputs``, with an existing
    writable directory as its nearest existing ancestor (missing directories are created on writing)."""
    p = Path(path)
    if not str(path) or str(path).endswith(os.sep):
        raise _bad(flag, str(path), "a file path")
    if p.exists() and not p.is_file():
        raise _bad(flag, str(path), "a file path, not a directory or special file")
    for other in inputs:
        if other is not None and p.exists() and Path(other).exists() and os.path.samefile(p, other):
            raise _bad(flag, str(path), f"a new file; it is the input {str(other)!r}, which would be overwritten")
    ancestor = p.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise _bad(flag, str(path), f"a path in a directory; {str(ancestor)!r} is a file")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise _bad(flag, str(path), f"a writable place; {str(ancestor)!r} is not writable")
    return p


def output_files(flag: str, paths: Iterable[Path]) -> None:
    """Files a command writes into a directory it was given (e.g. ``DIR/table.md``)."""
    for p in paths:
        output_file(flag, p)


def make_parent(path) -> Path:
    """Create the missing directories above ``path`` (after every check has passed)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def sweep_dir(flag: str, path, log_columns: Sequence[str] | None = None) -> Path:
    """A sweep directory whose files the commands can read: every ``*/eval_*.json`` that parses is a
    JSON object (with a list of per-episode rows), and (unless ``log_columns`` is None) every
    ``*/seed*/log.csv`` has an ``env_steps`` column of numbers and the ``log_columns``."""
    import json
    import math as _math

    from mergelab.training.logs import read_log

    out = existing_dir(flag, path)
    for f in sorted(out.glob(f"*/{eval_file_name('*')}")) + sorted(out.glob(f"*/seed*/{eval_file_name('*')}")):
        try:
            rep = json.loads(f.read_text())
        except (OSError, ValueError):
            continue  # unreadable: not a cached evaluation, ignored (and replaced by `mergelab table`)
        rows = rep.get("per_episode") if isinstance(rep, dict) else None
        if not isinstance(rows, list) or not all(isinstance(r, dict) and isinstance(r.get("cost"), (int, float))
                                                 for r in rows):
            raise ValueError(f"{f}: expected an evaluation report (a JSON object with per-episode rows, as "
                             "mergelab evaluate --json writes); move or delete the file")
    for f in sorted(out.glob(f"*/seed*/{LOG_FILE}")) if log_columns is not None else []:
        try:
            log = read_log(f)
        except (OSError, ValueError) as err:
            raise ValueError(f"{f}: unreadable training log ({err})") from None
        if not log:
            continue  # no rows yet
        missing = [c for c in ("env_steps", *log_columns) if c not in log]
        if missing:
            raise ValueError(f"{f}: expected a training log with the columns {missing} (columns: {sorted(log)})")
        if not all(_math.isfinite(v) for v in log["env_steps"]):
            raise ValueError(f"{f}: the env_steps column holds values that are not numbers")
    return out
