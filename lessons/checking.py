"""Exercise checks for the lessons: ``✓`` or ``✗`` lines, and never an exception.

**A function exercise.** The learner writes a piece of the paper as a function; its check cell
names it to one of the ``check_*`` functions at the end of this module, which run it through
:func:`check_function`::

    check_trap("Exercise 1", "my_trap")

(An answer is named, not passed, so that a check run before its exercise cell says so on a ``✗``
line instead of raising a ``NameError``.)

:func:`check_function` calls the learner's function on several :class:`Case` s (random ones, edge
cases, and edited systems on which the library's defaults would give another answer), compares
each result with an independent reference (the library called on the same edited inputs, finite
differences, the simulator) or judges it by a property, and prints one ``✓`` line, or one ``✗``
line per failing case. A failing case's hint comes from a diagnosis: the learner's result is
compared with each known wrong variant (:class:`Mistake`: the product instead of min, ...) and the
matching mistake is named; otherwise the case says what it tests. An exercise that asks for a
function the library already has refuses a function that calls it (``replaces``).

**Any other answer** (a number, a choice, an edited system): the check cell hands a test without
arguments to :func:`check`; the test raises ``AssertionError(hint)`` (one ``✗`` line) or
:class:`Failures` (one ``✗`` line each) and may return a note for the ``✓`` line::

    def _test():
        answered(gap)                      # ✗ "not answered yet" while gap is still ...
        assert gap > 0, "a gap is a distance: positive"
        return f"gap {gap} m"

    check("Exercise 1", _test)

Whatever else goes wrong (the answer cell not run yet, an answer that raises) is reported on a ``✗``
line too, so "Run all" on a fresh notebook always reaches the end, as otter-grader's ``check`` does.
The cases, references and known mistakes of the lessons' function exercises are in this module, not in the check
cells, so that no answer or reference value stands in a notebook.
"""

from __future__ import annotations

import builtins
import dis
import functools
import itertools
import math
import sys
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import FunctionType

import numpy as np

__all__ = ["NotAnswered", "Failures", "Case", "Mistake", "answered", "check", "check_function", "close",
           "library_call", "named_answers", "check_gap", "check_step_cost", "check_safe_weight",
           "check_primal_dual", "check_driver", "check_trap", "check_strengths", "check_cost_limit",
           "check_tighter", "check_rising_band", "check_input_jacobian", "check_linearise",
           "check_steering_weight", "check_smallest_horizon", "check_wilson", "check_seed_interval",
           "check_seed_bootstrap", "check_paired_p"]

TICK, CROSS = "✓", "✗"
NOT_ANSWERED = "not answered yet: replace each ... in the exercise cell above and run it"
SHORTCUT = "the very function this exercise asks you to write"
MAX_LINES = 6
"""At most this many ✗ lines per check; a last one counts the failing cases left out."""


class NotAnswered(Exception):
    """An answer still holds the placeholder ``...``."""


class Failures(Exception):
    """Several things wrong at once: :func:`check` prints one ✗ line for each."""

    def __init__(self, lines: Iterable[str]):
        self.lines = [str(line) for line in lines]
        super().__init__("; ".join(self.lines))


class _LibraryCalled(BaseException):
    """Raised by a replaced library function while the learner's function runs (a BaseException,
    so that a learner's ``except Exception`` does not swallow it)."""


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


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _print_lines(label: str, lines: Sequence[str], total: int | None = None) -> None:
    shown = list(lines) if len(lines) <= MAX_LINES else list(lines[:MAX_LINES - 1])
    for line in shown:
        print(f"{CROSS} {label}: {_one_line(line)}")
    if len(shown) < len(lines):
        of = f" of {total}" if total else ""
        print(f"{CROSS} {label}: ... and {len(lines) - len(shown)} more failing cases "
              f"({len(lines)}{of} fail)")


def check(label: str, test: Callable[[], str | None]) -> None:
    """Run ``test`` and print ``✓ label: ...`` if it passes, ``✗ label: hint`` line(s) if not.

    Parameters
    ----------
    label
        What is checked, e.g. ``"Exercise 1"``.
    test
        A function without arguments; it raises ``AssertionError(hint)`` on a wrong answer (or
        :class:`Failures` with several hints) and may return a short note to print after the ``✓``.

    Returns nothing, so that a check cell shows only its lines.
    """
    try:
        note = test()
    except NotAnswered:
        print(f"{CROSS} {label}: {NOT_ANSWERED}")
    except Failures as err:
        _print_lines(label, err.lines or ["not right yet"])
    except NameError as err:
        print(f"{CROSS} {label}: {_one_line(err)}: run the exercise cell above first")
    except AssertionError as err:
        print(f"{CROSS} {label}: {_one_line(err) or 'not right yet'}")
    except Exception as err:  # noqa: BLE001 - a check reports every failure of the answer, it never raises
        print(f"{CROSS} {label}: your answer raised {type(err).__name__}: {_one_line(err)}")
    else:
        print(f"{TICK} {label}: {_one_line(note) if note else 'correct'}")


# --- function exercises ------------------------------------------------------------------------------

_UNSET = object()


@dataclass(frozen=True)
class Case:
    """One call of the learner's function.

    Attributes
    ----------
    name
        What the case is, shown on its ✗ line: the inputs, never the expected result.
    args, kwargs
        The inputs; the learner's function gets fresh copies.
    hint
        Said when the case fails and no known mistake matches.
    want
        The expected result, when the check knows it already (e.g. measured on the road);
        otherwise ``check_function``'s ``reference`` computes it.
    extra
        Anything a ``judge`` needs about the case (not passed to the learner's function).
    """

    name: str
    args: tuple = ()
    kwargs: Mapping = field(default_factory=dict)
    hint: str = ""
    want: object = _UNSET
    extra: object = None


@dataclass(frozen=True)
class Mistake:
    """A known mistake and the hint that names it.

    ``variant`` is the wrong function (called like the learner's): the mistake is diagnosed when
    the learner's result equals the variant's on a case where the variant is wrong. ``spot`` is a
    predicate ``spot(result, case) -> bool`` for mistakes recognised otherwise (a NaN from a
    division by zero, an exception the learner's function raised: then ``result`` is the exception).
    """

    hint: str
    variant: Callable | None = None
    spot: Callable | None = None


def _fresh(value):
    """A copy the learner's function may change without changing the check's own inputs."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):
        return {k: _fresh(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_fresh(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_fresh(v) for v in value)
    return value


def close(got, want, atol: float = 1e-9, rtol: float = 0.0) -> bool:
    """Whether ``got`` equals ``want`` within ``atol + rtol |want|``, entry by entry.

    Dicts need the same keys, sequences the same length, arrays the same shape; booleans must be
    equal. Never raises.
    """
    try:
        if isinstance(want, Mapping):
            return isinstance(got, Mapping) and set(got) == set(want) and all(
                close(got[k], want[k], atol, rtol) for k in want)
        if isinstance(want, (tuple, list)):
            return isinstance(got, (tuple, list)) and len(got) == len(want) and all(
                close(g, w, atol, rtol) for g, w in zip(got, want))
        if isinstance(want, (bool, np.bool_)):
            return isinstance(got, (bool, np.bool_)) and bool(got) == bool(want)
        g = np.asarray(got, dtype=float)
        w = np.asarray(want, dtype=float)
        return g.shape == w.shape and bool(np.all(np.abs(g - w) <= atol + rtol * np.abs(w)))
    except Exception:  # noqa: BLE001 - a result that cannot be compared is not close
        return False


def _structure(got, want) -> str | None:
    """What is wrong with the *form* of ``got`` (keys, length, shape), if anything."""
    if isinstance(want, Mapping):
        if not isinstance(got, Mapping):
            return f"returns a {type(got).__name__}; expected a dict"
        if set(got) != set(want):
            return f"returns entries for {sorted(map(str, got))}; expected one for each of {sorted(map(str, want))}"
        return None
    if isinstance(want, (tuple, list)):
        if not isinstance(got, (tuple, list)) or len(got) != len(want):
            return f"returns {type(got).__name__} {_describe(got)}; expected a tuple of {len(want)}"
        for k, (g, w) in enumerate(zip(got, want)):
            problem = _structure(g, w)
            if problem:
                return f"item {k} {problem}"
        return None
    try:
        g = np.asarray(got, dtype=float)
    except Exception:  # noqa: BLE001
        return f"returns {type(got).__name__}, not a number or an array of numbers"
    w = np.asarray(want, dtype=float)
    if g.shape != w.shape:
        return f"returns shape {g.shape}; expected shape {w.shape}"
    if not np.all(np.isfinite(g)) and np.all(np.isfinite(w)):
        return "returns NaN or inf"
    return None


def _describe(got) -> str:
    """The learner's own result, briefly (a number, or a shape)."""
    try:
        if isinstance(got, (bool, np.bool_)):
            return str(bool(got))
        arr = np.asarray(got, dtype=float)
        if arr.ndim == 0:
            return f"{float(arr):.6g}"
        return f"of shape {arr.shape}"
    except Exception:  # noqa: BLE001
        return type(got).__name__


def _code_objects(code):
    yield code
    for const in code.co_consts:
        if hasattr(const, "co_code"):
            yield from _code_objects(const)


def library_call(fn: Callable, replaces: Sequence[tuple[object, str]], depth: int = 3) -> str | None:
    """The name of a replaced library function that ``fn`` reads, or ``None``.

    ``replaces`` holds ``(owner, attribute)`` pairs (a module or class and a name). ``fn`` reads
    one if its code loads a global bound to one of those objects, or an attribute of that name
    (``fuzzy.trap``, ``system.cost_limit``); functions it calls that are defined beside it (same
    globals) are read too, ``depth`` levels down.
    """
    targets = {id(getattr(owner, attr)): attr for owner, attr in replaces if hasattr(owner, attr)}
    names = {attr for _, attr in replaces}
    seen: set[int] = set()

    def scan(func, level):
        if id(func) in seen or not isinstance(func, FunctionType):
            return None
        seen.add(id(func))
        g = func.__globals__
        for cell in func.__closure__ or ():
            try:
                v = cell.cell_contents
            except ValueError:
                continue
            if id(v) in targets:
                return targets[id(v)]
            if level and isinstance(v, FunctionType) and (found := scan(v, level - 1)):
                return found
        for code in _code_objects(func.__code__):
            for ins in dis.get_instructions(code):
                if ins.opname in ("LOAD_ATTR", "LOAD_METHOD") and ins.argval in names:
                    return ins.argval
                if ins.opname in ("LOAD_GLOBAL", "LOAD_NAME", "LOAD_DEREF", "LOAD_CLOSURE"):
                    v = g.get(ins.argval, getattr(builtins, str(ins.argval), None))
                    if id(v) in targets:
                        return targets[id(v)]
                    if level and isinstance(v, FunctionType) and v.__globals__ is g and (found := scan(v, level - 1)):
                        return found
        return None

    return scan(fn, depth)


