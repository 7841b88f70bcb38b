"""Comparisons for few-seed results: tests over training seeds, Holm's correction, power, and how well an
interval covers.

A reinforcement-learning result is a handful of training seeds, each evaluated on a few hundred
episodes, and two training runs of one method differ far more than two evaluations of one policy.
So, following the practice that ``rliable`` (Agarwal et al., 2021, "Deep RL at the edge of the
statistical precipice") recommends, every summary of several runs is read with the **training seed as
the unit of replication**: its interval is the Student t interval over the per-seed values
(:func:`mergelab.core.intervals.seed_interval`), and a claim that one method is better than another is

- a **seed-level test**, Welch's t test on the two methods' per-seed values, one-sided in the claim's
  direction (:func:`welch_test`); where the same seeds are measured twice (one policy at two densities,
  one network at two risks) the paired t test of the per-seed differences (:func:`paired_test`). Welch,
  not an exact permutation test: with three seeds a side the permutation test's smallest one-sided p is
  1/20 = 0.05, so it could never decide a three-seed comparison, let alone after a correction for many
  checks; Welch's test reads the same seed means and the same t distribution as the intervals, and
  does not assume two methods spread alike (SACD-λ-M's seeds spread several hundred times as much as
  SACD-λ-TM's). Its assumption, roughly normal seed means, is the interval's too;
- read both **per check** (p ≤ 0.05) and after **Holm's correction** over the family of the paper's
  claims (:func:`holm`), which bounds the chance of any false *holds* in the family at 5 %.

Where one side is a single run (a hand-written driver, or a method with one training seed), its mean's
variance is its evaluation noise, the per-episode variance over its episodes (:func:`welch_test` with
``b_sd`` and ``b_n``): it has no training seed to vary.

Two more tests serve the studies: :func:`variance_ratio_test` (is one group's spread between seeds larger
than another's? the F test) and, for the confirmatory analysis of a preregistered experiment,
:func:`paired_test` with :func:`holm`.

Before more seeds are trained, :func:`t_test_power` and :func:`seeds_for_power` say what the seed-level
test could see: its power for a stated smallest effect of interest at the spread between seeds measured,
and the seeds that would give 80 % power. :func:`interval_coverage` simulates runs spread as ours and
says how often an interval covers the truth. Two intervals that do not overlap are *separated*
(:func:`separated`, :func:`separability`): a conservative reading of a difference, used to decide a
*fails* (separated the other way), never a *holds* alone.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from mergelab.core.intervals import (BOOTSTRAP_RESAMPLES, ONE_SEED, ONE_SEED_WILSON, OVER_SEEDS,
                                     bootstrap_difference_interval, bootstrap_mean_interval, check_confidence,
                                     paired_interval, seed_interval, t_interval, variance_ratio_interval,
                                     welch_interval, wilson_interval)

ALPHA = 0.05
"""Level of every seed-level test, per check and family-wise (Holm)."""
BOUNDS = {"success_rate": (0.0, 100.0), "collision_rate": (0.0, 1.0), "average_cost": (0.0, None),
          "success": (0.0, 100.0), "cost": (0.0, None), "crash": (0.0, 1.0)}
"""Where a metric's value can lie (success in %, collisions and crashes as fractions, cost ≥ 0): every
interval over seeds is clipped to it. Times and returns have no bound."""
SMALLEST_EFFECTS = {"time_to_merge": 0.1, "cost": 0.005, "success": 1.0}
"""Smallest effects of interest for a power statement: 0.1 s of time to merge (about a sixth of what the
scripted gap driver's careful-to-loose frontier spans), 0.005 of episode cost (one episode in a hundred
taking the 0.5 cost of a rule break) and 1 percentage point of success."""
ALTERNATIVES = ("greater", "less")


def check_alternative(alternative) -> str:
    """``alternative`` if it is ``"greater"`` or ``"less"``; else ``ValueError``."""
    if alternative not in ALTERNATIVES:
        raise ValueError(f"alternative={alternative!r}; expected 'greater' or 'less'")
    return alternative


# ---------------------------------------------------------------- intervals read two at a time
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


# ---------------------------------------------------------------- seed-level tests
@dataclass(frozen=True)
class SeedTest:
    """A one-sided seed-level test of ``mean(a) - mean(b)``.

    Attributes
    ----------
    difference : float — ``mean(a) - mean(b)``.
    statistic, df : float — the t statistic and its degrees of freedom (Welch–Satterthwaite, or pairs − 1).
    p : float — one-sided p in the direction ``alternative`` (``"greater"``: ``a`` higher).
    alternative, test : str — the direction, and ``"welch"`` or ``"paired"``.
    """

    difference: float
    statistic: float
    df: float
    p: float
    alternative: str
    test: str


def _no_spread(difference: float, alternative: str) -> float:
    """p of two samples without spread: decided by the sign alone (0 in the claimed direction, else 1)."""
    return 0.0 if (difference > 0 if alternative == "greater" else difference < 0) else 1.0


def _side(name: str, x, sd, n) -> tuple[float, float, int]:
    """``(mean, standard deviation, count)`` of one side of :func:`welch_test`: over its per-seed values, or,
    for one run given with ``sd`` and ``n``, over that run's episodes."""
    x = np.asarray(list(x), dtype=float)
    if sd is None:
        if x.ndim != 1 or len(x) < 2 or not np.all(np.isfinite(x)):
            raise ValueError(f"{name}={x.tolist()!r}; expected two or more finite per-seed values (or one run's "
                             f"value with {name}_sd and {name}_n)")
        return float(x.mean()), float(np.std(x, ddof=1)), len(x)
    if x.shape != (1,) or not np.isfinite(x[0]) or isinstance(n, bool) or not isinstance(n, (int, np.integer)) \
            or n < 2 or not math.isfinite(sd) or sd < 0:
        raise ValueError(f"{name}={x.tolist()!r}, {name}_sd={sd!r}, {name}_n={n!r}: one run's mean with the standard "
                         "deviation (>= 0) of its episodes and their number (>= 2)")
    return float(x[0]), float(sd), int(n)


