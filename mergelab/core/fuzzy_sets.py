"""Fuzzy sets and linguistic variables: the vocabulary of Mamdani inference (paper §III-C).

A fuzzy set assigns each crisp value a membership degree in [0, 1]; the paper's sets are
triangles (:func:`tri`) and trapezoids (:func:`trap`). A :class:`LinguisticVariable` is a named
universe with its sets ("risk" with conservative / neutral / aggressive, ...) and checks that an
input lies in its universe. :mod:`mergelab.core.fuzzy` builds the inference on these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mergelab.core.checks import is_number

__all__ = ["tri", "trap", "FuzzySet", "LinguisticVariable"]


# --------------------------------------------------------------------------- #
# 1. Membership functions
# --------------------------------------------------------------------------- #
def trap(x, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Trapezoidal membership: 0 below ``a``, rising to 1 on ``[b, c]``, 0 above ``d``.

    Degenerate shoulders are allowed: ``a == b`` gives a vertical left edge
    (membership 1 from ``a`` on), ``c == d`` a vertical right edge (1 up to and
    including ``d``). No division by zero happens in either case.

    Parameters
    ----------
    x : float or array_like
        Points at which to evaluate.
    a, b, c, d : float
        Corners with ``a <= b <= c <= d``.

    Returns
    -------
    numpy.ndarray
        Membership degrees in [0, 1], shape of ``x``.
    """
    if not a <= b <= c <= d:
        raise ValueError(f"trap corners must satisfy a <= b <= c <= d; got {(a, b, c, d)}")
    x = np.asarray(x, dtype=float)
    # A vertical edge (b == a or d == c) is a step, so no division by zero happens.
    rise = (x >= a).astype(float) if b == a else (x - a) / (b - a)
    fall = (x <= d).astype(float) if d == c else (d - x) / (d - c)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


def tri(x, a: float, b: float, c: float) -> np.ndarray:
    """Triangular membership with feet ``a``, ``c`` and peak ``b`` (``trap(x, a, b, b, c)``).

    Parameters
    ----------
    x : float or array_like
        Points at which to evaluate.
    a, b, c : float
        Left foot, peak, right foot with ``a <= b <= c``; ``a == b`` or
        ``b == c`` is a right-angled triangle (membership 1 at the peak).

    Returns
    -------
    numpy.ndarray
        Membership degrees in [0, 1], shape of ``x``.
    """
    if not a <= b <= c:
        raise ValueError(f"tri corners must satisfy a <= b <= c; got {(a, b, c)}")
    return trap(x, a, b, b, c)


_SHAPES = {"tri": 3, "trap": 4}


@dataclass(frozen=True)
class FuzzySet:
    """One linguistic value, e.g. ``FuzzySet("neutral", "tri", (25, 50, 75))``.

    Attributes
    ----------
    name : str
        The linguistic value ("small", "aggressive", ...).
    shape : str
        ``"tri"`` (3 corners) or ``"trap"`` (4 corners).
    params : tuple of float
        The corners, non-decreasing.
    """

    name: str
    shape: str
    params: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.shape not in _SHAPES:
            raise ValueError(f"FuzzySet {self.name!r}: shape must be one of {sorted(_SHAPES)}; got {self.shape!r}")
        params = tuple(float(p) for p in self.params)
        if len(params) != _SHAPES[self.shape]:
            raise ValueError(
                f"FuzzySet {self.name!r}: a {self.shape} needs {_SHAPES[self.shape]} corners; got {self.params!r}"
            )
        if any(not math.isfinite(p) for p in params) or list(params) != sorted(params):
            raise ValueError(f"FuzzySet {self.name!r}: corners must be finite and non-decreasing; got {self.params!r}")
        object.__setattr__(self, "params", params)

    def __call__(self, x) -> np.ndarray:
        """Membership degree of ``x`` in this set."""
        return tri(x, *self.params) if self.shape == "tri" else trap(x, *self.params)

    def _scalar(self, x: float) -> float:
        # Pure-Python twin of __call__ for one float: the per-episode fast path.
        p = self.params
        a, b, c, d = (p[0], p[1], p[1], p[2]) if self.shape == "tri" else p
        rise = (1.0 if x >= a else 0.0) if b == a else (x - a) / (b - a)
        fall = (1.0 if x <= d else 0.0) if d == c else (d - x) / (d - c)
        return min(max(min(rise, fall), 0.0), 1.0)


@dataclass(frozen=True)
class LinguisticVariable:
    """A named universe ``[low, high]`` and its fuzzy sets.

    Attributes
    ----------
    name : str
        Used in error messages ("risk", "density", "eta").
    low, high : float
        The universe of discourse.
    sets : tuple of FuzzySet
        The linguistic values, with distinct names, corners inside the universe.
    unit : str
        Printed after values in messages (e.g. "%").
    """

    name: str
    low: float
    high: float
    sets: tuple[FuzzySet, ...]
    unit: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "sets", tuple(self.sets))
        if not self.low < self.high:
            raise ValueError(f"variable {self.name!r}: universe needs low < high; got [{self.low}, {self.high}]")
        names = [s.name for s in self.sets]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"variable {self.name!r}: needs at least one set, with distinct names; got {names}")
        for s in self.sets:
            if s.params[0] < self.low or s.params[-1] > self.high:
                raise ValueError(
                    f"variable {self.name!r}: set {s.name!r} corners {s.params} leave the universe "
                    f"[{self.low}, {self.high}]"
                )

    @property
    def names(self) -> tuple[str, ...]:
        """The set names, in order."""
        return tuple(s.name for s in self.sets)

    def index(self, name: str) -> int:
        """Position of the set called ``name``; ``ValueError`` if there is none."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"variable {self.name!r} has no set {name!r}; its sets are {list(self.names)}") from None

    def memberships(self, x) -> np.ndarray:
        """Membership of ``x`` in every set, stacked on a new last axis (shape ``x.shape + (n_sets,)``)."""
        return np.stack([s(x) for s in self.sets], axis=-1)

    def check(self, value, label: str | None = None) -> np.ndarray:
        """Return ``value`` as a float array, or raise ``ValueError`` naming it and the universe.

        Accepts real numbers and real numeric arrays inside ``[low, high]``;
        rejects booleans, strings, ``None``, NaN and anything out of range.
        """
        label = label or self.name
        expected = f"a number in [{self.low:g}, {self.high:g}]{self.unit}"
        if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, (str, bytes)):
            raise ValueError(f"{label} must be {expected}; got {value!r}")
        try:
            arr = np.asarray(value)
        except Exception:  # ragged lists and the like
            raise ValueError(f"{label} must be {expected}; got {value!r}") from None
        if arr.dtype.kind not in "iuf":
            raise ValueError(f"{label} must be {expected}; got {value!r}")
        arr = arr.astype(float, copy=False)
        bad = ~((arr >= self.low) & (arr <= self.high))  # NaN fails both comparisons
        if bad.any():
            raise ValueError(f"{label} must be {expected}; got {arr[bad].flat[0].item()!r}")
        return arr

    def check_scalar(self, value, label: str | None = None) -> float:
        """Fast :meth:`check` for one Python or numpy real number."""
        if is_number(value):
            x = float(value)
            if self.low <= x <= self.high:
                return x
        return float(self.check(value, label))