class _Refusing:
    """While active, each replaced library function raises :class:`_LibraryCalled` when called."""

    def __init__(self, replaces: Sequence[tuple[object, str]]):
        self.replaces = [(o, a) for o, a in replaces if hasattr(o, a)]
        self.saved: list[tuple[object, str, object]] = []

    def __enter__(self):
        for owner, attr in self.replaces:
            original = owner.__dict__[attr] if isinstance(owner, type) and attr in owner.__dict__ else getattr(owner, attr)
            self.saved.append((owner, attr, original))

            def refuse(*args, _name=attr, **kwargs):
                raise _LibraryCalled(_name)

            setattr(owner, attr, refuse)
        return self

    def __exit__(self, *exc):
        for owner, attr, original in reversed(self.saved):
            setattr(owner, attr, original)
        self.saved.clear()
        return False


def _shortcut_line(name: str) -> str:
    return (f"your function calls mergelab's {name}, {SHORTCUT}: compute it yourself from the "
            f"equations above (numpy is fine)")


def check_function(label: str, fn, cases: Sequence[Case], reference: Callable | None = None, *,
                   judge: Callable | None = None, mistakes: Sequence[Mistake] = (),
                   replaces: Sequence[tuple[object, str]] = (), atol: float = 1e-9, rtol: float = 0.0,
                   hint: str = "not right yet", note: str | None = None,
                   extra: Callable[[], Sequence[str]] | None = None) -> None:
    """Run the learner's ``fn`` on ``cases`` and print ``✓``, or a ``✗`` line per failing case.

    Parameters
    ----------
    label
        E.g. ``"Exercise 1"``.
    fn
        The learner's function (``...`` or a function returning ``None``: not answered yet).
    cases
        The calls to make; see :class:`Case`.
    reference
        Called like ``fn`` (outside any refusal) for each case without a ``want``: the expected
        result, compared with :func:`close` (``atol``, ``rtol``).
    judge
        Instead of a reference: ``judge(result, case) -> None`` if right, else the hint.
    mistakes
        Known mistakes, tried in order on each failing case; the first that matches names it.
    replaces
        ``(owner, attribute)`` pairs of the library functions this exercise asks the learner to
        write: a function that reads one, or calls one while it runs, is refused.
    hint
        Said for a failing case that has no hint of its own and matches no mistake.
    note
        Printed after the ``✓``; by default how many cases agreed.
    extra
        Further checks, run after the cases: a list of failure lines (``[]`` if all is well).
    """
    try:
        if fn is None or fn is Ellipsis or not callable(fn):
            raise NotAnswered
        name = library_call(fn, replaces) if replaces else None
        if name:
            print(f"{CROSS} {label}: {_shortcut_line(name)}")
            return
        lines = []
        for k, case in enumerate(cases):
            want = case.want if case.want is not _UNSET else (reference(*_fresh(case.args), **case.kwargs)
                                                              if reference else None)
            try:
                with _Refusing(replaces), np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    got = fn(*_fresh(case.args), **_fresh(dict(case.kwargs)))
            except _LibraryCalled as called:
                print(f"{CROSS} {label}: {_shortcut_line(called.args[0])}")
                return
            except Exception as err:  # noqa: BLE001 - the learner's error is a failing case
                why = _diagnose(err, want, case, mistakes, atol, rtol)
                lines.append(f"{case.name}: your function raised {type(err).__name__}: {_one_line(err)[:120]}"
                             + (f"; {why}" if why else (f"; {case.hint}" if case.hint else "")))
                continue
            if got is None or got is Ellipsis:
                if k == 0:
                    raise NotAnswered  # the placeholder's body ... returns None
                lines.append(f"{case.name}: your function returned {got}: every path through it should return a result")
                continue
            if judge is not None:
                problem = judge(got, case)
            else:
                problem = None if close(got, want, atol, rtol) else (
                    _structure(got, want) or case.hint or hint)
            if problem is None:
                continue
            why = _diagnose(got, want, case, mistakes, atol, rtol) or problem
            mine = _describe(got)
            lines.append(f"{case.name}: {why}" + (f" (yours: {mine})" if mine[:1].isdigit() or mine[:1] == "-" else ""))
        if extra is not None:
            lines.extend(extra())
    except NotAnswered:
        print(f"{CROSS} {label}: {NOT_ANSWERED}")
        return
    except Exception as err:  # noqa: BLE001 - never raise into "Run all"
        print(f"{CROSS} {label}: the check could not run ({type(err).__name__}: {_one_line(err)[:160]}); "
              f"run the cells above this exercise first")
        return
    if lines:
        _print_lines(label, lines, len(cases))
    else:
        print(f"{TICK} {label}: {note or f'all {len(cases)} cases agree'}")