def welch_test(a: Iterable[float], b: Iterable[float], alternative: str = "greater",
               a_sd: float | None = None, a_n: int | None = None,
               b_sd: float | None = None, b_n: int | None = None) -> SeedTest:
    """Welch's t test of ``mean(a) - mean(b)`` on per-seed values, one-sided (as ``scipy.stats.ttest_ind``
    with ``equal_var=False``).

    Parameters
    ----------
    a, b : iterables of float
        Each side's per-seed values (success %, mean cost, ...), two or more; or one run's single value,
        given with its ``_sd`` and ``_n``.
    alternative : str
        ``"greater"`` (the claim: ``a`` higher) or ``"less"``.
    a_sd, a_n, b_sd, b_n : float, int, optional
        For a side of one run (a hand-written driver, or one training seed): the standard deviation of its
        per-episode values and their number, so that its mean's variance is its evaluation noise,
        ``sd² / n`` (it has no training seed to vary).

    Returns
    -------
    SeedTest
        Two sides without any spread are decided by the sign of the difference (p 0 or 1).

    Raises
    ------
    ValueError
        If a side has too few values, a value is not finite, or ``alternative`` is neither direction.

    Examples
    --------
    SACD-λ-TM against SACD, success % at high density, five seeds each (one SACD seed at 79.75 %):

    >>> round(welch_test([100.0, 100.0, 100.0, 98.5, 98.5], [99.75, 100.0, 79.75, 100.0, 99.25]).p, 2)
    0.21
    """
    from scipy import stats

    alternative = check_alternative(alternative)
    (ma, sa, na), (mb, sb, nb) = _side("a", a, a_sd, a_n), _side("b", b, b_sd, b_n)
    diff = ma - mb
    va, vb = sa * sa / na, sb * sb / nb
    if va + vb == 0.0:
        return SeedTest(diff, math.copysign(math.inf, diff) if diff else 0.0, float(na + nb - 2),
                        _no_spread(diff, alternative), alternative, "welch")
    with warnings.catch_warnings():  # spreads nearly 0: scipy warns of precision, the p stands
        warnings.simplefilter("ignore", RuntimeWarning)
        res = stats.ttest_ind_from_stats(ma, sa, na, mb, sb, nb, equal_var=False, alternative=alternative)
    df = (va + vb) ** 2 / ((va ** 2 / (na - 1) if va else 0.0) + (vb ** 2 / (nb - 1) if vb else 0.0))
    return SeedTest(diff, float(res.statistic), float(df), float(res.pvalue), alternative, "welch")


@dataclass(frozen=True)
class PairedTest:
    """A paired seed-level test: two conditions measured on the same training seeds.

    Attributes
    ----------
    differences : tuple of float — per seed, ``a[i] - b[i]``.
    mean : float — their mean.
    lo, hi : float — the two-sided ``confidence`` t interval of that mean.
    bound : float — the one-sided ``confidence`` bound in the direction of ``alternative`` (an upper bound
        for ``"less"``, a lower bound for ``"greater"``): the claim holds at that level when it lies on the
        claimed side of 0.
    statistic, df, p : float — the t statistic, seeds − 1, and the one-sided p.
    alternative : str — ``"less"`` (the claim: ``a`` lower) or ``"greater"``.
    """

    differences: tuple[float, ...]
    mean: float
    lo: float
    hi: float
    bound: float
    statistic: float
    df: float
    p: float
    alternative: str


