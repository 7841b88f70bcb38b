"""The one check of an integer or number argument: its type, its range, and an error that says what was wrong.

Every public function, configuration and command of mergelab checks the counts and numbers it is given
before it uses them, and every such check is the same three questions:

1. **Type.** An integer is an :class:`numbers.Integral` (Python's ``int`` or a numpy integer); a number is
   a :class:`numbers.Real`. A boolean is neither, although Python counts ``True`` as 1: ``episodes=True``
   is a mistake, not one episode.
2. **Finite.** A number is finite unless the caller allows infinity (NaN never passes).
3. **Range.** ``low <= value <= high`` (either bound may be left out, either end of a number's interval
   may be open).

A value that fails raises ``ValueError`` naming the input, the value and what was expected, in one of
two spellings: ``episodes=0; expected an integer >= 1`` for a parameter, ``--episodes 0: expected an
integer in 1..100000`` for a command-line flag (a name that starts with ``-``;
:mod:`mergelab.ui.arguments` builds its checks on these). The accepted value comes back as an ``int``
or a ``float``.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np


def bad_value(name: str, value, expected: str) -> ValueError:
    """The error for ``name`` given ``value`` where ``expected`` was expected (raise it)."""
    if name.startswith("-"):
        return ValueError(f"{name} {value!r}: expected {expected}")
    return ValueError(f"{name}={value!r}; expected {expected}")


def is_integer(value) -> bool:
    """Whether ``value`` is an integer (Python's or numpy's), booleans excluded."""
    return isinstance(value, Integral) and not isinstance(value, (bool, np.bool_))


def is_number(value) -> bool:
    """Whether ``value`` is a real number (NaN and infinities included), booleans excluded."""
    return isinstance(value, Real) and not isinstance(value, (bool, np.bool_))


def _bounds(low, high, open_low: bool = False, open_high: bool = False) -> str:
    if low is not None and high is not None:
        return f"in {'(' if open_low else '['}{low:g}, {high:g}{')' if open_high else ']'}"
    if low is not None:
        return f"{'>' if open_low else '>='} {low:g}"
    if high is not None:
        return f"{'<' if open_high else '<='} {high:g}"
    return ""


def check_integer(name: str, value, low: int | None = None, high: int | None = None, *,
                  expected: str | None = None) -> int:
    """``value`` as an ``int``, if it is an integer in ``low..high`` (either bound may be None).

    Parameters
    ----------
    name : str
        The input, as the user wrote it: a parameter (``"episodes"``) or a flag (``"--episodes"``).
    value : the value given.
    low, high : int, optional
        Smallest and largest value accepted.
    expected : str, optional
        What was expected, for the message (default ``"an integer >= low"``, ``"an integer in
        low..high"``, ...).

    Raises
    ------
    ValueError
        ``name=value; expected ...`` (``--name value: expected ...`` for a flag).

    Examples
    --------
    >>> check_integer("episodes", 400, 1)
    400
    >>> check_integer("episodes", 0, 1)
    Traceback (most recent call last):
    ...
    ValueError: episodes=0; expected an integer >= 1
    """
    if not is_integer(value) or (low is not None and value < low) or (high is not None and value > high):
        if expected is None:
            expected = ("an integer" + (f" in {low}..{high}" if low is not None and high is not None
                                        else f" {_bounds(low, high)}" if low is not None or high is not None else ""))
        raise bad_value(name, value, expected)
    return int(value)


def check_number(name: str, value, low: float | None = None, high: float | None = None, *,
                 open_low: bool = False, open_high: bool = False, finite: bool = True,
                 expected: str | None = None) -> float:
    """``value`` as a ``float``, if it is a number in the interval from ``low`` to ``high``.

    Parameters
    ----------
    name : str
        The input, as the user wrote it: a parameter or a flag (see :func:`check_integer`).
    value : the value given.
    low, high : float, optional
        Ends of the interval (None: unbounded on that side).
    open_low, open_high : bool
        Whether that end is excluded (``(0, 1]``: ``open_low=True``).
    finite : bool
        Refuse infinities (default). NaN is always refused.
    expected : str, optional
        What was expected, for the message (default ``"a finite number in [low, high]"``, ``"a finite
        number >= low"``, ...).

    Raises
    ------
    ValueError
        ``name=value; expected ...`` (``--name value: expected ...`` for a flag).

    Examples
    --------
    >>> check_number("gamma", 0.99, 0, 1, open_low=True)
    0.99
    >>> check_number("risk", float("nan"), 0, 100)
    Traceback (most recent call last):
    ...
    ValueError: risk=nan; expected a finite number in [0, 100]
    """
    ok = is_number(value) and not math.isnan(value) and (math.isfinite(value) or not finite)
    if ok and low is not None:
        ok = value > low if open_low else value >= low
    if ok and high is not None:
        ok = value < high if open_high else value <= high
    if not ok:
        if expected is None:
            bounds = _bounds(low, high, open_low, open_high)
            expected = ("a finite number" if finite else "a number") + (f" {bounds}" if bounds else "")
        raise bad_value(name, value, expected)
    return float(value)


__all__ = ["bad_value", "check_integer", "check_number", "is_integer", "is_number"]
