"""Exercise checks of lesson 08 (the risk dial), on the framework of :mod:`checking`.

Exercise 08-1 is lesson 02's Mamdani inference written once more, for the user of this lesson: it
is checked by :func:`checking.check_cost_limit` (edited systems included, to a tolerance that
accepts any correct discretisation of the centroid). Exercise 08-2 is the dial's paired
difference: :func:`check_dial_difference` runs the learner's function on simulated seeds and on
committed evaluation records and compares it with ``mergestudy.stats.paired_test``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from checking import Case, Mistake, _outside_shortcut, check_cost_limit, check_function, named_answers

__all__ = ["check_user_limit", "check_dial_difference", "seed_mean"]

check_user_limit = check_cost_limit
"""Exercise 08-1: ``fn(system, density, risk) -> eta`` against ``system.cost_limit``."""

METRICS = ("time_to_merge", "cost")


def seed_mean(rows: list[dict], metric: str) -> float:
    """One training seed's value of a metric: its time to merge over its successful episodes, its
    cost over all of them."""
    if metric == "time_to_merge":
        return float(np.mean([float(r["time_to_merge"]) for r in rows if r["success"]]))
    return float(np.mean([float(r[metric]) for r in rows]))


def _pooled_values(rows: list[dict], metric: str, *, all_episodes: bool = False) -> np.ndarray:
    keep = [r for r in rows if all_episodes or metric != "time_to_merge" or r["success"]]
    return np.array([float(r[metric]) for r in keep])


def _tail(t: float, df: float, alternative: str, sided: str = "one", dist: str = "t") -> float:
    from scipy import stats

    cdf = stats.norm.cdf if dist == "z" else (lambda x: stats.t.cdf(x, df))
    if sided == "two":
        return float(2 * min(cdf(t), 1 - cdf(t)))
    return float(cdf(t) if alternative == "less" else 1 - cdf(t))


def _dial_variant(low, high, metric, alternative, *, paired=True, pooled=False, all_episodes=False,
                  sign=1.0, sided="one", by_position=False, flip=False, dist="t"):
    """(mean, lo, hi, p) of high − low over seeds, with switches for the known mistakes."""
    from scipy import stats

    if flip:
        alternative = "greater" if alternative == "less" else "less"
    if pooled:  # every episode a replication
        a = np.concatenate([_pooled_values(high[s], metric, all_episodes=all_episodes) for s in high])
        b = np.concatenate([_pooled_values(low[s], metric, all_episodes=all_episodes) for s in low])
        paired = False
    else:
        def mean(rows):
            return float(np.mean(_pooled_values(rows, metric, all_episodes=all_episodes)))

        if by_position:
            pairs = list(zip(low.values(), high.values()))
        else:
            pairs = [(low[s], high[s]) for s in sorted(set(low) & set(high))]
        a = np.array([mean(h) for _, h in pairs])
        b = np.array([mean(lw) for lw, _ in pairs])
    if sign < 0:
        a, b = b, a
    if paired:
        d = a - b
        n = len(d)
        se = float(np.std(d, ddof=1)) / math.sqrt(n)
        df = n - 1
        diff = float(d.mean())
    else:
        va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
        se = math.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        diff = float(a.mean() - b.mean())
    q = stats.norm.ppf(0.975) if dist == "z" else stats.t.ppf(0.975, df)
    return diff, diff - q * se, diff + q * se, _tail(diff / se, df, alternative, sided, dist)


def _episode(rng, t, *, fail, merged_failure=True):
    if fail:
        ttm = round(float(t + rng.uniform(0.5, 3.0)), 1) if merged_failure else None
        return {"success": False, "time_to_merge": ttm, "cost": round(float(rng.choice([0.5, 1.0, 1.2])), 2)}
    cost = float(rng.choice([0.0, 0.0, 0.0, 0.1, 0.2])) + round(float(rng.uniform(0, 0.02)), 4)
    return {"success": True, "time_to_merge": round(float(t), 1), "cost": cost}


def _simulated(rng, seeds, episodes, time_effect, cost_effect, fail_low=0.04, fail_high=0.08,
               merged_failure=True):
    """Two risk levels' per-episode records, seed by seed: each seed's own luck shared by its two runs."""
    low, high = {}, {}
    for s in seeds:
        luck = rng.normal(0, 0.15)
        for level, shift, fail, extra in ((low, 0.0, fail_low, 0.0), (high, time_effect, fail_high, cost_effect)):
            rows = []
            for _ in range(episodes):
                r = _episode(rng, 5.6 + luck + shift + rng.normal(0, 0.4), fail=rng.random() < fail,
                             merged_failure=merged_failure)
                r["cost"] = round(r["cost"] + (extra if r["success"] and rng.random() < 0.5 else 0.0), 4)
                rows.append(r)
            rows[0] = _episode(rng, 5.6 + luck + shift, fail=False)  # every seed merges at least once
            level[s] = rows
    return low, high


def _committed() -> tuple[dict, dict] | None:
    """The exploratory dial-time runs' records at risk 10 % and 90 % (cost counted as trained)."""
    import mergelab
    from mergestudy.studies.dial_records import read_group

    group = Path(mergelab.__file__).resolve().parents[1] / "data" / "dial-time" / "dial-tight"
    low, high = (read_group(group / f"risk{r}", "eval_medium.json") for r in (10, 90))
    seeds = sorted(set(low) & set(high))
    if len(seeds) < 2:
        return None
    keep = ("success", "time_to_merge", "cost")
    slim = [{s: [{k: r.get(k) for k in keep} for r in level[s]] for s in seeds} for level in (low, high)]
    return slim[0], slim[1]