def paired_test(a: Sequence[float], b: Sequence[float], alternative: str = "less",
                confidence: float = 0.95) -> PairedTest:
    """The paired t test of per-seed values of two conditions on the same seeds (``scipy.stats.ttest_rel``).

    Parameters
    ----------
    a, b : sequences of float
        Per-seed values of the two conditions, in the same seed order (``a[i]`` and ``b[i]`` from seed
        ``i``), two or more seeds.
    alternative : str
        ``"less"`` (the claim: ``a`` lower than ``b``) or ``"greater"``.
    confidence : float
        Coverage of the interval and of the one-sided bound, in (0, 1).

    Returns
    -------
    PairedTest
        The per-seed differences, their mean, the two-sided t interval, the one-sided bound and the
        one-sided p.

    Raises
    ------
    ValueError
        If the sides differ in length, have fewer than two seeds or a value that is not finite, or an
        argument is out of range.

    Examples
    --------
    Time to merge at risk 90 % and at risk 10 %, five seeds, one network asked at both risks:

    >>> t = paired_test([5.60, 5.71, 5.64, 5.80, 5.66], [5.68, 5.75, 5.70, 5.83, 5.69], "less")
    >>> round(t.mean, 3), round(t.bound, 3), round(t.p, 4)
    (-0.048, -0.027, 0.0039)
    """
    from scipy import stats

    alternative, confidence = check_alternative(alternative), check_confidence(confidence)
    mean, lo, hi = paired_interval(a, b, confidence)
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n, sd = len(d), float(np.std(d, ddof=1))
    step = float(stats.t.ppf(confidence, n - 1)) * sd / math.sqrt(n)
    bound = mean + step if alternative == "less" else mean - step
    if sd == 0.0:
        stat, p = (math.copysign(math.inf, mean) if mean else 0.0), _no_spread(mean, alternative)
    else:
        with warnings.catch_warnings():  # differences nearly alike: scipy warns of precision, the p stands
            warnings.simplefilter("ignore", RuntimeWarning)
            res = stats.ttest_rel(np.asarray(a, dtype=float), np.asarray(b, dtype=float), alternative=alternative)
        stat, p = float(res.statistic), float(res.pvalue)
    return PairedTest(tuple(float(v) for v in d), mean, lo, hi, float(bound), stat, float(n - 1), p, alternative)


def holm(pvalues: Sequence[float], alpha: float = ALPHA) -> tuple[list[float], list[bool]]:
    """Holm's step-down correction: adjusted p-values and decisions, in the order given.

    With the ``m`` p-values sorted, :math:`p_{(1)} \\le \\dots \\le p_{(m)}`, the adjusted value of the
    ``i``-th is :math:`\\max_{j \\le i} \\min(1, (m - j + 1)\\, p_{(j)})`, and a hypothesis is rejected
    when its adjusted value is ≤ ``alpha``: the chance of any false rejection in the family stays at most
    ``alpha``, whatever the dependence between the tests.

    Parameters
    ----------
    pvalues : sequence of float
        The family's p-values, each in [0, 1].
    alpha : float
        The family-wise level, in (0, 1).

    Returns
    -------
    (adjusted, rejected) : two lists, in the order of ``pvalues``.

    Raises
    ------
    ValueError
        If a p-value is not a number in [0, 1] or ``alpha`` is not in (0, 1).

    Examples
    --------
    >>> holm([0.01, 0.04, 0.03, 0.005])
    ([0.03, 0.06, 0.06, 0.02], [True, False, False, True])
    """
    alpha = check_confidence(alpha)
    p = np.asarray(list(pvalues), dtype=float)
    if p.ndim != 1 or not np.all(np.isfinite(p)) or np.any(p < 0) or np.any(p > 1):
        raise ValueError(f"pvalues={p.tolist()!r}; expected numbers in [0, 1]")
    m, order = len(p), np.argsort(p, kind="stable")
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(p[i])))
        adjusted[i] = running
    adj = [round(float(v), 12) for v in adjusted]
    return adj, [v <= alpha for v in adj]


