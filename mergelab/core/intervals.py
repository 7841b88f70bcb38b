"""Confidence intervals: the one home of every interval mergelab and its study report.

- :func:`wilson_interval`: a rate of one policy, ``k`` events in ``n`` independent episodes (the
  Wilson score interval; honest at 0 or ``n`` events, where the normal approximation collapses);
- :func:`bootstrap_mean_interval`: a percentile bootstrap of the mean of independent values;
- :func:`hierarchical_bootstrap`: the mean over training seeds of per-seed means, resampling seeds,
  then episodes within each drawn seed (the training seed is the unit of replication).
"""

from __future__ import annotations

import math
import warnings
from statistics import NormalDist
from typing import Iterable, Sequence

import numpy as np

from mergelab.core.checks import check_integer, check_number

BOOTSTRAP_RESAMPLES = 10_000
"""Bootstrap resamples of a mean: percentiles at 2.5 % and 97.5 % move by well under 1 % of the width."""
_CHUNK = 1_000_000
"""Most resampled values drawn at once (bounds the memory of a bootstrap over many episodes)."""
HIERARCHICAL = "hierarchical bootstrap (seeds, then episodes within each seed)"
ONE_SEED = "bootstrap over episodes (one seed: evaluation noise only)"
"""The interval of a :func:`hierarchical_bootstrap` over several seeds, and over one."""


def check_confidence(confidence: float) -> float:
    """``confidence`` as a float, if it is a number strictly between 0 and 1; else ``ValueError``."""
    return check_number("confidence", confidence, 0.0, 1.0, open_low=True, open_high=True,
                        expected="a number in (0, 1), e.g. 0.95")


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
    check_integer("successes", successes)
    check_integer("n", n)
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
    resamples = check_integer("resamples", resamples, 1)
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


def hierarchical_resamples(series: Sequence[tuple[np.ndarray, np.ndarray]], resamples: int,
                           rng: np.random.Generator) -> np.ndarray:
    """``resamples`` hierarchical resamples of ``k`` aligned statistics (the engine of :func:`hierarchical_bootstrap`,
    and of paired differences: two statistics that share seeds and episode indices).

    ``series`` holds per training seed ``(values, weights)``, each of shape ``(k, n_episodes)``: ``k``
    statistics that share episode indices (two levels of a paired design, or one). A resample draws the
    seeds with replacement, then that many episodes with replacement within each drawn seed; a seed's
    statistic is ``sum(w v) / sum(w)`` over its drawn episodes (``w`` 1 for every episode, or 1 for the
    successful ones), the resample's the mean over its drawn seeds. Returns shape ``(resamples, k)``,
    NaN where no drawn episode had weight.
    """
    n_seeds, k = len(series), series[0][0].shape[0]
    # one seed: there is no spread over seeds to resample, only its episodes
    choice = np.zeros((resamples, 1), int) if n_seeds == 1 else rng.integers(0, n_seeds, (resamples, n_seeds))
    stats = np.full((resamples, choice.shape[1], k), np.nan)
    for s, (v, w) in enumerate(series):
        rows, cols = np.nonzero(choice == s)
        n = v.shape[1]
        wv, step = np.where(w > 0, v * w, 0.0), max(1, _CHUNK // n)
        for start in range(0, len(rows), step):
            r, c = rows[start:start + step], cols[start:start + step]
            idx = rng.integers(0, n, (len(r), n))
            sw, swv = w[:, idx].sum(axis=-1), wv[:, idx].sum(axis=-1)  # (k, len(r))
            with np.errstate(invalid="ignore", divide="ignore"):
                stats[r, c, :] = (swv / np.where(sw > 0, sw, np.nan)).T
    with warnings.catch_warnings():  # "mean of empty slice": a resample without a weighted episode is NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(stats, axis=1)


def percentile_interval(draws: np.ndarray, confidence: float) -> tuple[float | None, float | None]:
    """The ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of the finite ``draws`` (None if none)."""
    draws = draws[np.isfinite(draws)]
    if not draws.size:
        return None, None
    alpha = 1.0 - confidence
    lo, hi = np.quantile(draws, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def _series(groups, weights) -> list[tuple[np.ndarray, np.ndarray]]:
    """``groups`` (and ``weights``) as the ``(values, weights)`` of :func:`_resampled_means`, checked."""
    groups = [np.asarray(g, dtype=float) for g in groups]
    weights = [np.ones_like(g) for g in groups] if weights is None else [np.asarray(w, float) for w in weights]
    if not groups:
        raise ValueError("groups is empty; expected one array of per-episode values per training seed")
    if len(weights) != len(groups) or any(w.shape != g.shape for w, g in zip(weights, groups)):
        raise ValueError("weights: expected one array per group, each of its group's shape")
    for i, (g, w) in enumerate(zip(groups, weights)):
        if g.ndim != 1 or g.size == 0:
            raise ValueError(f"groups[{i}] has shape {g.shape}; expected a non-empty 1-D array of values")
        if not np.all(np.isfinite(g[w > 0])) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"groups[{i}]: expected finite values (where weighted) and finite weights >= 0")
    if sum(int(np.sum(w > 0)) for w in weights) < 2:
        raise ValueError("groups hold fewer than 2 weighted values; a bootstrap of the mean needs at least 2")
    return [(g[None, :], w[None, :]) for g, w in zip(groups, weights)]


def _resamples(resamples) -> int:
    return check_integer("resamples", resamples, 1)


def hierarchical_bootstrap(groups: Sequence[Sequence[float]], confidence: float = 0.95,
                           resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0,
                           weights: Sequence[Sequence[float]] | None = None) -> tuple[float, float]:
    """Percentile interval of a mean over training seeds of per-seed means, resampling both levels.

    Each resample draws ``len(groups)`` seeds with replacement, then, within each drawn seed, as many
    episodes as it has with replacement; its statistic is the mean over the drawn seeds of each one's
    (weighted) mean. With one group only the episodes are resampled (evaluation noise only).

    Parameters
    ----------
    groups : sequence of sequences of float
        Per training seed, its per-episode values (e.g. episode costs).
    confidence : float
        Coverage, in (0, 1).
    resamples : int
        Bootstrap resamples, >= 1.
    seed : int
        Seed of the resampling generator: the same seed gives the same interval.
    weights : sequence of sequences of float, optional
        Per-episode weights of each group (1 for the episodes that count, 0 for the others: e.g. the
        successful episodes of a mean time to merge); default all 1.

    Returns
    -------
    (lo, hi) : tuple of float

    Raises
    ------
    ValueError
        If there is no group, a group is empty, fewer than two values count, or an argument is out of range.

    Examples
    --------
    >>> lo, hi = hierarchical_bootstrap([[0.0, 1.0] * 50, [1.0, 2.0] * 50], resamples=2000)
    >>> lo < 1.0 < hi
    True
    """
    confidence, resamples = check_confidence(confidence), _resamples(resamples)
    draws = hierarchical_resamples(_series(groups, weights), resamples, np.random.default_rng(seed))[:, 0]
    lo, hi = percentile_interval(draws, confidence)
    return float(lo), float(hi)


__all__ = ["BOOTSTRAP_RESAMPLES", "HIERARCHICAL", "ONE_SEED", "bootstrap_mean_interval", "check_confidence",
           "hierarchical_bootstrap", "hierarchical_resamples", "percentile_interval", "wilson_interval"]
