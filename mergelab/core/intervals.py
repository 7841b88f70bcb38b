"""Confidence intervals: the one home of every interval mergelab and its study report.

A result of reinforcement learning is a handful of training runs, each evaluated on a few hundred
episodes. Two training runs of one method differ far more than two evaluations of one policy do, so
the **training seed is the unit of replication**: a number that summarises several runs (a table
cell, a figure's band, a row of the dial or of the cost-limit study) carries an interval over its
runs' per-seed values, and only a number that measures one policy carries an interval over episodes.

- :func:`seed_interval` (and :func:`t_interval`, the same over many columns at once): the Student t
  interval of a mean over seeds, ``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` over the ``n`` per-seed
  values, clipped to the values the quantity can take (a rate to [0, 1], a cost to ≥ 0). It is the
  interval of every summary of several training runs. Of the intervals tried on runs spread as ours
  (:func:`mergestudy.stats.interval_coverage`), it comes closest to its nominal coverage at three to
  five seeds; it is exact arithmetic (no resampling, so no generator seed to report) and it reads
  the same per-seed values as the seed-level tests of :mod:`mergestudy.stats`, so an interval and a
  test never disagree about what was measured. It assumes the seed means are roughly normal: a
  method whose seeds split into learners and non-learners (SACD-λ-M) gets a wide interval, and an
  honest one;
- :func:`welch_interval`, :func:`paired_interval`: the t interval of a difference of two means over
  seeds, for independent runs (Welch–Satterthwaite degrees of freedom) and for the same seeds
  measured twice (a t interval of the per-seed differences);
- :func:`variance_ratio_interval`: the F interval of the ratio of two groups' variances over seeds (is
  one setting's spread between seeds larger than another's?);
- :func:`wilson_interval`: a rate of **one** policy, ``k`` events in ``n`` independent episodes (the
  Wilson score interval; honest at 0 or ``n`` events, where the normal approximation collapses):
  one committed policy's evaluation, or the states of Theorem 1's check;
- :func:`bootstrap_mean_interval`, :func:`bootstrap_difference_interval`: a percentile bootstrap of
  the mean (or of a difference of means) of **one** policy's per-episode values, for a mean where
  there is one training run (or a hand-written driver's one run): the evaluation noise of that
  policy only, which its label says.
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
OVER_SEEDS = "Student t over seed means"
"""The label of an interval over training seeds (:func:`seed_interval`, :func:`welch_interval`, :func:`paired_interval`)."""
ONE_SEED = "bootstrap over episodes (one seed: evaluation noise only)"
ONE_SEED_WILSON = "wilson over episodes (one seed: evaluation noise only)"
"""The labels of the interval of one policy's mean and of one policy's rate, where there is one training run."""


def check_confidence(confidence: float) -> float:
    """``confidence`` as a float, if it is a number strictly between 0 and 1; else ``ValueError``."""
    return check_number("confidence", confidence, 0.0, 1.0, open_low=True, open_high=True,
                        expected="a number in (0, 1), e.g. 0.95")


def _clip(lo: float, hi: float, bounds: tuple[float | None, float | None]) -> tuple[float, float]:
    low, high = bounds
    if low is not None:
        lo, hi = max(lo, low), max(hi, low)
    if high is not None:
        lo, hi = min(lo, high), min(hi, high)
    return float(lo), float(hi)


def _values(name: str, values, least: int, needs: str = "an interval over seeds needs") -> np.ndarray:
    x = np.asarray(list(values), dtype=float)
    if x.ndim != 1 or len(x) < least:
        raise ValueError(f"{name} has {x.size} value(s); {needs} at least {least}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}={x.tolist()!r}; expected finite numbers")
    return x


# ---------------------------------------------------------------- over training seeds
def t_interval(samples: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean and Student-t interval of the mean over axis 0 (seeds), column by column, ignoring NaN.

    ``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` with ``s`` the sample standard deviation of the ``n`` seeds
    with a value; the bounds are NaN where ``n < 2``. (A training curve's band: one column per log row.)

    Returns
    -------
    mean, lower, upper, n : arrays over axis 1.
    """
    from scipy import stats

    confidence = check_confidence(confidence)
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    n = np.sum(~np.isnan(x), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a column without two values: NaN, as documented
        mean = np.nanmean(x, axis=0)
        sd = np.nanstd(x, axis=0, ddof=1)
        half = np.where(n >= 2, stats.t.ppf((1 + confidence) / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(n), np.nan)
    return mean, mean - half, mean + half, n


def seed_interval(values: Iterable[float], confidence: float = 0.95,
                  bounds: tuple[float | None, float | None] = (None, None)) -> tuple[float, float]:
    """The Student t interval of the mean of per-seed values, clipped to ``bounds``.

    .. math:: \\bar x \\pm t_{(1+c)/2,\\,n-1}\\, s/\\sqrt n, \\qquad s^2 = \\tfrac{1}{n-1}\\sum_i (x_i - \\bar x)^2.

    Parameters
    ----------
    values : iterable of float
        One value per training seed (its success rate, mean cost, mean time to merge, ...), at least two.
    confidence : float
        Coverage, in (0, 1).
    bounds : (low, high)
        The values the quantity can take (``None``: no bound), e.g. ``(0, 100)`` for a success rate in %,
        ``(0, None)`` for a cost; the interval is clipped to them.

    Returns
    -------
    (lo, hi) : tuple of float

    Raises
    ------
    ValueError
        If there are fewer than two values (one seed has no spread over seeds: give that policy's
        evaluation-noise interval instead, :func:`wilson_interval` or :func:`bootstrap_mean_interval`),
        a value is not finite, or ``confidence`` is not in (0, 1).

    Examples
    --------
    SACD-λ-M's success at medium density, five seeds of which two learn nothing:

    >>> seed_interval([5.5, 0.0, 98.25, 99.25, 68.0], bounds=(0, 100))
    (0.0, 100.0)
    >>> tuple(round(v, 2) for v in seed_interval([99.75, 99.25, 100.0, 96.0, 99.5], bounds=(0, 100)))
    (96.86, 100.0)
    """
    from scipy import stats

    confidence = check_confidence(confidence)
    x = _values("values", values, 2)
    half = float(stats.t.ppf((1 + confidence) / 2, len(x) - 1)) * float(np.std(x, ddof=1)) / math.sqrt(len(x))
    return _clip(float(x.mean()) - half, float(x.mean()) + half, bounds)


def welch_interval(a: Iterable[float], b: Iterable[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """``(difference, lo, hi)``: ``mean(a) - mean(b)`` of two independent sets of per-seed values with its
    Welch t interval (``se² = s_a²/n_a + s_b²/n_b``, Welch–Satterthwaite degrees of freedom).

    Raises
    ------
    ValueError
        If a side has fewer than two values, a value is not finite, or ``confidence`` is not in (0, 1).
    """
    from scipy import stats

    confidence = check_confidence(confidence)
    xa, xb = _values("a", a, 2), _values("b", b, 2)
    va, vb = np.var(xa, ddof=1) / len(xa), np.var(xb, ddof=1) / len(xb)
    diff, se = float(xa.mean() - xb.mean()), math.sqrt(va + vb)
    if se == 0.0:
        return diff, diff, diff
    df = (va + vb) ** 2 / (va ** 2 / (len(xa) - 1) + vb ** 2 / (len(xb) - 1))
    half = float(stats.t.ppf((1 + confidence) / 2, df)) * se
    return diff, diff - half, diff + half


def paired_interval(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """``(difference, lo, hi)``: the mean of the per-seed differences ``a[i] - b[i]`` (the same seeds
    measured twice) with the t interval of that mean (:func:`seed_interval` of the differences).

    Raises
    ------
    ValueError
        If the two differ in length, have fewer than two seeds, or hold a value that is not finite.
    """
    xa, xb = _values("a", a, 2), _values("b", b, 2)
    if len(xa) != len(xb):
        raise ValueError(f"a has {len(xa)} and b {len(xb)} values; paired values need one pair per seed")
    d = xa - xb
    lo, hi = seed_interval(d, confidence)
    return float(d.mean()), lo, hi


def variance_ratio_interval(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """``(ratio, lo, hi)``: the ratio of the sample variances of ``a`` and ``b`` (two groups' per-seed values)
    and its F interval (it assumes normal values; five seeds a side separate only a ratio of about ten).

    Raises
    ------
    ValueError
        If either has fewer than two values or ``b`` has no spread.
    """
    from scipy import stats

    if len(a) < 2 or len(b) < 2:
        raise ValueError(f"{len(a)} and {len(b)} values; a variance ratio needs at least 2 on each side")
    va, vb = float(np.var(a, ddof=1)), float(np.var(b, ddof=1))
    if vb == 0:
        raise ValueError("the second sample has no spread; its variance cannot divide")
    alpha, r = 1.0 - check_confidence(confidence), va / vb
    fa, fb = len(a) - 1, len(b) - 1
    return r, r / float(stats.f.ppf(1 - alpha / 2, fa, fb)), r / float(stats.f.ppf(alpha / 2, fa, fb))


# ---------------------------------------------------------------- one policy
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


def _resamples(resamples) -> int:
    return check_integer("resamples", resamples, 1)


def _resampled_means(x: np.ndarray, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """``resamples`` means of each row of ``x`` (shape ``(k, n)``: ``k`` statistics sharing episode indices),
    the same ``n`` indices drawn with replacement for every row, NaN ignored (NaN where a resample drew no
    counted value); shape ``(resamples, k)``."""
    n, out, done = x.shape[1], np.empty((resamples, x.shape[0])), 0
    step = max(1, _CHUNK // n)
    while done < resamples:  # in chunks: 10 000 resamples of 2000 episodes would be 20 M draws at once
        k = min(step, resamples - done)
        idx = rng.integers(0, n, size=(k, n))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a resample without a counted value: NaN
            out[done:done + k] = np.nanmean(x[:, idx], axis=2).T
        done += k
    return out


def _percentiles(draws: np.ndarray, confidence: float) -> tuple[float, float]:
    draws = draws[np.isfinite(draws)]
    alpha = 1.0 - confidence
    lo, hi = np.quantile(draws, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)


def bootstrap_mean_interval(values: Iterable[float], confidence: float = 0.95,
                            resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of one policy's per-episode ``values``.

    ``resamples`` times, draw ``len(values)`` values with replacement and take their mean; the
    interval is the ``(1 - confidence) / 2`` and ``(1 + confidence) / 2`` quantiles of those means.
    The same ``seed`` gives the same interval. Over training seeds, use :func:`seed_interval`: five
    values give a percentile bootstrap only a handful of distinct means, and it is too narrow.

    Parameters
    ----------
    values : iterable of float
        One policy's per-episode values (costs, times to merge of its successful episodes); at least two,
        all finite.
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
        If there are fewer than two values, a value is not finite, or an argument is out of range.
    """
    x = _values("values", values, 2, "a bootstrap of the mean needs")
    resamples, confidence = _resamples(resamples), check_confidence(confidence)
    return _percentiles(_resampled_means(x[None, :], resamples, np.random.default_rng(seed))[:, 0], confidence)


def bootstrap_difference_interval(a: Iterable[float], b: Iterable[float], paired: bool = False,
                                  confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                                  seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``mean(a) - mean(b)``, ``a`` and ``b`` one policy's (or two
    policies') per-episode values, NaN where an episode does not count (a failed episode's time to merge).

    ``paired``: ``a[i]`` and ``b[i]`` come from the same scene (one network asked at two risks), and each
    resample draws the same episode indices for both; otherwise each side is resampled on its own.

    Raises
    ------
    ValueError
        If a side has fewer than two counted values, paired sides differ in length, or an argument is out
        of range.
    """
    xa, xb = np.asarray(list(a), dtype=float), np.asarray(list(b), dtype=float)
    for name, x in (("a", xa), ("b", xb)):
        if x.ndim != 1 or int(np.sum(np.isfinite(x))) < 2:
            raise ValueError(f"{name} has {int(np.sum(np.isfinite(x)))} counted value(s); expected at least 2")
    if paired and len(xa) != len(xb):
        raise ValueError(f"paired: a has {len(xa)} and b {len(xb)} episodes; expected one pair per scene")
    resamples, confidence = _resamples(resamples), check_confidence(confidence)
    rng = np.random.default_rng(seed)
    if paired:  # the same drawn scenes for both sides
        both = _resampled_means(np.vstack([xa, xb]), resamples, rng)
        ma, mb = both[:, 0], both[:, 1]
    else:
        ma, mb = (_resampled_means(x[None, :], resamples, rng)[:, 0] for x in (xa, xb))
    return _percentiles(ma - mb, confidence)


__all__ = ["BOOTSTRAP_RESAMPLES", "ONE_SEED", "ONE_SEED_WILSON", "OVER_SEEDS", "bootstrap_difference_interval",
           "bootstrap_mean_interval", "check_confidence", "paired_interval", "seed_interval", "t_interval",
           "variance_ratio_interval", "welch_interval", "wilson_interval"]