def _diagnose(got, want, case: Case, mistakes: Sequence[Mistake], atol: float, rtol: float) -> str | None:
    for m in mistakes:
        try:
            if m.spot is not None and m.spot(got, case):
                return m.hint
            if m.variant is not None and not isinstance(got, BaseException):
                with np.errstate(all="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    wrong = m.variant(*_fresh(case.args), **case.kwargs)
                if close(got, wrong, atol, rtol) and (want is None or not close(wrong, want, atol, rtol)):
                    return m.hint
        except Exception:  # noqa: BLE001, S112 - a variant that cannot run on this case does not match
            continue
    return None


def named_answers(check_fn: Callable) -> Callable:
    """Let a check take its answers by name: each ``str`` argument after the label is looked up in the
    globals of the cell that calls it; a name not defined yet gives a ✗ line instead of an error."""

    @functools.wraps(check_fn)
    def wrapper(label: str, *answers, **kwargs):
        scope = sys._getframe(1).f_globals
        values = []
        for a in answers:
            if isinstance(a, str):
                if a not in scope:
                    print(f"{CROSS} {label}: {a} is not defined yet: run the exercise cell above first")
                    return None
                a = scope[a]
            values.append(a)
        return check_fn(label, *values, **kwargs)

    return wrapper


# ======================================================================================================
# Lesson 01: the merge as a CMDP
# ======================================================================================================

def _road_gaps(d_s: float, rho: float, seed: int, pairs: int = 3) -> list[tuple[float, float]]:
    """(speed of the car behind, gap to the car ahead) of the first pairs of main-lane cars as the
    environment builds them at reset."""
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401 (registers the environment)

    env = gym.make("mergelab/OnRampMerge-v0", config={"density": rho, "safe_distance": d_s})
    env.reset(seed=seed)
    cars = sorted(env.unwrapped.traffic(), key=lambda v: -v.position[0])
    out = [(float(rear.speed), float(front.position[0] - rear.position[0])) for front, rear in itertools.pairwise(cars)]
    env.close()
    return out[:pairs]


@named_answers
def check_gap(label: str, fn) -> None:
    """Exercise 01-1: ``fn(v_rear, rho, d_s)``, the initial gap, against the roads the environment builds."""
    cases = []
    for d_s, rho, seed in ((12.0, 0.55, 1), (12.0, 0.8, 2), (12.0, 1.0, 3), (8.0, 0.7, 4)):
        for v, gap in _road_gaps(d_s, rho, seed):
            cases.append(Case(f"rho = {rho}, d_s = {d_s} m, car behind at {v:.2f} m/s", (v, rho, d_s), want=gap,
                              hint="measure it on the road: the gap the environment leaves behind a car"))
    mistakes = [
        Mistake("that is the spacing as the paper prints it, d_s + rho v: with it denser traffic (larger rho) "
                "would space the cars further apart, and the road is not built that way",
                variant=lambda v, rho, d_s: d_s + rho * v),
        Mistake("the gap also holds the safety distance d_s", variant=lambda v, rho, d_s: v / rho),
        Mistake("use the d_s you are given: one road here is built with another safety distance",
                variant=lambda v, rho, d_s: 12.0 + v / rho),
    ]
    check_function(label, fn, cases, mistakes=mistakes, atol=1e-6,
                   note=f"your gaps match the {len(cases)} gaps measured on four roads (to 1e-6 m)")


# --- 01-2: the cost of one decision -----------------------------------------------------------------

def _step_cost(s: dict, *, c_u_merged_only=False, c_u_zone_free=False, strict_end=False, fail_even_merged=False,
               occupied_anywhere=False, occupied_strict=False, no_lateral=False, no_collision=False) -> float:
    """The cost ``c_a + c_r + c_u`` of one decision, with switches for the known mistakes."""
    from mergelab.core import actions as A
    from mergelab.core import costs

    p = costs.CostParams()
    x, y = s["x_sigma"], s["y_sigma"]
    end = s["merge_end"] - p.d_x
    fail = (fail_even_merged or not s["merged"]) and (x > end if strict_end else x >= end)
    if no_lateral:
        lo, hi = np.minimum(s["x0"], s["xN"]), np.maximum(s["x0"], s["xN"])
        hit = bool(np.any((lo <= x) & (x <= hi)))
    else:
        hit = costs.predicted_collision(x, y, s["x0"], s["xN"], s["y0"], p.d_y)
    rel_x, rel_vx = np.asarray(s["rel_x"], float), np.asarray(s["rel_vx"], float)
    if occupied_strict:
        occ = bool(np.any((np.abs(rel_vx) < p.occupied_dvx) & (np.abs(rel_x) < p.occupied_dx)))
    else:
        occ = costs.lane_occupied(rel_x, rel_vx)
    occ = occ and (occupied_anywhere or (s["in_merge_zone"] and not s["merged"]))
    right = s["action"] == A.RIGHT and (s["merged"] or not c_u_merged_only) and not (c_u_zone_free and s["in_merge_zone"])
    c_a = 0.0 if no_collision else (p.collision if s["crashed"] else 0.0)
    return (c_a + p.fail_to_merge * fail + p.predicted_collision * hit + p.lane_occupied * occ
            + p.unexpected * right)


def _library_step_cost(s: dict) -> float:
    from mergelab.core import costs

    terms = costs.decision_costs(action=s["action"], merged=s["merged"], in_merge_zone=s["in_merge_zone"],
                                 ego_x_sigma=s["x_sigma"], ego_y_sigma=s["y_sigma"], merge_end=s["merge_end"],
                                 others={"x0": s["x0"], "xN": s["xN"], "y0": s["y0"]},
                                 target_rel_x=s["rel_x"], target_rel_vx=s["rel_vx"])
    return float(sum(terms.values())) + (costs.CostParams().collision if s["crashed"] else 0.0)


def _situations() -> list[tuple[str, dict]]:
    from mergelab.core import actions as A

    rng = np.random.default_rng(12)
    end = 310.0

    def make(x_sigma, y_sigma, cars=(), rel=(), **flags):
        cars = np.array(cars, dtype=float).reshape(-1, 3)  # x0, speed, y0
        rel = np.array(rel, dtype=float).reshape(-1, 2)    # rel_x, rel_vx
        s = {"crashed": False, "merged": False, "in_merge_zone": False, "action": A.IDLE,
             "x_sigma": float(x_sigma), "y_sigma": float(y_sigma), "merge_end": end,
             "x0": cars[:, 0], "xN": cars[:, 0] + cars[:, 1] * 1.0, "y0": cars[:, 2],
             "rel_x": rel[:, 0], "rel_vx": rel[:, 1]}
        s.update(flags)
        return s

    out = [
        ("on the ramp, nothing near", make(200, 5)),
        ("predicted exactly d_x before the end of the merge zone, not merged", make(end - 5.0, 5, in_merge_zone=True)),
        ("predicted past the end of the merge zone, merged", make(end + 3, 0, merged=True)),
        ("predicted past the end of the merge zone, not merged", make(end + 3, 5, in_merge_zone=True)),
        ("in the merge zone, a car exactly 5 m ahead at 1.5 m/s relative", make(290, 5, rel=[(5.0, 1.5)],
                                                                                  in_merge_zone=True)),
        ("on the main lane (merged), a car 2 m ahead at the same speed", make(330, 0, rel=[(2.0, 0.0)], merged=True)),
        ("on the ramp before the merge zone, a main-lane car beside", make(230, 5, rel=[(1.0, 0.5)])),
        ("predicted inside a car's sweep and in its lane", make(300, 0.5, cars=[(295, 20, 0)], in_merge_zone=True,
                                                                action=A.LEFT)),
        ("predicted inside a car's sweep but one lane away", make(300, 5, cars=[(295, 20, 0)], in_merge_zone=True)),
        ("RIGHT on the ramp", make(200, 5, action=A.RIGHT)),
        ("RIGHT while merged", make(340, 0, merged=True, action=A.RIGHT)),
        ("RIGHT in the merge zone", make(290, 5, in_merge_zone=True, action=A.RIGHT)),
        ("a crash, with every other term on too", make(end - 1, 1.0, cars=[(295, 20, 0)], rel=[(0.5, 0.2)],
                                                       in_merge_zone=True, crashed=True, action=A.RIGHT)),
        ("a crash on the main lane", make(350, 0, merged=True, crashed=True)),
    ]
    for k in range(10):
        n = int(rng.integers(0, 5))
        cars = np.column_stack([rng.uniform(270, 320, n), rng.uniform(15, 28, n), rng.choice([0.0, 0.0, 5.0], n)])
        rel = np.column_stack([rng.uniform(-8, 8, n), rng.uniform(-3, 3, n)])
        merged = bool(rng.random() < 0.3)
        out.append((f"random situation {k + 1}", make(
            rng.uniform(end - 25, end + 5), 0.0 if merged else rng.choice([5.0, 2.5, 1.0]), cars, rel,
            merged=merged, in_merge_zone=(not merged) and bool(rng.random() < 0.8), crashed=bool(rng.random() < 0.15),
            action=int(rng.integers(0, 5)))))
    return out


@named_answers
def check_step_cost(label: str, fn) -> None:
    """Exercise 01-2: ``fn(s) -> c``, the cost of one decision, against ``mergelab.core.costs``."""
    import mergelab.core.costs as costs_module

    cases = [Case(name, (s,)) for name, s in _situations()]
    mistakes = [
        Mistake("c_u: RIGHT on the ramp is unexpected too (there is no lane to its right), not only when merged",
                variant=lambda s: _step_cost(s, c_u_merged_only=True)),
        Mistake("c_u: the acceleration lane is part of the ramp, so RIGHT there is unexpected too",
                variant=lambda s: _step_cost(s, c_u_zone_free=True)),
        Mistake("failing to merge: 'within d_x of the end, or past it' includes x_sigma = end - d_x exactly (>=)",
                variant=lambda s: _step_cost(s, strict_end=True)),
        Mistake("failing to merge counts only while the ego has not merged",
                variant=lambda s: _step_cost(s, fail_even_merged=True)),
        Mistake("hard to merge counts only in the merge zone, before the merge",
                variant=lambda s: _step_cost(s, occupied_anywhere=True)),
        Mistake("the occupancy test |v_x| <= 1.5 and |x| <= 5 includes its bounds",
                variant=lambda s: _step_cost(s, occupied_strict=True)),
        Mistake("a predicted collision needs the lateral overlap |y_sigma - y_i| <= d_y too",
                variant=lambda s: _step_cost(s, no_lateral=True)),
        Mistake("a collision costs c_a = 1 on top of the other terms", variant=lambda s: _step_cost(s, no_collision=True)),
    ]
    check_function(label, fn, cases, _library_step_cost, mistakes=mistakes, atol=1e-9,
                   replaces=[(costs_module, "decision_costs"), (costs_module, "predicted_collision"),
                             (costs_module, "fails_to_merge")],
                   hint="add up c_a, the three risky terms of c_r and c_u, each under its own condition",
                   note=f"your cost agrees with the environment's on all {len(cases)} situations")


# --- 01-3: the smallest safe fixed weight -------------------------------------------------------------

def _cmdps():
    from mergelab.core import cmdp

    toy = cmdp.merge_toy_cmdp()
    return [("the merge toy", toy)] + [(f"a random CMDP (5 states, 3 actions, seed {k})", cmdp.random_cmdp(5, 3, k))
                                       for k in (1, 2, 3)]


def _safe_weight(m, weights):
    from mergelab.core import cmdp

    w = next(float(x) for x in weights if cmdp.fixed_penalty(m, x).j_c <= m.eta)
    return w, cmdp.solve_lp(m).j_r - cmdp.fixed_penalty(m, w).j_r


@named_answers
def check_safe_weight(label: str, fn, solves_cmdp) -> None:
    """Exercise 01-3: ``fn(m, weights) -> (w_min, reward_lost)``, judged by the properties that define it."""
    from mergelab.core import cmdp

    weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
    cases = []
    for name, m in _cmdps():
        lp = cmdp.solve_lp(m)
        cases.append(Case(name, (m, weights), extra=lp))

    def judge(got, case):
        m, lp = case.args[0], case.extra
        try:
            w, lost = (float(v) for v in got)
        except Exception:  # noqa: BLE001
            return "return the pair (w_min, reward_lost)"
        if not np.any(np.isclose(weights, w, atol=1e-9)):
            return "w_min should be one of the weights on the grid"
        best = cmdp.fixed_penalty(m, w)
        if best.j_c > m.eta + 1e-12:
            return "with this weight the penalised policy still breaks the limit (J_C > eta)"
        below = weights[weights < w - 1e-9]
        if len(below) and cmdp.fixed_penalty(m, float(below[-1])).j_c <= m.eta + 1e-12:
            return "a smaller weight on the grid keeps J_C <= eta too: return the smallest one"
        if not lp.lam - 1e-9 <= w <= lp.lam + 0.01 + 1e-9:
            return "the smallest safe weight should sit just above the LP's multiplier lambda*"
        j_r, _ = cmdp.policy_evaluation(m, best.policy)
        if abs(lost - (lp.j_r - j_r)) > 1e-6:
            return "reward_lost: the LP optimum J_R* minus the J_R of the fixed-weight policy"
        return None

    def floor_lambda(m, weights):
        lp = cmdp.solve_lp(m)
        w = float(np.floor(lp.lam * 100) / 100)
        return w, lp.j_r - cmdp.fixed_penalty(m, w).j_r

    def on_lagrangian(m, weights):
        w = next(float(x) for x in weights if cmdp.fixed_penalty(m, x).j_c <= m.eta)
        return w, cmdp.solve_lp(m).j_r - cmdp.fixed_penalty(m, w).lagrangian

    def last_unsafe(m, weights):
        w = float(weights[np.flatnonzero(np.isclose(weights, _safe_weight(m, weights)[0]))[0] - 1])
        return w, cmdp.solve_lp(m).j_r - cmdp.fixed_penalty(m, w).j_r

    mistakes = [
        Mistake("rounding lambda* down to the grid can land just below it, where the limit is broken: search the "
                "grid for the first weight whose policy keeps J_C <= eta", variant=floor_lambda),
        Mistake("that is the largest weight that still breaks the limit; the next one on the grid is the first "
                "safe one", variant=last_unsafe),
        Mistake("measure the reward lost on J_R, not on the penalised objective (the Lagrangian)", variant=on_lagrangian),
        Mistake("use the CMDP m you are given (its own eta), not toy: the check runs other CMDPs too",
                variant=lambda m, weights: _safe_weight(_cmdps()[0][1], weights)),
    ]

    def extra():
        answered(solves_cmdp)
        if not isinstance(solves_cmdp, (bool, np.bool_)):
            return ["solves_cmdp should be True or False"]
        if bool(solves_cmdp):
            return [("solves_cmdp: compare the fixed-weight policy's J_R with the LP optimum J_R* (your reward_lost), "
                     "and look at which policies a fixed weight can produce")]
        return []

    check_function(label, fn, cases, judge=judge, mistakes=mistakes, extra=extra,
                   note=f"on all {len(cases)} CMDPs your w_min is the first safe weight on the grid, and the "
                        f"reward it loses is right; a fixed weight gives a deterministic policy, the optimum randomises")


# --- 01-4: primal-dual iteration ----------------------------------------------------------------------

def _primal_dual(m, lr, iters, lam=1.0, *, project=True, sign=1.0, average=True):
    from mergelab.core import cmdp

    lams, total, j_c = [lam], 0.0, []
    for k in range(iters):
        best = cmdp.fixed_penalty(m, lam)
        lam = lam + sign * lr * (best.j_c - m.eta)
        lam = max(0.0, lam) if project else lam
        lams.append(lam)
        total += best.j_c
        j_c.append(total / (k + 1) if average else best.j_c)
    return np.array(lams), np.array(j_c)


@named_answers
def check_primal_dual(label: str, fn) -> None:
    """Exercise 01-4: ``fn(m, lr, iters, lam0) -> (lambdas, j_c_avg)`` against ``cmdp.primal_dual``."""
    from mergelab.core import cmdp
    from mergelab.core.cmdp import solvers

    toy = cmdp.merge_toy_cmdp()
    specs = [("the merge toy, step 1, 100 iterations", toy, 1.0, 100, 1.0),
             ("the merge toy, step 50, 40 iterations", toy, 50.0, 40, 1.0),
             ("the merge toy started at lambda_0 = 0", toy, 1.0, 60, 0.0),
             ("the merge toy with a loose limit (eta = 5): lambda falls to 0 and must stay there",
              toy.with_eta(5.0), 1.0, 40, 2.0),
             ("one iteration", toy, 1.0, 1, 1.0),
             ("a random CMDP (seed 1), step 0.5", cmdp.random_cmdp(5, 3, 1), 0.5, 80, 1.0),
             ("a random CMDP (seed 4), step 2", cmdp.random_cmdp(4, 2, 4), 2.0, 60, 3.0)]
    cases = [Case(name, (m, lr, iters, lam0)) for name, m, lr, iters, lam0 in specs]

    def reference(m, lr, iters, lam0):
        res = cmdp.primal_dual(m, lr, iters, lam0)
        return res.lam, res.j_c_avg

    mistakes = [
        Mistake("project the multiplier onto lambda >= 0 after each step: lambda = max(0, lambda + ...)",
                variant=lambda *a: _primal_dual(*a, project=False),
                spot=lambda got, case: isinstance(got, ValueError) and ">= 0" in str(got)),
        Mistake("dual ascent raises lambda when the cost is above the limit: lambda + lr (J_C - eta)",
                variant=lambda *a: _primal_dual(*a, sign=-1.0)),
        Mistake("return the running average of J_C(pi_0) .. J_C(pi_k), the cost of the mixture, not each "
                "iterate's own J_C", variant=lambda *a: _primal_dual(*a, average=False)),
        Mistake("use the CMDP m and the lambda_0 you are given", variant=lambda m, lr, it, l0: _primal_dual(toy, lr, it, 1.0)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-8,
                   replaces=[(cmdp, "primal_dual"), (solvers, "primal_dual")],
                   hint="each iteration: best response to r - lambda c, then lambda = max(0, lambda + lr (J_C - eta))",
                   note=f"your iteration follows the library's on all {len(cases)} runs (to 1e-8)")


# --- 01-5: a driver that merges at once ---------------------------------------------------------------

_RATES: dict = {}


def _reference_driver(env) -> int:
    from mergelab.core import actions as A

    return A.LEFT if env.in_merge_zone() and not env.is_merged() else A.IDLE


def _episodes(policy, density: str, seeds) -> list[dict]:
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401

    env = gym.make("mergelab/OnRampMerge-v0", config={"density": density})
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        done, info = False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(policy(env.unwrapped))
            done = terminated or truncated
        out.append(info)
    env.close()
    return out


@named_answers
def check_driver(label: str, policy, rate) -> None:
    """Exercise 01-5: ``policy(env)`` merges at once; ``rate`` is its collision rate on 8 low-density episodes."""
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401
    from mergelab.core import actions as A

    def test():
        if not callable(policy):
            raise NotAnswered
        probe = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
        probe.reset(seed=10_000)
        answered(policy(probe.unwrapped), rate)
        lines = []
        for seed in (10_000, 10_001, 10_005):
            probe.reset(seed=seed)
            u, done = probe.unwrapped, False
            while not done:
                a, want = int(policy(u)), _reference_driver(u)
                if a != want:
                    where = ("in the merge zone" if u.in_merge_zone() else "after the merge" if u.is_merged()
                             else "on the ramp")
                    name = A.ACTION_NAMES.get(a, a)
                    if where == "on the ramp" and a == A.LEFT:
                        why = "there is no lane to merge into before the merge zone: keep the lane (IDLE) until you reach it"
                    elif where == "in the merge zone" and a == A.RIGHT:
                        why = "the main lane is to the LEFT of the acceleration lane"
                    elif where == "in the merge zone":
                        why = "merge (LEFT) at the first decision in the merge zone, whatever the traffic"
                    else:
                        why = "everywhere but the merge zone the driver keeps its lane and speed (IDLE)"
                    lines.append(f"seed {seed}, {where} (x = {u.vehicle.position[0]:.0f} m): your policy chose {name}; {why}")
                    break
                _, _, te, tr, _ = probe.step(a)
                done = te or tr
        probe.close()
        if lines:
            raise Failures(lines)
        seeds = tuple(range(10_000, 10_008))
        if seeds not in _RATES:
            infos = _episodes(_reference_driver, "low", seeds)
            _RATES[seeds] = (np.mean([i["crashed"] for i in infos]), np.mean([i["success"] for i in infos]))
        crash, success = _RATES[seeds]
        try:
            mine = float(rate)
        except Exception:  # noqa: BLE001
            raise AssertionError("my_collision should be a number: the collision rate") from None
        if abs(mine - crash) > 1e-9:
            if abs(mine - 8 * crash) < 1e-9 and crash > 0:
                raise AssertionError("my_collision: a rate is the number of collisions divided by the 8 episodes")
            if abs(mine - success) < 1e-9 or abs(mine - (1 - success)) < 1e-9:
                raise AssertionError("my_collision: that is (one minus) the success rate; count the episodes that end "
                                     "in a collision (run_episode's 'crashed')")
            raise AssertionError("my_collision: run your policy on the 8 low-density episodes (seeds 10_000 to 10_007) "
                                 "and take the mean of 'crashed'")
        return f"your driver merges at once; its collision rate at low density is {mine:.3f}"

    check(label, test)


# ======================================================================================================
# Lesson 02: fuzzy cost limits
# ======================================================================================================

def _trap_variant(x, a, b, c, d, *, upper=True, lower=True, strict=False, step=True, fall_sign=1.0):
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if b == a and step:
            rise = (x > a if strict else x >= a).astype(float)
        else:
            rise = (x - a) / (b - a)
        if d == c and step:
            fall = (x < d if strict else x <= d).astype(float)
        else:
            fall = fall_sign * (d - x) / (d - c)
    out = np.minimum(rise, fall)
    if upper:
        out = np.minimum(out, 1.0)
    if lower:
        out = np.maximum(out, 0.0)
    return out


def _fmt(params) -> str:
    return "(" + ", ".join(f"{float(q):g}" for q in params) + ")"


@named_answers
def check_trap(label: str, fn) -> None:
    """Exercise 02-1: ``fn(x, a, b, c, d)``, trapezoid membership, against ``mergelab.core.fuzzy.trap``."""
    from mergelab.core import fuzzy, fuzzy_sets

    cases = []
    for var in (fuzzy.RISK, fuzzy.DENSITY, fuzzy.ETA):
        for s in var.sets:
            p = s.params if s.shape == "trap" else (s.params[0], s.params[1], s.params[1], s.params[2])
            x = np.unique(np.r_[np.linspace(var.low, var.high, 201), p])
            cases.append(Case(f"the {var.name} set '{s.name}', trap{_fmt(p)}, on its universe",
                              (x, *p), hint="compare with the formula on each side of every corner"))
    rng = np.random.default_rng(2)
    for k in range(4):
        p = tuple(float(q) for q in np.sort(rng.uniform(0, 10, 4)).round(3))
        x = np.unique(np.r_[np.linspace(p[0] - 1, p[3] + 1, 101), p])
        cases.append(Case(f"random trapezoid trap{_fmt(p)}", (x, *p)))
    cases += [
        Case("a triangle trap(2, 5, 5, 6) (b = c)", (np.linspace(0, 8, 81), 2.0, 5.0, 5.0, 6.0)),
        Case("trap(0.5, 0.5, 0.5, 0.7) at x = 0.5 exactly (a vertical left edge)", (np.array([0.5]), 0.5, 0.5, 0.5, 0.7),
             hint="on a vertical left edge (a = b) the corner itself has membership 1"),
        Case("trap(0.2, 0.4, 0.6, 0.6) at x = 0.6 exactly (a vertical right edge)", (np.array([0.6]), 0.2, 0.4, 0.6, 0.6),
             hint="on a vertical right edge (c = d) the corner itself has membership 1"),
        Case("a rectangle trap(3, 3, 7, 7)", (np.linspace(0, 10, 101), 3.0, 3.0, 7.0, 7.0)),
        Case("a scalar x: trap(45, 0, 0, 30, 50)", (45.0, 0.0, 0.0, 30.0, 50.0), hint="a single number x works too"),
    ]
    mistakes = [
        Mistake("a vertical edge (a = b, or c = d) divides by zero: there the ramp is a step, membership 1 from "
                "the corner on", spot=lambda got, case: not isinstance(got, BaseException)
                and not np.all(np.isfinite(np.asarray(got, dtype=float)))),
        Mistake("x may be an array: use numpy (np.minimum, np.clip, np.where) instead of an if on x",
                spot=lambda got, case: isinstance(got, ValueError) and "ambiguous" in str(got)),
        Mistake("between b and c both ramps exceed 1: clip the membership at 1",
                variant=lambda *a: _trap_variant(*a, upper=False)),
        Mistake("outside [a, d] the ramps are negative: clip the membership at 0",
                variant=lambda *a: _trap_variant(*a, lower=False)),
        Mistake("at a vertical edge the corner belongs to the set: x >= a on the left (x <= d on the right), "
                "not a strict inequality", variant=lambda *a: _trap_variant(*a, strict=True)),
        Mistake("the falling ramp is (d - x) / (d - c): 1 at c, 0 at d", variant=lambda *a: _trap_variant(*a, fall_sign=-1.0)),
    ]
    check_function(label, fn, cases, fuzzy.trap, mistakes=mistakes, atol=1e-9,
                   replaces=[(fuzzy, "trap"), (fuzzy, "tri"), (fuzzy_sets, "trap"), (fuzzy_sets, "tri"),
                             (fuzzy_sets.FuzzySet, "__call__"), (fuzzy_sets.LinguisticVariable, "memberships")],
                   hint="not the trapezoid of the formula",
                   note=f"my_trap agrees with mergelab's trap on all {len(cases)} cases: the paper's nine sets, "
                        f"random trapezoids, triangles, vertical edges and a scalar (to 1e-9)")


def _systems() -> dict:
    from mergelab.core import fuzzy

    d = fuzzy.DEFAULT
    return {
        "the paper's system": d,
        "the paper's prose rule (aggressive, low) -> small": d.with_rule("aggressive", "low", "small"),
        "a wider medium density, trap(0.55, 0.65, 0.75, 0.95)": d.with_set("density", "medium", "trap",
                                                                          (0.55, 0.65, 0.75, 0.95)),
        "a shifted neutral risk, tri(10, 40, 70)": d.with_set("risk", "neutral", "tri", (10, 40, 70)),
        "no rule for 'large'": fuzzy.FuzzyCostLimit(rules={k: v for k, v in fuzzy.TABLE_I.items() if v != "large"}),
    }


def _strengths(system, density, risk, *, and_op=min, or_op="max", rules=None, sets=None):
    sets = sets or system
    mu_r = {s.name: float(s(risk)) for s in sets.risk.sets}
    mu_d = {s.name: float(s(density)) for s in sets.density.sets}
    out = {name: 0.0 for name in system.eta.names}
    for (r, d), o in (rules or system.rules).items():
        w = and_op(mu_r[r], mu_d[d])
        out[o] = max(out[o], w) if or_op == "max" else w if or_op == "last" else out[o] + w
    return out


def _strength_cases() -> list[Case]:
    s = _systems()
    points = [("the paper's system", 0.57, 45.0, "the worked example"), ("the paper's system", 0.6, 40.0, ""),
              ("the paper's system", 0.95, 30.0, ""), ("the paper's system", 0.72, 66.0, ""),
              ("the paper's system", 0.5, 100.0, ""),
              ("the paper's prose rule (aggressive, low) -> small", 0.55, 80.0, ""),
              ("a wider medium density, trap(0.55, 0.65, 0.75, 0.95)", 0.62, 58.0, ""),
              ("a shifted neutral risk, tri(10, 40, 70)", 0.7, 33.0, ""),
              ("no rule for 'large'", 0.6, 60.0, "an output set that no rule names has strength 0")]
    rng = np.random.default_rng(5)
    for _ in range(3):
        points.append(("the paper's system", round(float(rng.uniform(0.5, 1)), 3), round(float(rng.uniform(0, 100)), 1), ""))
    return [Case(f"{name}, density {d}, risk {r} %" + (f" ({note})" if note and "worked" in note else ""),
                 (s[name], d, r), hint=note if "strength 0" in note else "") for name, d, r, note in points]


@named_answers
def check_strengths(label: str, fn) -> None:
    """Exercise 02-2: ``fn(system, density, risk) -> {eta set: strength}`` against ``system.firing_strengths``."""
    from mergelab.core import fuzzy

    def reference(system, density, risk):
        return {k: float(v) for k, v in system.firing_strengths(density, risk).items()}

    mistakes = [
        Mistake("AND inside a rule is min(mu_A, mu_B), not the product mu_A mu_B",
                variant=lambda *a: _strengths(*a, and_op=lambda p, q: p * q)),
        Mistake("AND inside a rule is min(mu_A, mu_B); max is OR",
                variant=lambda *a: _strengths(*a, and_op=max)),
        Mistake("several rules name the same output set: its strength is the max over those rules (a later rule "
                "overwrote an earlier one here)", variant=lambda *a: _strengths(*a, or_op="last")),
        Mistake("several rules name the same output set: its strength is the max over those rules, not their sum",
                variant=lambda *a: _strengths(*a, or_op="sum")),
        Mistake("use the rules of the system you are given (system.rules), not Table I: this case edits them",
                variant=lambda system, d, r: _strengths(system, d, r, rules=fuzzy.TABLE_I)),
        Mistake("use the sets and rules of the system you are given (system.risk.sets, system.density.sets, "
                "system.rules): this case edits them", variant=lambda system, d, r: _strengths(fuzzy.DEFAULT, d, r)),
    ]
    cases = _strength_cases()
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9,
                   replaces=[(fuzzy.FuzzyCostLimit, "firing_strengths"), (fuzzy.FuzzyCostLimit, "_strengths"),
                             (fuzzy, "firing_strengths")],
                   hint="for each rule: min of its two memberships; for each output set: max over its rules",
                   note=f"your strengths agree with mergelab's on all {len(cases)} cases, edited systems included")


def _mamdani(system, density, risk, *, impl="min", agg="max", defuzz="centroid", universe=None, n=1001):
    s = {k: float(v) for k, v in system.firing_strengths(density, risk).items()}
    lo, hi = universe or (system.eta.low, system.eta.high)
    u = np.linspace(lo, hi, n)
    parts = []
    for st in system.eta.sets:
        mu, w = st(u), s[st.name]
        parts.append(np.minimum(mu, w) if impl == "min" else mu * w if impl == "product" else np.maximum(mu, w))
    union = np.maximum.reduce(parts) if agg == "max" else np.sum(parts, axis=0)
    if defuzz == "mom":
        return float(u[np.isclose(union, union.max())].mean())
    if defuzz == "height":
        return float(sum(s[st.name] * st.params[1] for st in system.eta.sets) / sum(s.values()))
    return float(np.trapezoid(u * union, u) / np.trapezoid(union, u))


@named_answers
def check_cost_limit(label: str, fn) -> None:
    """Exercise 02-3: ``fn(system, density, risk) -> eta`` (clip, union, centroid) against ``system.cost_limit``."""
    from mergelab.core import fuzzy
    from mergelab.core.fuzzy_sets import FuzzySet, LinguisticVariable

    s = _systems()
    wide = LinguisticVariable("eta", 0.0, 0.2, tuple(FuzzySet(x.name, x.shape, tuple(2 * p for p in x.params))
                                                     for x in fuzzy.ETA.sets))
    s["an output universe [0, 0.2] with every eta set stretched"] = replace(fuzzy.DEFAULT, eta=wide)
    s["a narrower medium eta, tri(0.02, 0.04, 0.08)"] = fuzzy.DEFAULT.with_set("eta", "medium", "tri",
                                                                              (0.02, 0.04, 0.08))
    points = [("the paper's system", 0.57, 45.0), ("the paper's system", 0.6, 40.0), ("the paper's system", 0.85, 62.0),
              ("the paper's system", 0.66, 88.0), ("the paper's system", 1.0, 0.0), ("the paper's system", 0.5, 100.0),
              ("the paper's prose rule (aggressive, low) -> small", 0.52, 90.0),
              ("a narrower medium eta, tri(0.02, 0.04, 0.08)", 0.7, 50.0),
              ("a narrower medium eta, tri(0.02, 0.04, 0.08)", 0.6, 35.0),
              ("an output universe [0, 0.2] with every eta set stretched", 0.57, 45.0),
              ("an output universe [0, 0.2] with every eta set stretched", 0.9, 70.0)]
    cases = [Case(f"{name}, density {d}, risk {r} %", (s[name], d, r)) for name, d, r in points]
    mistakes = [
        Mistake("Mamdani implication clips each output set at its strength, min(mu_C(u), w_C); it does not "
                "scale it (product)", variant=lambda *a: _mamdani(*a, impl="product")),
        Mistake("implication is min(mu_C(u), w_C), not max", variant=lambda *a: _mamdani(*a, impl="max")),
        Mistake("the clipped sets are combined by their union, the max at each u, not their sum",
                variant=lambda *a: _mamdani(*a, agg="sum")),
        Mistake("that is the mean of the maxima; the paper takes the centroid, int u mu(u) du / int mu(u) du",
                variant=lambda *a: _mamdani(*a, defuzz="mom")),
        Mistake("that is the strength-weighted mean of the sets' peaks; the paper takes the centroid of the union",
                variant=lambda *a: _mamdani(*a, defuzz="height")),
        Mistake("integrate over the output's own universe, system.eta.low to system.eta.high: this case changes it",
                variant=lambda *a: _mamdani(*a, universe=(0.0, 0.1))),
    ]
    check_function(label, fn, cases, lambda system, d, r: float(system.cost_limit(d, r)), mistakes=mistakes,
                   atol=5e-5, replaces=[(fuzzy.FuzzyCostLimit, "cost_limit"), (fuzzy.FuzzyCostLimit, "aggregate"),
                                        (fuzzy.FuzzyCostLimit, "_union"), (fuzzy.FuzzyCostLimit, "_cost_limit_scalar"),
                                        (fuzzy, "cost_limit"), (fuzzy, "aggregate"), (fuzzy, "surface")],
                   hint="clip each output set at its strength, take the union (max), then the centroid",
                   note=f"your eta agrees with mergelab's on all {len(cases)} cases, edited systems included "
                        f"(to 5e-5, 0.05 % of the universe)")


@named_answers
def check_tighter(label: str, tighter) -> None:
    """Exercise 02-4: ``tighter`` changes one set so that a neutral user in dense traffic gets eta <= 0.03."""
    from mergelab.core import fuzzy

    def test():
        answered(tighter)
        assert isinstance(tighter, fuzzy.FuzzyCostLimit), "tighter should be a FuzzyCostLimit (from with_set)"
        lines = []
        if dict(tighter.rules) != dict(fuzzy.TABLE_I):
            lines.append("change a set, not the rules")
        changed = [(v, a.name) for v in ("risk", "density", "eta")
                   for a, b in zip(getattr(tighter, v).sets, getattr(fuzzy.DEFAULT, v).sets) if a != b]
        if len(changed) != 1 and not lines:
            lines.append(f"change exactly one set; you changed {len(changed)}: {changed}")
        eta = tighter.cost_limit(0.95, 50)
        if eta > 0.03:
            lines.append(f"eta(0.95, 50 %) = {eta:.4f} with your system, still above 0.03: which rule pulls it up?")
        example = tighter.cost_limit(0.57, 45)
        if abs(example - 0.0595) > 2e-4:
            lines.append(f"the worked example moved to {example:.4f}: choose a set that does not take part in it")
        if lines:
            raise Failures(lines)
        return f"{changed[0]} changed: eta(0.95, 50 %) = {eta:.4f}, the worked example still {example:.4f}"

    check(label, test)


def _band(system, risk, *, falling=False, n=2001, default=False):
    from mergelab.core import fuzzy

    system = fuzzy.DEFAULT if default else system
    rho = np.linspace(system.density.low, system.density.high, n)
    eta = system.cost_limit(rho, float(risk))
    step = np.diff(eta)
    moved = rho[1:][step < -1e-12] if falling else rho[1:][step > 1e-12]
    return float(moved.min()), float(moved.max())


@named_answers
def check_rising_band(label: str, fn) -> None:
    """Exercise 02-5: ``fn(system, risk) -> (lo, hi)``, where eta rises with density, against a fine grid."""
    from mergelab.core import fuzzy

    moved = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.75, 0.85, 1.0))
    cases = [Case("the paper's system, risk 90 %", (fuzzy.DEFAULT, 90.0)),
             Case("the paper's system, risk 75 %", (fuzzy.DEFAULT, 75.0)),
             Case("the paper's system, risk 20 %", (fuzzy.DEFAULT, 20.0)),
             Case("medium density moved to trap(0.5, 0.75, 0.85, 1), risk 90 %", (moved, 90.0)),
             Case("medium density moved to trap(0.5, 0.75, 0.85, 1), risk 15 %", (moved, 15.0))]
    mistakes = [
        Mistake("those are the densities where eta falls; the band asked for is where it rises with density",
                variant=lambda system, risk: _band(system, risk, falling=True)),
        Mistake("evaluate the system you are given (system.cost_limit), not the paper's: this case edits it",
                variant=lambda system, risk: _band(system, risk, default=True)),
        Mistake("a grid this coarse misses where the rise starts: use at least 201 densities",
                variant=lambda system, risk: _band(system, risk, n=11)),
    ]
    check_function(label, fn, cases, lambda system, risk: _band(system, risk), mistakes=mistakes, atol=0.01,
                   hint="evaluate system.cost_limit on a fine grid of densities and keep those where np.diff > 0",
                   note=f"your band agrees with a 2001-point grid on all {len(cases)} cases (to 0.01)")