def variance_ratio_test(a: Sequence[float], b: Sequence[float], confidence: float = 0.95) -> dict:
    """Is the spread of ``a`` larger than that of ``b``? ``{"ratio", "lo", "hi", "p"}``: the ratio of the sample
    variances, its F interval (:func:`mergelab.core.intervals.variance_ratio_interval`) and the one-sided p
    of the F test (``ratio > 1``).

    Raises
    ------
    ValueError
        If either has fewer than two values or ``b`` has no spread.
    """
    from scipy import stats

    r, lo, hi = variance_ratio_interval(a, b, confidence)
    return {"ratio": r, "lo": lo, "hi": hi, "p": float(stats.f.sf(r, len(a) - 1, len(b) - 1))}


# ---------------------------------------------------------------- power
def t_test_power(effect: float, sd: float, n: int, paired: bool = False, alpha: float = ALPHA) -> float:
    """Power of the one-sided seed-level t test at level ``alpha`` for a true difference ``effect``.

    Independent levels (``n`` seeds each, a common between-seed standard deviation ``sd``): the
    two-sample t test, ``df = 2n - 2``, non-centrality ``effect / (sd sqrt(2 / n))``; paired levels
    (``n`` seeds, ``sd`` the standard deviation of the per-seed differences): ``df = n - 1``,
    non-centrality ``effect / (sd / sqrt(n))``. The power is ``P(T > t_{1-alpha, df})`` for ``T``
    non-central t. Welch's test at equal seeds and spreads is this test.

    Raises
    ------
    ValueError
        If ``n < 2``, ``sd`` or ``effect`` is not a finite number (``sd >= 0``), or ``alpha`` is not in (0, 1).

    Examples
    --------
    >>> round(t_test_power(0.1, 0.1, 5), 2), round(t_test_power(0.1, 0.1, 14), 2)
    (0.42, 0.82)
    """
    from scipy import stats

    alpha = check_confidence(alpha)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n={n!r}; expected an integer >= 2 (seeds per level)")
    if not (math.isfinite(effect) and math.isfinite(sd)) or sd < 0:
        raise ValueError(f"effect={effect!r}, sd={sd!r}; expected finite numbers, sd >= 0")
    effect = abs(float(effect))
    if sd == 0.0:
        return 1.0 if effect > 0 else alpha
    df, se = (n - 1, sd / math.sqrt(n)) if paired else (2 * n - 2, sd * math.sqrt(2.0 / n))
    crit = float(stats.t.ppf(1.0 - alpha, df))
    return float(stats.nct.sf(crit, df, effect / se))


def seeds_for_power(effect: float, sd: float, paired: bool = False, power: float = 0.8, alpha: float = ALPHA,
                    most: int = 10_000) -> int | None:
    """The fewest seeds per level (pairs, if ``paired``) at which :func:`t_test_power` reaches ``power``.

    Returns
    -------
    int or None
        At least 2; ``None`` when more than ``most`` would be needed (or the effect is 0).

    Examples
    --------
    >>> seeds_for_power(0.1, 0.1), seeds_for_power(0.1, 0.1, paired=True)
    (14, 8)
    """
    power = check_confidence(power)
    if isinstance(most, bool) or not isinstance(most, (int, np.integer)) or most < 2:
        raise ValueError(f"most={most!r}; expected an integer >= 2")
    if t_test_power(effect, sd, most, paired, alpha) < power:
        return None
    lo, hi = 2, int(most)  # power rises with n: bisect for the first n that reaches it
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if t_test_power(effect, sd, mid, paired, alpha) >= power else (mid + 1, hi)
    return lo


def power_statement(a: Sequence[float], b: Sequence[float], effect: float, paired: bool = False,
                    alpha: float = ALPHA) -> dict | None:
    """What the seed-level test of two levels' per-seed values could see: ``{"effect", "sd", "seeds",
    "power", "seeds_for_80", "paired"}``, the power for a true difference ``effect`` at the spread
    between seeds measured (independent: the pooled standard deviation of the two levels; paired: that of
    the per-seed differences) and the seeds used (the smaller side), and the seeds per level (pairs) for
    80 % power; None where a side has fewer than two seeds."""
    xa, xb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if min(len(xa), len(xb)) < 2 or (paired and len(xa) != len(xb)):
        return None
    if paired:
        sd = float(np.std(xa - xb, ddof=1))
    else:
        sd = math.sqrt(((len(xa) - 1) * np.var(xa, ddof=1) + (len(xb) - 1) * np.var(xb, ddof=1))
                       / (len(xa) + len(xb) - 2))
    n = min(len(xa), len(xb))
    return {"effect": float(effect), "sd": sd, "seeds": n, "paired": paired,
            "power": t_test_power(effect, sd, n, paired, alpha), "seeds_for_80": seeds_for_power(effect, sd, paired,
                                                                                                alpha=alpha)}