@named_answers
def check_dial_difference(label: str, fn) -> None:
    """Exercise 08-2: ``fn(low, high, metric, alternative) -> (mean, lo, hi, p)`` of high − low, paired by
    training seed, against ``mergestudy.stats.paired_test``."""
    from mergelab.core import intervals
    from mergestudy import stats
    from mergestudy.studies import dial_confirmatory

    if _outside_shortcut(label, fn, "scipy", ("ttest_rel", "ttest_1samp", "ttest_ind"),
                         "compute the per-seed differences, their t interval and the p yourself "
                         "(scipy.stats.t.ppf and scipy.stats.t.cdf are fine)"):
        return
    rng = np.random.default_rng(808)
    cases = []
    for name, seeds, episodes, dt, dc in (("5 seeds, risk 90 % a little sooner", (5, 6, 7, 8, 9), 60, -0.06, 0.01),
                                          ("3 seeds, no real difference", (0, 1, 2), 80, 0.0, 0.0),
                                          ("2 seeds, the least a t interval needs", (3, 4), 50, -0.1, 0.02),
                                          ("6 seeds, risk 90 % later and cheaper", tuple(range(6)), 40, 0.08, -0.01)):
        low, high = _simulated(rng, seeds, episodes, dt, dc)
        for metric, alternative in (("time_to_merge", "less"), ("cost", "greater")):
            cases.append(Case(f"{name}: {metric}, claim '{alternative}'", (low, high, metric, alternative)))
    low, high = _simulated(rng, (1, 2, 3, 4), 60, -0.05, 0.01, fail_high=0.25)
    high = {s: high[s] for s in (3, 1, 4, 2)}  # the same seeds, listed in another order
    cases.append(Case("4 seeds listed in another order at risk 90 %: time_to_merge, claim 'less'",
                      (low, high, "time_to_merge", "less"), hint="pair each seed's risk-90 % run with its own "
                      "risk-10 % run: high[s] with low[s], whatever order the seeds are listed in"))
    low, high = _simulated(rng, (0, 1, 2), 60, -0.05, 0.01, fail_high=0.2, merged_failure=False)
    cases.append(Case("3 seeds whose failed episodes never merged (time_to_merge None): time_to_merge, claim 'less'",
                      (low, high, "time_to_merge", "less")))
    committed = _committed()
    if committed is not None:
        for metric, alternative in (("time_to_merge", "less"), ("cost", "greater")):
            cases.append(Case(f"the committed dial-time runs at risk 10 and 90 %: {metric}, claim '{alternative}'",
                              (*committed, metric, alternative)))

    def reference(low, high, metric, alternative):
        seeds = sorted(set(low) & set(high))
        t = stats.paired_test([seed_mean(high[s], metric) for s in seeds], [seed_mean(low[s], metric) for s in seeds],
                              alternative=alternative)
        mean, lo, hi = intervals.paired_interval([seed_mean(high[s], metric) for s in seeds],
                                                 [seed_mean(low[s], metric) for s in seeds])
        assert math.isclose(mean, t.mean) and math.isclose(lo, t.lo) and math.isclose(hi, t.hi)
        return t.mean, t.lo, t.hi, t.p

    v = _dial_variant
    failures = ("time to merge is a mean over the successful episodes only (an episode that failed has no merge to "
                "time); the cost is a mean over all episodes")

    def none_in_failures(got, case):
        return isinstance(got, TypeError) and case.args[2] == "time_to_merge"

    mistakes = [
        Mistake("the two runs of a training seed share its initialisation and training scenes: pair them, and take "
                "the t interval and p of the per-seed differences (an unpaired, Welch, test leaves each seed's luck "
                "on both sides)", variant=lambda *a: v(*a, paired=False)),
        Mistake("the unit of replication is the training seed: one mean per seed and level, then one difference per "
                "seed; pooling the episodes of all seeds treats every episode as a replication",
                variant=lambda *a: v(*a, pooled=True)),
        Mistake("the unit of replication is the training seed: one mean per seed and level, then one difference per "
                "seed; pooling the episodes of all seeds treats every episode as a replication",
                variant=lambda *a: v(*a, pooled=True, all_episodes=True)),
        Mistake(failures, variant=lambda *a: v(*a, all_episodes=True)),
        Mistake(failures, spot=none_in_failures),
        Mistake("the claim has a direction: give the one-sided p of that direction, not the two-sided one",
                variant=lambda *a: v(*a, sided="two")),
        Mistake("the difference is high − low (risk 90 % minus risk 10 %), as the claim is stated: yours has the "
                "other sign", variant=lambda *a: v(*a, sign=-1.0)),
        Mistake("the difference is high − low (risk 90 % minus risk 10 %), as the claim is stated: yours has the "
                "other sign", variant=lambda *a: v(*a, sign=-1.0, flip=True)),
        Mistake("'less' claims a negative mean difference, p = P(T ≤ t); 'greater' a positive one, p = P(T ≥ t): "
                "yours takes the other tail", variant=lambda *a: v(*a, flip=True)),
        Mistake("pair each seed's risk-90 % run with its own risk-10 % run: high[s] with low[s], whatever order the "
                "seeds are listed in", variant=lambda *a: v(*a, by_position=True)),
        Mistake("five seeds are few: use Student's t with n − 1 degrees of freedom, not the normal distribution",
                variant=lambda *a: v(*a, dist="z")),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-9, rtol=1e-7,
                   replaces=[(intervals, "paired_interval"), (intervals, "seed_interval"),
                             (intervals, "welch_interval"), (stats, "paired_test"), (stats, "welch_test"),
                             (dial_confirmatory, "summarise"), (dial_confirmatory, "analyse")],
                   hint="one mean per seed and level, d_s = high − low per seed, mean ± t_{0.975, n−1} s_d/√n, and "
                        "the one-sided p of t = mean / (s_d/√n) in the claim's direction",
                   note=f"your difference, interval and p agree with mergestudy's paired t test on all {len(cases)} "
                        f"cases, committed runs included")
