"""Intervals for few-seed results: what a table of five seeds and 400 episodes can and cannot tell apart.

A reinforcement-learning result is a handful of training seeds, each evaluated on a few hundred
episodes. A mean with a sample standard deviation over five seeds says little about how far the
true value may lie, and nothing when there is one seed. Following the practice that ``rliable``
(Agarwal et al., 2021, "Deep RL at the edge of the statistical precipice") recommends, every
cell of ``mergelab table`` carries a confidence interval instead:

- **rates** (success, collision) count events over all episodes of all seeds: the Wilson score
  interval (:func:`wilson_interval`) of ``k`` events in ``n`` episodes. It stays inside [0, 1]
  and is honest at 0 or ``n`` events, where the normal approximation collapses to a point;
- **means** (cost, time) are per-seed means: a percentile bootstrap of their mean over seeds
  (:func:`bootstrap_mean_interval`). With one seed (or one run of a hand-written driver) there is
  no spread over seeds to resample; the caller then bootstraps that seed's per-episode values,
  which measures the evaluation noise only, and says so.

Two cells are called *separated* when their intervals do not overlap (:func:`separated`). This is
conservative: two overlapping 95 % intervals can still belong to different values, but two
separated ones are different at least at that confidence. :func:`separability` lists it per
metric and density for two methods of a results table (:func:`mergestudy.tables.results_table.results_table`).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from mergelab.core.intervals import (BOOTSTRAP_RESAMPLES, HIERARCHICAL, ONE_SEED, bootstrap_mean_interval,
                                     check_confidence, hierarchical_bootstrap, hierarchical_resamples,
                                     percentile_interval, wilson_interval)


def separated(a_interval: Sequence[float | None] | None, b_interval: Sequence[float | None] | None) -> bool:
    """Whether two intervals ``(lo, hi)`` do not overlap (touching ends overlap).

    A missing interval (``None``, or ``None`` ends) separates nothing: ``False``.

    Examples
    --------
    >>> separated((0.0, 0.01), (0.02, 0.05)), separated((0.0, 0.03), (0.02, 0.05))
    (True, False)
    """
    if a_interval is None or b_interval is None or None in tuple(a_interval) or None in tuple(b_interval):
        return False
    (alo, ahi), (blo, bhi) = a_interval, b_interval
    return bool(ahi < blo or bhi < alo)


def separability(table: dict, method_a: str, method_b: str,
                 densities: Iterable[str] | None = None) -> list[dict]:
    """For two methods of a results table, whether each metric at each density is separated.

    Parameters
    ----------
    table : dict
        From :func:`mergestudy.tables.results_table.results_table` (cells with ``mean``, ``lo``, ``hi``).
    method_a, method_b : str
        Method names of two of its rows.
    densities : iterable of str, optional
        Densities to list (default: the table's).

    Returns
    -------
    list of dict
        One per (metric, density), in the table's order: ``{"metric", "density", "a": (mean, lo, hi),
        "b": (mean, lo, hi), "separated": bool, "lower": method_a | method_b | None}``; ``lower`` names
        the method with the lower interval where they are separated.

    Raises
    ------
    ValueError
        If a method or a density is not in the table.
    """
    rows = {r["method"]: r for r in table["methods"]}
    for m in (method_a, method_b):
        if m not in rows:
            raise ValueError(f"method={m!r}; expected one of the table's methods {list(rows)}")
    densities = list(table["densities"] if densities is None else densities)
    for d in densities:
        if d not in table["densities"]:
            raise ValueError(f"density={d!r}; expected one of the table's densities {table['densities']}")
    out = []
    for metric in table["metrics"]:
        for d in densities:
            ca, cb = rows[method_a]["cells"][metric][d], rows[method_b]["cells"][metric][d]
            ia, ib = (ca["lo"], ca["hi"]), (cb["lo"], cb["hi"])
            sep = separated(ia, ib)
            lower = None if not sep else (method_a if ca["hi"] < cb["lo"] else method_b)
            out.append({"metric": metric, "density": d, "a": (ca["mean"], *ia), "b": (cb["mean"], *ib),
                        "separated": sep, "lower": lower})
    return out


# ---------------------------------------------------------------- seeds, then episodes
def seeds_to_separate(a: Sequence[float], b: Sequence[float], difference: float | None = None,
                      confidence: float = 0.95, paired: bool = False, most: int = 10_000) -> int | None:
    """Training seeds per level for a difference between two levels' means over seeds to clear its interval.

    ``a`` and ``b`` are two levels' per-seed means (e.g. each seed's mean time to merge). Their spread
    between seeds is taken as it is measured here, and the answer is the smallest ``n`` for which the
    Student-t ``confidence`` half-width of a difference of means over ``n`` seeds per level falls below
    ``|difference|`` (default: the observed difference of the means). Independent levels use the pooled
    standard deviation, ``t(2n - 2) s sqrt(2 / n)``; ``paired`` levels (the same seeds, e.g. one
    risk-conditioned policy asked at two risks) the spread of the per-seed differences,
    ``t(n - 1) s_d / sqrt(n)``. At that ``n`` a true difference of that size lies outside 0's side of
    its interval about half the time; 80 % power needs about twice as many seeds.

    Parameters
    ----------
    a, b : sequences of float
        Per-seed values of the two levels, two or more each (equally many and in seed order if paired).
    difference : float, optional
        The difference to resolve; default ``mean(a) - mean(b)``.
    confidence : float
        Coverage, in (0, 1).
    paired : bool
        Whether ``a[i]`` and ``b[i]`` come from the same seed.
    most : int
        Largest answer searched; beyond it ``None`` (no practical number of seeds).

    Returns
    -------
    int or None
        Seeds per level (at least 2), or ``None`` when more than ``most`` would be needed or the
        difference is 0.

    Raises
    ------
    ValueError
        If a level has fewer than two values, paired levels differ in length, or an argument is out of range.

    Examples
    --------
    >>> seeds_to_separate([5.73, 5.85, 5.68], [5.62, 5.77, 5.87], difference=0.10)
    11
    """
    from scipy.stats import t as student_t

    confidence = check_confidence(confidence)
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if xa.ndim != 1 or xb.ndim != 1 or len(xa) < 2 or len(xb) < 2:
        raise ValueError(f"seeds_to_separate: each level needs two or more per-seed values, got {len(xa)} and "
                         f"{len(xb)}")
    if paired and len(xa) != len(xb):
        raise ValueError(f"seeds_to_separate: paired levels need as many seeds, got {len(xa)} and {len(xb)}")
    if isinstance(most, bool) or not isinstance(most, (int, np.integer)) or most < 2:
        raise ValueError(f"most={most!r}; expected an integer >= 2")
    delta = abs(float(np.mean(xa) - np.mean(xb)) if difference is None else float(difference))
    if not math.isfinite(delta):
        raise ValueError(f"difference={difference!r}; expected a finite number")
    if paired:
        spread = float(np.std(xa - xb, ddof=1))
        half = lambda n: student_t.ppf(0.5 + confidence / 2, n - 1) * spread / math.sqrt(n)  # noqa: E731
    else:
        spread = math.sqrt(((len(xa) - 1) * np.var(xa, ddof=1) + (len(xb) - 1) * np.var(xb, ddof=1))
                           / (len(xa) + len(xb) - 2))
        half = lambda n: student_t.ppf(0.5 + confidence / 2, 2 * n - 2) * spread * math.sqrt(2 / n)  # noqa: E731
    if delta == 0.0:
        return None
    if half(most) >= delta:
        return None
    lo, hi = 2, most  # half(n) falls with n: bisect for the first n with half(n) < delta
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if half(mid) < delta else (mid + 1, hi)
    return lo


__all__ = ["BOOTSTRAP_RESAMPLES", "HIERARCHICAL", "ONE_SEED", "bootstrap_mean_interval", "check_confidence",
           "hierarchical_bootstrap", "hierarchical_resamples", "percentile_interval", "seeds_to_separate",
           "separability", "separated", "wilson_interval"]