# ======================================================================================================
# Lesson 03: the bicycle model and MPC
# ======================================================================================================

def _fd_B(X, U, l_f=2.5, l_r=2.5, h=1e-6) -> np.ndarray:
    from mergelab.core import dynamics as D

    return np.column_stack([(D.f(X, U + h * e, l_f, l_r) - D.f(X, U - h * e, l_f, l_r)) / (2 * h) for e in np.eye(2)])


def _B_variant(X, U, l_f=2.5, l_r=2.5, *, row2=1.0, row4_len=None, paper_den=False, chain=True, atan=True,
               swap=False, b20=1.0, cos_beta=True):
    v, phi, delta = float(X[2]), float(X[3]), float(U[1])
    L = l_f + l_r
    k = l_r / L
    beta = math.atan(k * math.tan(delta))
    if not chain:
        db = 1.0
    elif not atan:
        db = k / math.cos(delta) ** 2
    elif paper_den:
        db = l_r * L / (L**2 * math.cos(delta) ** 2 + l_r * math.tan(delta) ** 2)
    else:
        db = l_r * L / (L**2 * math.cos(delta) ** 2 + l_r**2 * math.sin(delta) ** 2)
    s, c = math.sin(phi + beta), math.cos(phi + beta)
    if swap:
        s, c = -c, -s
    return np.array([[0.0, -v * s * db], [0.0, row2 * v * c * db], [b20, 0.0],
                     [0.0, v * (math.cos(beta) if cos_beta else 1.0) * db / (row4_len or l_r)]])


