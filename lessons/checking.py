"""Exercise checks for the lessons: one line, ``✓`` or ``✗``, and never an exception.

A check cell defines a test without arguments and hands it to :func:`check`::

    def _test():
        answered(gap_20)                       # ✗ "not answered yet" while gap_20 is still ...
        assert abs(gap_20 - 37.0) < 1e-9, "d = d_s + v / rho, with the follower's speed"
        return f"gap {gap_20} m"               # shown after the ✓

    check("Exercise 1", _test)

The test raises ``AssertionError`` with a hint when the answer is wrong. Whatever else goes
wrong (the answer cell not run yet, an answer that raises) is reported on the same single line,
so "Run all" on a fresh notebook always reaches the end, as otter-grader's ``check`` does.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["NotAnswered", "answered", "check"]


class NotAnswered(Exception):
    """An answer still holds the placeholder ``...``."""


def _holds_placeholder(value: object) -> bool:
    if value is Ellipsis or value is None:
        return True
    if isinstance(value, dict):
        return any(_holds_placeholder(v) for v in value.values())
    if isinstance(value, (list, tuple, set, frozenset)):
        return any(_holds_placeholder(v) for v in value)
    return False


def answered(*values: object) -> None:
    """Raise :class:`NotAnswered` if any value is (or contains) the placeholder ``...`` or ``None``.

    ``None`` counts as unanswered because a function whose body is still ``...`` returns it.
    """
    if any(_holds_placeholder(v) for v in values):
        raise NotAnswered


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def check(label: str, test: Callable[[], str | None]) -> None:
    """Run ``test`` and print one line: ``✓ label: ...`` if it passes, ``✗ label: hint`` if not.

    Parameters
    ----------
    label
        What is checked, e.g. ``"Exercise 1"``.
    test
        A function without arguments; it raises ``AssertionError(hint)`` on a wrong answer and
        may return a short note to print after the ``✓``.

    Returns nothing, so that a check cell shows only its line.
    """
    try:
        note = test()
    except NotAnswered:
        print(f"✗ {label}: not answered yet: replace each ... in the exercise cell above and run it")
    except NameError as err:
        print(f"✗ {label}: {_one_line(err)}: run the exercise cell above first")
    except AssertionError as err:
        print(f"✗ {label}: {_one_line(err) or 'not right yet'}")
    except Exception as err:  # noqa: BLE001 - a check reports every failure of the answer, it never raises
        print(f"✗ {label}: your answer raised {type(err).__name__}: {_one_line(err)}")
    else:
        print(f"✓ {label}: {_one_line(note) if note else 'correct'}")
