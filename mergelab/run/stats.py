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
metric and density for two methods of a results table (:func:`mergelab.run.results.results_table`).
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import Iterable, Sequence

import numpy as np

BOOTSTRAP_RESAMPLES = 10_000
"""Bootstrap resamples of a mean: percentiles at 2.5 % and 97.5 % move by well under 1 % of the width."""
_CHUNK = 1_000_000
"""Most resampled values drawn at once (bounds the memory of a bootstrap over many episodes)."""


def check_confidence(confidence: float) -> float:
    """``confidence`` as a float, if it is a number strictly between 0 and 1; else ``ValueError``."""
    ok = isinstance(confidence, (int, float)) and not isinstance(confidence, bool)
    if not ok or not math.isfinite(confidence) or not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r}; expected a number in (0, 1), e.g. 0.95")
    return float(confidence)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a rate: ``successes`` events in ``n`` independent trials.

    With :math:`\\hat p = k/n` and :math:`z` the standard normal quantile of ``(1 + confidence) / 2``,

    .. math:: \\frac{\\hat p + z^2/2n \\pm z\\sqrt{\\hat p(1-\\hat p)/n + z^2/4n^2}}{1 + z^2/n}.

    Parameters
    ----------
    successes : int
        Number of events (successful episodes, collisions), ``0 <= successes <= n``.
    n : int
        Number of trials (episodes), ``n >= 1``.
    confidence : float
        Coverage, in (0, 1).

    Returns
    -------
    (lo, hi) : tuple of float
        The interval, inside [0, 1]; ``lo`` is 0 when ``successes`` is 0 and ``hi`` is 1 when it is ``n``.

    Raises
    ------
    ValueError
        If the counts are not integers with ``0 <= successes <= n`` and ``n >= 1``, or ``confidence``
        is not in (0, 1).

    Examples
    --------
    Two collisions in 400 episodes:

    >>> lo, hi = wilson_interval(2, 400)
    >>> round(lo, 4), round(hi, 4)
    (0.0014, 0.018)
    """
    for name, v in (("successes", successes), ("n", n)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"{name}={v!r}; expected an integer")
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"successes={successes!r}, n={n!r}; expected 0 <= successes <= n and n >= 1")
    z = NormalDist().inv_cdf(0.5 + check_confidence(confidence) / 2.0)
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return float(lo), float(hi)


def bootstrap_mean_interval(values: Iterable[float], confidence: float = 0.95,
                            resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``.

    ``resamples`` times, draw ``len(values)`` values with replacement and take their mean; the
    interval is the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of those means.
    The same ``seed`` gives the same interval.

    Parameters
    ----------
    values : iterable of float
        Per-seed means (the usual case), or one seed's per-episode values; at least two, all finite.
    confidence : float
        Coverage, in (0, 1).
    resamples : int
        Bootstrap resamples, >= 1.
    seed : int
        Seed of the resampling generator (``numpy.random.default_rng``).

    Returns
    -------
    (lo, hi) : tuple of float

    Raises
    ------
    ValueError
        If there are fewer than two values (one value has no spread to resample: bootstrap that
        seed's episodes instead), a value is not finite, or an argument is out of range.

    Notes
    -----
    With five values the percentile bootstrap is somewhat narrower than its nominal coverage
    (it can only reach means of the observed values); it is still far more informative than a
    standard deviation, and it never claims more than the data hold at the extremes.
    """
    x = np.asarray(list(values), dtype=float)
    if x.ndim != 1 or len(x) < 2:
        raise ValueError(f"values has {x.size} value(s); a bootstrap of the mean needs at least 2")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"values={x.tolist()!r}; expected finite numbers")
    if isinstance(resamples, bool) or not isinstance(resamples, (int, np.integer)) or resamples < 1:
        raise ValueError(f"resamples={resamples!r}; expected an integer >= 1")
    alpha = 1.0 - check_confidence(confidence)
    rng = np.random.default_rng(seed)
    n, means, done = len(x), np.empty(int(resamples)), 0
    step = max(1, _CHUNK // n)
    while done < resamples:  # in chunks: 10 000 resamples of 2000 episodes would be 20 M draws at once
        k = min(step, int(resamples) - done)
        means[done:done + k] = x[rng.integers(0, n, size=(k, n))].mean(axis=1)
        done += k
    lo, hi = np.quantile(means, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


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
        From :func:`mergelab.run.results.results_table` (cells with ``mean``, ``lo``, ``hi``).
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


__all__ = ["BOOTSTRAP_RESAMPLES", "bootstrap_mean_interval", "check_confidence", "separability", "separated",
           "wilson_interval"]