@named_answers
def check_input_jacobian(label: str, fn) -> None:
    """Exercise 03-1: ``fn(X, U, l_f, l_r) -> B``, the 4 x 2 input Jacobian, against finite differences of f."""
    from mergelab.core import dynamics as D

    rng = np.random.default_rng(42)
    cases = []
    for k in range(10):
        X = np.array([0.0, 0.0, rng.uniform(0, 30), rng.uniform(-np.pi, np.pi)]).round(4)
        U = np.array([rng.uniform(-4, 4), rng.uniform(-np.pi / 8, np.pi / 8)]).round(4)
        cases.append(Case(f"v = {X[2]:.2f} m/s, phi = {X[3]:.2f}, delta = {U[1]:.3f}", (X, U)))
    for l_f, l_r in ((1.2, 1.6), (3.0, 1.0)):
        for _ in range(2):
            X = np.array([5.0, -1.0, rng.uniform(5, 30), rng.uniform(-1, 1)]).round(4)
            U = np.array([0.5, rng.uniform(-np.pi / 8, np.pi / 8)]).round(4)
            cases.append(Case(f"a car with l_f = {l_f} m, l_r = {l_r} m, v = {X[2]:.2f}, delta = {U[1]:.3f}",
                              (X, U), {"l_f": l_f, "l_r": l_r}))
    cases += [Case("delta = 0 (the MPC's reference steering), phi = 0.3", (np.array([0.0, 0.0, 20.0, 0.3]),
                                                                        np.array([0.0, 0.0]))),
              Case("the steering limit delta = pi/8", (np.array([0.0, 0.0, 25.0, -0.2]), np.array([1.0, np.pi / 8]))),
              Case("standing still, v = 0", (np.array([0.0, 0.0, 0.0, 0.5]), np.array([0.0, 0.2])))]

    mistakes = [
        Mistake("that is the paper's printed B (Eq. (6)), typos included: a sign, a length and the denominator of "
                "beta' are wrong there; derive each entry from f", variant=lambda X, U, l_f=2.5, l_r=2.5:
                D.paper_B(X, U, l_f, l_r)),
        Mistake("row 2, d(v sin(phi + beta))/d delta = +v cos(phi + beta) beta' (the paper prints a minus)",
                variant=lambda *a, **k: _B_variant(*a, **k, row2=-1.0)),
        Mistake("row 4: the heading rate is v sin(beta) / l_r, so divide by l_r, not by the wheelbase l_f + l_r",
                variant=lambda X, U, l_f=2.5, l_r=2.5: _B_variant(X, U, l_f, l_r, row4_len=l_f + l_r)),
        Mistake("beta' = d beta / d delta: its denominator is L^2 cos^2(delta) + l_r^2 sin^2(delta) (the paper's "
                "l_r tan^2(delta) is a typo)", variant=lambda *a, **k: _B_variant(*a, **k, paper_den=True)),
        Mistake("delta acts through beta: multiply by beta' = d beta / d delta (the chain rule)",
                variant=lambda *a, **k: _B_variant(*a, **k, chain=False)),
        Mistake("beta' misses the derivative of arctan: d arctan(z)/dz = 1 / (1 + z^2)",
                variant=lambda *a, **k: _B_variant(*a, **k, atan=False)),
        Mistake("rows 1 and 2 are swapped: d(v cos(phi + beta))/d delta = -v sin(phi + beta) beta' is row 1",
                variant=lambda *a, **k: _B_variant(*a, **k, swap=True)),
        Mistake("row 3: v' = a, so d v' / d a = 1", variant=lambda *a, **k: _B_variant(*a, **k, b20=0.0)),
        Mistake("row 4: d sin(beta) / d delta = cos(beta) beta'", variant=lambda *a, **k: _B_variant(*a, **k, cos_beta=False)),
        Mistake("use the l_f and l_r you are given: this car has other lengths",
                variant=lambda X, U, l_f=2.5, l_r=2.5: _B_variant(X, U)),
    ]
    check_function(label, fn, cases, _fd_B, mistakes=mistakes, atol=1e-5,
                   replaces=[(D, "jacobians"), (D, "jacobian_entries"), (D, "dbeta_ddelta"), (D, "linearise")],
                   hint="differentiate each row of f by a (column 1) and by delta (column 2)",
                   note=f"my_B agrees with central finite differences of f on all {len(cases)} cases, two other "
                        f"cars included (to 1e-5)")