# ---------------------------------------------------------------- how well an interval covers
def between_seed_sd(rates: Sequence[float], episodes: int) -> float:
    """The spread between training seeds of a rate (a fraction), from per-seed rates of ``episodes``
    episodes each: the sample variance of the rates less the binomial variance of one evaluation,
    ``sqrt(max(s² - p(1 - p)/episodes, 0))``."""
    x = np.asarray(rates, dtype=float)
    if x.ndim != 1 or len(x) < 2 or np.any(x < 0) or np.any(x > 1):
        raise ValueError(f"rates={x.tolist()!r}; expected two or more fractions in [0, 1]")
    p = float(x.mean())
    return math.sqrt(max(float(np.var(x, ddof=1)) - p * (1 - p) / episodes, 0.0))


def interval_coverage(mean: float, sd: float, seeds: int, episodes: int, confidence: float = 0.95,
                      replications: int = 20_000, seed: int = 0) -> dict[str, float]:
    """How often a rate's interval covers the truth, on simulated runs spread as measured.

    Each replication draws ``seeds`` training runs whose true rates follow a Beta distribution of mean
    ``mean`` and standard deviation ``sd`` (skewed towards 1 near a success rate of 99 %, as ours are:
    most seeds near 100 %, now and then one a few points lower), evaluates each on ``episodes``
    binomial episodes, and asks whether the interval holds ``mean``: the t interval over seed rates,
    clipped to [0, 1] (:func:`mergelab.core.intervals.seed_interval`), and, for contrast, the Wilson
    interval of the episodes pooled over the seeds.

    Returns
    -------
    dict
        ``{"t": coverage, "wilson": coverage}``, fractions of ``replications``.
    """
    from scipy import stats

    confidence = check_confidence(confidence)
    if not 0 < mean < 1 or not 0 < sd < math.sqrt(mean * (1 - mean)):
        raise ValueError(f"mean={mean!r}, sd={sd!r}; expected 0 < mean < 1 and 0 < sd < sqrt(mean (1 - mean))")
    k = mean * (1 - mean) / sd ** 2 - 1
    rng = np.random.default_rng(seed)
    p = rng.beta(mean * k, (1 - mean) * k, (replications, seeds))
    hits = rng.binomial(episodes, p)
    x = hits / episodes
    half = float(stats.t.ppf((1 + confidence) / 2, seeds - 1)) * x.std(axis=1, ddof=1) / math.sqrt(seeds)
    lo, hi = np.clip(x.mean(axis=1) - half, 0, 1), np.clip(x.mean(axis=1) + half, 0, 1)
    n = seeds * episodes
    z = float(stats.norm.ppf((1 + confidence) / 2))
    q = hits.sum(axis=1) / n
    centre = (q + z * z / (2 * n)) / (1 + z * z / n)
    w = z * np.sqrt(q * (1 - q) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"t": float(np.mean((lo <= mean) & (mean <= hi))),
            "wilson": float(np.mean((centre - w <= mean) & (mean <= centre + w)))}


def coverage_check(rates: Sequence[float], episodes: int, seeds: Iterable[int] = (3, 5),
                   confidence: float = 0.95) -> dict | None:
    """:func:`interval_coverage` at the spread of measured per-seed ``rates`` (fractions, ``episodes`` each):
    ``{"mean", "between_sd", "episodes", "coverage": {n: {"t", "wilson"}}}`` for each ``n`` of ``seeds``;
    None where the rates show no spread between seeds (:func:`between_seed_sd` 0) or lie at 0 or 1."""
    sd, mean = between_seed_sd(rates, episodes), float(np.mean(rates))
    if sd == 0.0 or not 0.0 < mean < 1.0 or sd >= math.sqrt(mean * (1 - mean)):
        return None
    return {"mean": mean, "between_sd": sd, "episodes": int(episodes),
            "coverage": {int(n): interval_coverage(mean, sd, int(n), episodes, confidence) for n in seeds}}


__all__ = ["ALPHA", "ALTERNATIVES", "BOOTSTRAP_RESAMPLES", "BOUNDS", "ONE_SEED", "ONE_SEED_WILSON", "OVER_SEEDS",
           "PairedTest", "SMALLEST_EFFECTS", "SeedTest", "between_seed_sd", "bootstrap_difference_interval",
           "bootstrap_mean_interval", "check_alternative", "check_confidence", "coverage_check", "holm", "interval_coverage",
           "paired_interval", "paired_test", "power_statement", "seed_interval", "seeds_for_power", "separability",
           "separated", "t_interval", "t_test_power", "variance_ratio_interval", "variance_ratio_test", "welch_interval",
           "welch_test", "wilson_interval"]