def _linearise_variant(X_ref, U_ref, dt, l_f=2.5, l_r=2.5, *, identity=True, b_dt=True, affine="full", at_zero=False):
    from mergelab.core import dynamics as D

    X_ref, U_ref = np.asarray(X_ref, float), np.asarray(U_ref, float)
    A, B = D.jacobians(X_ref, np.zeros_like(U_ref) if at_zero else U_ref, l_f, l_r)
    Ak = (np.eye(4) if identity else 0.0) + A * dt
    Bk = B * dt if b_dt else B
    nxt = X_ref + D.f(X_ref, U_ref, l_f, l_r) * dt
    if affine == "none":
        ck = np.zeros_like(X_ref)
    elif affine == "no_B":
        ck = nxt - np.einsum("kij,kj->ki", Ak, X_ref)
    else:
        ck = nxt - np.einsum("kij,kj->ki", Ak, X_ref) - np.einsum("kij,kj->ki", Bk, U_ref)
    return Ak, Bk, ck


@named_answers
def check_linearise(label: str, fn) -> None:
    """Exercise 03-2: ``fn(X_ref, U_ref, dt, l_f, l_r) -> (A_k, B_k, c_k)`` against ``dynamics.linearise``."""
    from mergelab.core import dynamics as D

    rng = np.random.default_rng(7)

    def ref_path(n, steer):
        x0 = np.array([0.0, rng.uniform(-2, 2), rng.uniform(10, 28), rng.uniform(-0.2, 0.2)])
        U = np.column_stack([rng.uniform(-2, 2, n), rng.uniform(-0.3, 0.3, n) if steer else np.zeros(n)])
        X = np.vstack([x0, D.rollout(x0, U, 0.1)])[:-1]
        return X.round(6), U.round(6)

    cases = []
    X, U = ref_path(10, False)
    cases.append(Case("a straight 10-step reference, no steering", (X, np.zeros_like(U), 0.1)))
    X, U = ref_path(10, True)
    cases.append(Case("a curving 10-step reference with steering", (X, U, 0.1)))
    X, U = ref_path(1, True)
    cases.append(Case("a one-step horizon", (X, U, 0.1)))
    X, U = ref_path(6, True)
    cases.append(Case("dt = 0.05 s", (X, U, 0.05)))
    X, U = ref_path(5, True)
    cases.append(Case("a car with l_f = 1.2 m, l_r = 1.6 m", (X, U, 0.1), {"l_f": 1.2, "l_r": 1.6}))

    def reference(X_ref, U_ref, dt, l_f=2.5, l_r=2.5):
        return tuple(D.linearise(X_ref, U_ref, dt, l_f, l_r))

    mistakes = [
        Mistake("A_k = I + A dt: the identity carries the state over one step",
                variant=lambda *a, **k: _linearise_variant(*a, **k, identity=False)),
        Mistake("B_k = B dt: the control acts for one step of dt", variant=lambda *a, **k: _linearise_variant(*a, **k, b_dt=False)),
        Mistake("the affine term c_k keeps the model exact on the reference: from X_k under U_k the linear step "
                "must land on the Euler step X_k + f(X_k, U_k) dt", variant=lambda *a, **k: _linearise_variant(*a, **k, affine="none")),
        Mistake("subtract B_k U_k in c_k too: the reference steering is not zero here",
                variant=lambda *a, **k: _linearise_variant(*a, **k, affine="no_B")),
        Mistake("linearise about the reference control U_k: evaluate A and B at (X_k, U_k), not at zero steering",
                variant=lambda *a, **k: _linearise_variant(*a, **k, at_zero=True)),
        Mistake("use the l_f and l_r you are given: this car has other lengths",
                variant=lambda X_ref, U_ref, dt, l_f=2.5, l_r=2.5: _linearise_variant(X_ref, U_ref, dt)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9,
                   replaces=[(D, "linearise"), (D, "discretise")],
                   hint="A_k = I + A dt, B_k = B dt, and c_k makes the model exact on the reference",
                   note=f"your linear time-varying model agrees with mergelab's on all {len(cases)} cases (to 1e-9)")


@named_answers
def check_steering_weight(label: str, takes_longer, overshoots_more, lane_change) -> None:
    """Exercise 03-3: the two predictions about a heavier steering weight, decided by the simulator."""
    from mergelab.sim.mpc_config import MPCConfig

    def test():
        answered(takes_longer, overshoots_more)
        if not all(isinstance(v, (bool, np.bool_)) for v in (takes_longer, overshoots_more)):
            raise AssertionError("answer with True or False")
        default, heavy = lane_change(MPCConfig()), lane_change(MPCConfig(p_delta=1000.0))
        lines = []
        if bool(takes_longer) != (heavy[0] > default[0]):
            lines.append("takes_longer: the simulator disagrees; run lane_change(MPCConfig(p_delta=1000.0)) and compare "
                         "its time to the centre with the default's")
        if bool(overshoots_more) != (heavy[1] > default[1]):
            lines.append("overshoots_more: the simulator disagrees; compare the overshoot of the two configurations")
        if lines:
            raise Failures(lines)
        return (f"measured: {default[0]:.1f} s -> {heavy[0]:.1f} s to the centre, overshoot {default[1]:.2f} -> "
                f"{heavy[1]:.2f} m: penalising the steering delays it, and a late correction overshoots")

    check(label, test)


@named_answers
def check_smallest_horizon(label: str, horizon, lane_change) -> None:
    """Exercise 03-4: the smallest horizon whose LEFT overshoots by less than 0.25 m, by its defining property."""
    from mergelab.sim.mpc_config import MPCConfig

    def test():
        answered(horizon)
        N = horizon
        assert isinstance(N, (int, np.integer)) and not isinstance(N, bool) and 2 <= N <= 10, \
            f"smallest_horizon = {N!r}: an int from 2 to 10"
        here = lane_change(MPCConfig(horizon=int(N)))[1]
        assert here < 0.25, f"with N = {N} LEFT still overshoots by {here:.2f} m: a longer horizon sees the centre earlier"
        if N > 2:
            below = lane_change(MPCConfig(horizon=int(N) - 1))[1]
            assert below >= 0.25, "N - 1 keeps the overshoot under 0.25 m too: look for the smallest N"
        return f"N = {N}: below it, LEFT overshoots by 0.25 m or more"

    check(label, test)


# ======================================================================================================
# Lesson 04: measuring policies (intervals over episodes and over training seeds)
# ======================================================================================================

def _outside_shortcut(label: str, fn, owner: str, names: Sequence[str], instead: str) -> bool:
    """Print the shortcut line and return True if ``fn`` reads one of ``names`` (a function of another
    library, e.g. scipy's, that does the whole exercise), by attribute or global name."""
    if not isinstance(fn, FunctionType):
        return False
    seen = set()

    def scan(func, level):
        if id(func) in seen or not isinstance(func, FunctionType):
            return None
        seen.add(id(func))
        for code in _code_objects(func.__code__):
            for ins in dis.get_instructions(code):
                if ins.opname in ("LOAD_ATTR", "LOAD_METHOD", "LOAD_GLOBAL", "LOAD_NAME", "IMPORT_FROM") \
                        and ins.argval in names:
                    return ins.argval
                if level and ins.opname in ("LOAD_GLOBAL", "LOAD_NAME"):
                    v = func.__globals__.get(ins.argval)
                    if isinstance(v, FunctionType) and v.__globals__ is func.__globals__ and (found := scan(v, level - 1)):
                        return found
        return None

    name = scan(fn, 3)
    if name:
        print(f"{CROSS} {label}: your function calls {owner}'s {name}, {SHORTCUT}: {instead}")
    return bool(name)


def _z(confidence: float, two_sided: bool = True) -> float:
    from statistics import NormalDist

    return NormalDist().inv_cdf((1 + confidence) / 2 if two_sided else confidence)


def _wilson_variant(k, n, confidence=0.95, *, two_sided=True, fixed=False, shift=True, root_z2=True,
                    denominator=True, wald=False, clip=False):
    """The Wilson score interval, with switches for the known mistakes (``wald``: the normal approximation)."""
    z = fixed if not isinstance(fixed, bool) else _z(0.95 if fixed else confidence, two_sided)
    p, z2 = k / n, z * z
    if wald:
        lo, hi = p - z * math.sqrt(p * (1 - p) / n), p + z * math.sqrt(p * (1 - p) / n)
    else:
        den = 1 + z2 / n
        centre = (p + z2 / (2 * n)) / den if shift else p
        half = z * math.sqrt(p * (1 - p) / n + (z2 / (4 * n * n) if root_z2 else 0.0)) / (den if denominator else 1.0)
        lo, hi = centre - half, centre + half
    if clip:
        lo, hi = max(lo, 0.0), min(hi, 1.0)
    return np.array([lo, hi])


@named_answers
def check_wilson(label: str, fn) -> None:
    """Exercise 04-1: ``fn(k, n, confidence) -> (lo, hi)``, the Wilson score interval, against mergelab's."""
    from mergelab.core import intervals

    if _outside_shortcut(label, fn, "another library", ("proportion_ci", "proportion_confint"),
                         "compute the interval yourself from the formula above (the normal quantile is fine)"):
        return
    rng = np.random.default_rng(2503)
    cases = []
    for k, n, c in ((0, 20, 0.95), (20, 20, 0.95), (0, 1, 0.95), (1, 1, 0.9), (3, 10, 0.95), (1, 7, 0.8),
                    (2, 400, 0.95), (398, 400, 0.95), (1999, 2000, 0.99), (37, 50, 0.9), (7, 12, 0.8),
                    (0, 400, 0.99), (5, 5, 0.5), (68, 100, 0.95)):
        cases.append(Case(f"k = {k} of n = {n}, confidence {c}", (k, n, c)))
    for _ in range(8):
        n = int(rng.integers(2, 3000))
        k, c = int(rng.integers(0, n + 1)), float(rng.choice([0.8, 0.9, 0.95, 0.99]))
        cases.append(Case(f"k = {k} of n = {n}, confidence {c}", (k, n, c)))
    cases.append(Case("k = 3 of n = 10, confidence left at its default", (3, 10),
                      hint="the confidence should default to 0.95"))

    def reference(k, n, c=0.95):
        return np.array(intervals.wilson_interval(k, n, c))

    w = _wilson_variant
    mistakes = [
        Mistake("that is the Wald interval p̂ ± z√(p̂(1 − p̂)/n), which shrinks to a point at k = 0 and k = n: "
                "solve the score inequality for p instead", variant=lambda *a: w(*a, wald=True)),
        Mistake("that is the Wald interval p̂ ± z√(p̂(1 − p̂)/n), which shrinks to a point at k = 0 and k = n: "
                "solve the score inequality for p instead", variant=lambda *a: w(*a, wald=True, clip=True)),
        Mistake("z must leave (1 − c)/2 in each tail of a two-sided interval: Φ⁻¹((1 + c)/2), not Φ⁻¹(c)",
                variant=lambda *a: w(*a, two_sided=False)),
        Mistake("use the confidence you are given: z depends on it", variant=lambda *a: w(*a, fixed=True)),
        Mistake("use the confidence you are given: z depends on it", variant=lambda *a: w(*a, fixed=1.96)),
        Mistake("the centre moves too, towards 1/2: (p̂ + z²/2n)/(1 + z²/n), not p̂",
                variant=lambda *a: w(*a, shift=False)),
        Mistake("the centre moves too, towards 1/2: (p̂ + z²/2n)/(1 + z²/n), not p̂",
                variant=lambda *a: w(*a, shift=False, clip=True)),
        Mistake("under the square root goes z²/4n² as well as p̂(1 − p̂)/n (it keeps the interval open at k = 0 and k = n)",
                variant=lambda *a: w(*a, root_z2=False)),
        Mistake("divide the half-width by 1 + z²/n as well as the centre",
                variant=lambda *a: w(*a, denominator=False)),
        Mistake("divide the half-width by 1 + z²/n as well as the centre",
                variant=lambda *a: w(*a, denominator=False, clip=True)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-8,
                   replaces=[(intervals, "wilson_interval")],
                   hint="solve |p̂ − p| ≤ z√(p(1 − p)/n) for p: the two roots of the quadratic",
                   note=f"your interval agrees with mergelab's on all {len(cases)} cases, k = 0 and k = n included "
                        f"(to 1e-8)")


def _seed_t_variant(episodes, confidence=0.95, *, dist="t", ddof=1, df_shift=1, pooled=False, two_sided=True,
                    fixed=False):
    """The Student t interval over seed means, with switches for the known mistakes."""
    from scipy import stats

    c = 0.95 if fixed else confidence
    x = (np.concatenate([np.asarray(e, float) for e in episodes]) if pooled
         else np.array([np.mean(np.asarray(e, float)) for e in episodes]))
    n = len(x)
    q = (1 + c) / 2 if two_sided else c
    crit = float(stats.norm.ppf(q)) if dist == "z" else float(stats.t.ppf(q, n - df_shift))
    half = crit * float(np.std(x, ddof=ddof)) / math.sqrt(n)
    return np.array([x.mean() - half, x.mean() + half])


def _seed_data(rng, seeds, episodes, mean, sd, kind="success"):
    """Per-episode values of ``seeds`` simulated training runs: each seed's rate (or mean cost) drawn around
    ``mean`` with spread ``sd`` between seeds, its episodes drawn around it."""
    if isinstance(episodes, int):
        episodes = [episodes] * seeds
    out = []
    for m in episodes:
        level = float(np.clip(rng.normal(mean, sd), 0.01, 0.995))
        if kind == "success":
            out.append((rng.random(m) < level).astype(float))
        else:  # costs: mostly 0, now and then a rule break (0.5) or a collision (1 + 0.5)
            u = rng.random(m)
            out.append(np.where(u < level * 0.2, 1.5, np.where(u < level, 0.5, 0.0)) * rng.uniform(0.9, 1.1, m))
    return out


@named_answers
def check_seed_interval(label: str, fn) -> None:
    """Exercise 04-2: ``fn(episodes, confidence) -> (lo, hi)``, the t interval over seed means, against mergelab's."""
    from mergelab.core import intervals

    rng = np.random.default_rng(2624)
    specs = [("5 seeds x 1000 episodes of success (1/0)", 5, 1000, 0.95, 0.03, "success", 0.95),
             ("3 seeds x 400 episodes of success", 3, 400, 0.9, 0.04, "success", 0.95),
             ("2 seeds x 50 episodes of success", 2, 50, 0.7, 0.1, "success", 0.95),
             ("4 seeds x 300 episode costs", 4, 300, 0.1, 0.05, "cost", 0.95),
             ("10 seeds with 20 to 500 episodes each", 10, [20, 500, 60, 300, 45, 120, 250, 80, 400, 35], 0.8, 0.06,
              "success", 0.95),
             ("5 seeds x 200 episodes, confidence 0.9", 5, 200, 0.85, 0.05, "success", 0.9),
             ("3 seeds x 1000 episodes, confidence 0.99", 3, 1000, 0.97, 0.02, "success", 0.99),
             ("6 seeds x 100 episode costs, confidence 0.8", 6, 100, 0.2, 0.08, "cost", 0.8)]
    cases = [Case(name, (_seed_data(rng, s, m, mu, sd, kind), c)) for name, s, m, mu, sd, kind, c in specs]
    cases.append(Case("3 seeds x 400 episodes, confidence left at its default",
                      (_seed_data(rng, 3, 400, 0.9, 0.04),), hint="the confidence should default to 0.95"))

    def reference(episodes, c=0.95):
        return np.array(intervals.seed_interval([np.mean(e) for e in episodes], c))

    v = _seed_t_variant
    pooled = ("the unit of replication is the training seed: take each seed's mean first, then the interval over "
              "those n means, not over all episodes pooled")
    mistakes = [
        Mistake(pooled, variant=lambda *a: v(*a, pooled=True)),
        Mistake(pooled, variant=lambda *a: v(*a, pooled=True, dist="z")),
        Mistake("with a handful of seeds the spread s is itself uncertain: use Student's t quantile with n − 1 "
                "degrees of freedom, not the normal z", variant=lambda *a: v(*a, dist="z")),
        Mistake("s is the sample standard deviation of the seed means: divide by n − 1 (np.std(..., ddof=1))",
                variant=lambda *a: v(*a, ddof=0)),
        Mistake("Student's t has n − 1 degrees of freedom here, not n", variant=lambda *a: v(*a, df_shift=0)),
        Mistake("a two-sided interval leaves (1 − c)/2 in each tail: the quantile of (1 + c)/2, not of c",
                variant=lambda *a: v(*a, two_sided=False)),
        Mistake("use the confidence you are given: the quantile depends on it", variant=lambda *a: v(*a, fixed=True)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9, rtol=1e-9,
                   replaces=[(intervals, "seed_interval"), (intervals, "t_interval"), (intervals, "paired_interval"),
                             (intervals, "welch_interval")],
                   hint="mean of the seed means ± t_{(1+c)/2, n−1} s/√n, with s the sample standard deviation of "
                        "the seed means",
                   note=f"your interval agrees with mergelab's seed_interval on all {len(cases)} cases (to 1e-9)")


BOOTSTRAP_CHECK_RESAMPLES = 1_000
"""Resamples the check asks of the learner's bootstrap; its reference draws twenty times as many."""
BOOTSTRAP_TOLERANCE = 0.15
"""A bootstrap end may differ from the reference by this fraction of the reference width (the Monte Carlo
noise of both ends stays under a tenth of the width at these resamples, on every case here)."""


def _boot_means(episodes, resamples, rng, *, seeds=True, within=True, pooled=False, by_episode=False):
    """``resamples`` bootstrap means of per-seed ``episodes`` (vectorised, independent of the learner's code).

    Resample ``n`` seeds with replacement, then the episodes of each drawn seed with replacement, and
    average the drawn seeds' means; the switches give the known mistakes (``pooled``: episodes of all
    seeds resampled together; ``seeds=False``: every seed kept once; ``within=False``: episodes not
    resampled; ``by_episode``: all drawn episodes averaged together). A 0/1 seed's resampled mean is
    drawn as binomial / m, which is the same distribution.
    """
    eps = [np.asarray(e, dtype=float) for e in episodes]
    n = len(eps)

    def resampled(x, count):
        m = len(x)
        if np.all((x == 0) | (x == 1)):
            return rng.binomial(m, x.mean(), count) / m
        out, step = np.empty(count), max(1, 2_000_000 // m)
        for s in range(0, count, step):
            k = min(step, count - s)
            out[s:s + k] = x[rng.integers(0, m, (k, m))].mean(axis=1)
        return out

    if pooled:
        return resampled(np.concatenate(eps), resamples)
    pick = rng.integers(0, n, (resamples, n)) if seeds else np.broadcast_to(np.arange(n), (resamples, n))
    total, weight = np.zeros(resamples), np.zeros(resamples)
    for j, x in enumerate(eps):
        rows = np.nonzero(pick == j)[0]
        draw = resampled(x, len(rows)) if within else np.full(len(rows), x.mean())
        w = len(x) if by_episode else 1.0
        np.add.at(total, rows, draw * w)
        np.add.at(weight, rows, w)
    return total / weight


def _boot_interval(episodes, confidence, resamples, seed, *, fixed=False, percent_mixup=False, **switches):
    means = _boot_means(episodes, resamples, np.random.default_rng(seed), **switches)
    c = 0.95 if fixed else confidence
    q = np.array([(1 - c) / 2, (1 + c) / 2])
    return np.quantile(means, q / 100 if percent_mixup else q)


_BOOT_VARIANTS = {"pooled": {"pooled": True}, "within": {"seeds": False}, "seeds": {"within": False},
                  "by_episode": {"by_episode": True}, "fixed": {"fixed": True}, "percent": {"percent_mixup": True}}
"""The known mistakes of the seeds-then-episodes bootstrap, as switches of :func:`_boot_interval`."""


@named_answers
def check_seed_bootstrap(label: str, fn) -> None:
    """Exercise 04-3: ``fn(episodes, confidence, resamples, rng) -> (lo, hi)``, the seeds-then-episodes bootstrap,
    against an independent vectorised reference (to a Monte Carlo tolerance) and on cases built so that each
    known mistake shows plainly (an interval of no width where the answer has one, a shifted centre)."""
    rng = np.random.default_rng(3)
    same = (rng.random(100) < 0.75).astype(float)
    specs = [
        ("5 seeds x 1000 episodes of success, seeds a few points apart", _seed_data(rng, 5, 1000, 0.93, 0.03), 0.95),
        ("3 seeds x 100 episode costs", _seed_data(rng, 3, 100, 0.15, 0.06, "cost"), 0.95),
        ("6 seeds whose episodes are all alike within each seed",
         [np.full(50, v) for v in (0.2, 0.5, 0.9, 0.6, 0.35, 0.75)], 0.95),
        ("6 seeds holding the same episodes in another order", [rng.permutation(same) for _ in range(6)], 0.95),
        ("5 seeds x 200 episodes, confidence 0.8", _seed_data(rng, 5, 200, 0.85, 0.05), 0.8),
        ("5 seeds, four of 20 episodes and one of 2000",
         [(rng.random(m) < p).astype(float) for m, p in ((20, 0.5), (20, 0.55), (2000, 0.95), (20, 0.45), (20, 0.6))],
         0.95),
    ]
    ref_resamples = 20 * BOOTSTRAP_CHECK_RESAMPLES
    cases = []
    for k, (name, eps, c) in enumerate(specs):
        ref = _boot_interval(eps, c, ref_resamples, 100 + k)
        extra = {"episodes": eps, "confidence": c, "seed": 200 + k, "ref": ref, "width": float(ref[1] - ref[0])}
        cases.append(Case(name, (eps, c, BOOTSTRAP_CHECK_RESAMPLES, np.random.default_rng(7 + k)), extra=extra))

    def pair(got):
        try:
            arr = np.asarray(got, dtype=float)
        except Exception:  # noqa: BLE001
            return None
        return arr if arr.shape == (2,) and np.all(np.isfinite(arr)) else None

    def near(got, target, width):
        arr = pair(got)
        return arr is not None and bool(np.all(np.abs(arr - target) <= BOOTSTRAP_TOLERANCE * width + 1e-9))

    def variant(case, key):
        x = case.extra
        if key not in x:  # computed only for a failing case
            x[key] = _boot_interval(x["episodes"], x["confidence"], ref_resamples, x["seed"], **_BOOT_VARIANTS[key])
        return x[key]

    def judge(got, case):
        arr = pair(got)
        if arr is None:
            return "return a pair of finite numbers (lo, hi)"
        if arr[0] > arr[1]:
            return "lo is above hi: the lower percentile first"
        if near(arr, case.extra["ref"], case.extra["width"]):
            return None
        width = arr[1] - arr[0]
        return "not the seeds-then-episodes percentile interval: " + (
            "too narrow" if width < (1 - 2 * BOOTSTRAP_TOLERANCE) * case.extra["width"] else
            "too wide" if width > (1 + 2 * BOOTSTRAP_TOLERANCE) * case.extra["width"] else "in the wrong place")

    def spot(*keys):
        """The result is that of every mistake in ``keys`` (to the tolerance of each one's own width)."""
        def matches(got, case):
            return all(near(got, variant(case, k), float(np.diff(variant(case, k))[0])) or
                       near(got, variant(case, k), 0.2 * case.extra["width"]) for k in keys)
        return matches

    def low_corner(got, case):
        """Both ends in the far lower tail: percentiles asked for as fractions of a percent."""
        arr, ref = pair(got), case.extra["ref"]
        return arr is not None and arr[1] < ref[0] + 0.25 * case.extra["width"]

    mistakes = [
        Mistake("your interval holds only the episodes' noise: draw n seeds with replacement first, then episodes "
                "within each drawn seed", spot=spot("pooled", "within")),
        Mistake("you resampled the episodes of all seeds pooled, as if episodes were the unit: draw n seeds with "
                "replacement first, then episodes within each drawn seed", spot=spot("pooled")),
        Mistake("draw the seeds too, n of them with replacement: keeping each seed once leaves out how much the "
                "seeds differ", spot=spot("within")),
        Mistake("after drawing the seeds, resample the episodes within each drawn seed as well", spot=spot("seeds")),
        Mistake("average the drawn seeds' means (each seed counts once), not all their drawn episodes together",
                spot=spot("by_episode")),
        Mistake("use the confidence you are given: the percentiles are (1 − c)/2 and (1 + c)/2", spot=spot("fixed")),
        Mistake("np.percentile takes percents (0 to 100), np.quantile fractions",
                spot=lambda got, case: spot("percent")(got, case) or low_corner(got, case)),
    ]

    def reproducible():
        eps = specs[1][1]
        try:
            a = fn(eps, 0.95, 200, np.random.default_rng(11))
            b = fn(eps, 0.95, 200, np.random.default_rng(11))
        except Exception as err:  # noqa: BLE001 - the learner's error is a failing check
            return [f"called twice with the same generator seed, your function raised {type(err).__name__}"]
        if pair(a) is None or pair(b) is None or not np.array_equal(pair(a), pair(b)):
            return [("draw every random number from the generator rng you are given (rng.integers, rng.choice): "
                     "the same generator seed should give the same interval")]
        return []

    check_function(label, fn, cases, judge=judge, mistakes=mistakes, extra=reproducible,
                   hint="resample seeds, then episodes within each drawn seed, and take percentiles of the means",
                   note=f"your bootstrap agrees with an independent one on all {len(cases)} cases (within its Monte "
                        f"Carlo noise) and the same generator seed gives the same interval")


def _paired_variant(a, b, *, paired=True, equal_var=False, sided="less", dist="t", ddof=1, df_shift=1):
    """One-sided p of "a lower than b" over seeds, with switches for the known mistakes."""
    from scipy import stats

    a, b = np.asarray(a, float), np.asarray(b, float)
    if not paired:
        res = stats.ttest_ind(a, b, equal_var=equal_var, alternative="less" if sided == "less" else "two-sided")
        return float(res.pvalue)
    d = a - b
    n = len(d)
    t = d.mean() / (np.std(d, ddof=ddof) / math.sqrt(n))
    cdf = (lambda x: stats.norm.cdf(x)) if dist == "z" else (lambda x: stats.t.cdf(x, n - df_shift))
    if sided == "less":
        return float(cdf(t))
    if sided == "greater":
        return float(1 - cdf(t))
    return float(2 * min(cdf(t), 1 - cdf(t)))


@named_answers
def check_paired_p(label: str, fn) -> None:
    """Exercise 04-4: ``fn(a, b) -> p``, the one-sided paired t test of "a lower than b", against scipy."""
    from scipy import stats as scipy_stats

    from mergelab.core import intervals
    from mergestudy import stats

    if _outside_shortcut(label, fn, "scipy", ("ttest_rel", "ttest_1samp"),
                         "compute t from the per-seed differences and its p yourself (scipy.stats.t.cdf is fine)"):
        return
    rng = np.random.default_rng(90)

    def settings(n, effect, seed_sd=0.3, noise=0.03):
        base = 5.7 + rng.normal(0, seed_sd, n)  # each seed's own luck, shared by both settings
        return ((base + effect + rng.normal(0, noise, n)).round(4), (base + rng.normal(0, noise, n)).round(4))

    cases = []
    for name, n, effect in (("5 seeds, a lower by a little", 5, -0.05), ("3 seeds, a lower", 3, -0.08),
                            ("8 seeds, a higher", 8, 0.04), ("4 seeds, no difference", 4, 0.0),
                            ("10 seeds, a lower by very little", 10, -0.01), ("6 seeds, a higher by a lot", 6, 0.2)):
        a, b = settings(n, effect)
        cases.append(Case(name, (a, b)))

    def reference(a, b):
        return float(scipy_stats.ttest_rel(a, b, alternative="less").pvalue)

    v = _paired_variant
    unpaired = ("the same seeds were measured twice: test the mean of the per-seed differences a − b; an unpaired "
                "test leaves each seed's own luck in both sides")
    mistakes = [
        Mistake(unpaired, variant=lambda a, b: v(a, b, paired=False)),
        Mistake(unpaired, variant=lambda a, b: v(a, b, paired=False, equal_var=True)),
        Mistake("the claim has a direction: give the one-sided p, P(T ≤ t), not the two-sided one",
                variant=lambda a, b: v(a, b, sided="two")),
        Mistake("'a lower than b' is a negative mean difference a − b: its p is the lower tail, P(T ≤ t)",
                variant=lambda a, b: v(a, b, sided="greater")),
        Mistake("use Student's t with n − 1 degrees of freedom for the p, not the normal distribution",
                variant=lambda a, b: v(a, b, dist="z")),
        Mistake("the standard deviation of the differences divides by n − 1 (ddof=1)",
                variant=lambda a, b: v(a, b, ddof=0)),
        Mistake("t has n − 1 degrees of freedom here, not n", variant=lambda a, b: v(a, b, df_shift=0)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9, rtol=1e-7,
                   replaces=[(intervals, "paired_interval"), (intervals, "seed_interval"), (stats, "paired_test"),
                             (stats, "welch_test")],
                   hint="t = mean(d) / (s_d / √n) with d = a − b per seed, and p = P(T_{n−1} ≤ t)",
                   note=f"your p agrees with scipy's paired t test on all {len(cases)} cases")
