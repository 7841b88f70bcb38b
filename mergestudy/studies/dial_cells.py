"""The risk dial's cells: one level's success, cost, time to merge and headway over its training seeds, and
the 10-versus-90 % differences between two levels (:mod:`mergestudy.studies.risk_dial` tabulates them, and
:mod:`mergestudy.studies.eta_sensitivity` reads its rows the same way).

The training seed is the unit of replication: a cell is the mean over seeds of one value per seed with
the Student t interval over those values (:func:`mergelab.core.intervals.seed_interval`); with one seed,
that policy's evaluation noise (Wilson for its success rate, a bootstrap over its episodes for its
means), labelled so. A difference of a risk-conditioned policy's levels (one network on the same seeds
and scenes) is paired by seed; one of per-level policies (separate runs) is Welch's.
"""

from __future__ import annotations

import numpy as np

from mergestudy.stats import (BOUNDS, ONE_SEED, ONE_SEED_WILSON, OVER_SEEDS, SMALLEST_EFFECTS,
                              bootstrap_difference_interval, bootstrap_mean_interval, paired_test, power_statement,
                              seed_interval, welch_interval, welch_test, wilson_interval)
from mergestudy.studies.dial_records import episode_arrays, metric_values, seed_points

DIFFERENCES = {"cost": ("cost", 10, 90, "cost(risk 10) − cost(risk 90)"),
               "time_to_merge": ("time_to_merge", 90, 10, "time to merge(risk 90) − time to merge(risk 10)")}
"""``name -> (metric, minuend risk, subtrahend risk, words)``; the paper's claim is that each is negative."""

def mean_cell(arrays: list[dict], metric: str, confidence: float, resamples: int, seed: int) -> dict:
    """Mean over seeds of the per-seed means of ``metric``, with the t interval over seeds (two or more seeds
    with a value) or, with one, a bootstrap over that seed's counted episodes (its evaluation noise only)."""
    series = [metric_values(a, metric) for a in arrays]
    per_seed = seed_points(series)
    cell = {"mean": float(np.mean(per_seed)) if per_seed else None, "lo": None, "hi": None,
            "per_seed": per_seed, "n_episodes": int(sum(w.sum() for _, w in series)), "interval": None}
    if len(per_seed) >= 2:
        cell["lo"], cell["hi"] = seed_interval(per_seed, confidence, BOUNDS.get(metric, (None, None)))
        cell["interval"] = OVER_SEEDS
    elif per_seed and cell["n_episodes"] >= 2:
        v, w = next((v, w) for v, w in series if w.sum() > 0)
        cell["lo"], cell["hi"] = bootstrap_mean_interval(v[w > 0], confidence, resamples, seed)
        cell["interval"] = ONE_SEED
    return cell


def rate_cell(arrays: list[dict], confidence: float) -> dict:
    """Success rate [%]: the mean over seeds of each seed's rate with the t interval over seeds, clipped to
    [0, 100]; with one seed, its rate over its episodes with their Wilson interval (evaluation noise only).
    ``k`` of ``n`` counts the successful episodes over every seed."""
    k, n = int(sum(a["success"].sum() for a in arrays)), int(sum(len(a["success"]) for a in arrays))
    per_seed = [100.0 * float(a["success"].mean()) for a in arrays if len(a["success"])]
    if len(per_seed) >= 2:
        lo, hi = seed_interval(per_seed, confidence, BOUNDS["success"])
        return {"mean": float(np.mean(per_seed)), "lo": lo, "hi": hi, "k": k, "n": n, "per_seed": per_seed,
                "interval": OVER_SEEDS}
    lo, hi = wilson_interval(k, n, confidence)
    return {"mean": 100.0 * k / n, "lo": 100.0 * lo, "hi": 100.0 * hi, "k": k, "n": n, "per_seed": per_seed,
            "interval": ONE_SEED_WILSON}


def level_cell(risk: int, where: str, found: dict[int, list[dict]], confidence: float, resamples: int,
           seed: int) -> dict:
    arrays = [episode_arrays(rows) for rows in found.values()]
    return {"risk": risk, "where": where, "seeds": sorted(found), "episodes": [len(r) for r in found.values()],
            "n_episodes": sum(len(r) for r in found.values()), "success": rate_cell(arrays, confidence),
            "cost": mean_cell(arrays, "cost", confidence, resamples, seed),
            "time_to_merge": mean_cell(arrays, "time_to_merge", confidence, resamples, seed),
            "merge_headway": mean_cell(arrays, "merge_headway", confidence, resamples, seed),
            "_arrays": dict(zip(sorted(found), arrays))}


def direction(lo: float | None, hi: float | None) -> str | None:
    """``"claimed"`` (the interval lies below 0), ``"opposite"`` (above 0), ``None`` (it holds 0 or is missing)."""
    if lo is None:
        return None
    return "claimed" if hi < 0 else "opposite" if lo > 0 else None


def paired_series(a: dict, b: dict, metric: str) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per seed both levels have, the two levels' values of ``metric`` on the scenes both evaluated (matched by
    episode seed), NaN where an episode does not count."""
    out = {}
    for k in sorted(set(a["_arrays"]) & set(b["_arrays"])):
        xa, xb = a["_arrays"][k], b["_arrays"][k]
        ib = {key: i for i, key in enumerate(xb["key"])}
        common = [(i, ib[key]) for i, key in enumerate(xa["key"]) if key in ib]
        if not common:
            continue
        (va, wa), (vb, wb) = metric_values(xa, metric), metric_values(xb, metric)
        sa, sb = [i for i, _ in common], [j for _, j in common]
        out[k] = (np.where(wa[sa] > 0, va[sa], np.nan), np.where(wb[sb] > 0, vb[sb], np.nan))
    return out


def difference_cell(name: str, a: dict, b: dict, paired: bool, confidence: float, resamples: int,
                seed: int) -> dict:
    """A difference of :data:`DIFFERENCES` between level dicts ``a`` (minuend) and ``b``.

    Paired: per seed both levels have, the difference of the two levels' means over the scenes both evaluated
    (matched by episode seed), and the t interval and one-sided paired t test of those per-seed differences.
    Independent: the difference of the two levels' means over seeds, with Welch's t interval and test. With
    one seed (a side of one seed), a bootstrap over the episodes, paired or not: evaluation noise only.
    """
    metric, _, _, words = DIFFERENCES[name]
    out = {"name": name, "definition": words, "claimed": "< 0", "paired": paired, "mean": None, "lo": None,
           "hi": None, "p": None, "n_seeds": 0, "n_episodes": 0, "direction": None, "excludes_zero": False,
           "interval": None}
    if paired:
        series = paired_series(a, b, metric)
        pairs = {k: (float(np.nanmean(va)), float(np.nanmean(vb))) for k, (va, vb) in series.items()
                 if np.isfinite(va).any() and np.isfinite(vb).any()}
        if not pairs:
            return out
        xa, xb = [p[0] for p in pairs.values()], [p[1] for p in pairs.values()]
        out.update(n_seeds=len(pairs), n_episodes=int(sum(len(va) for va, _ in series.values())),
                   mean=float(np.mean(xa) - np.mean(xb)))
        if len(pairs) >= 2:
            t = paired_test(xa, xb, "less", confidence)
            out.update(lo=t.lo, hi=t.hi, p=t.p, interval=OVER_SEEDS, per_seed=list(t.differences))
        else:
            (va, vb), = (series[k] for k in pairs)
            if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) >= 2:
                out["lo"], out["hi"] = bootstrap_difference_interval(va, vb, True, confidence, resamples, seed)
                out["interval"] = ONE_SEED
        sides = (xa, xb)
    else:
        ca, cb = a[metric], b[metric]
        if ca["mean"] is None or cb["mean"] is None:
            return out
        out.update(n_seeds=len(a["seeds"]) + len(b["seeds"]), n_episodes=ca["n_episodes"] + cb["n_episodes"],
                   mean=ca["mean"] - cb["mean"])
        sides = (ca["per_seed"], cb["per_seed"])
        if min(len(sides[0]), len(sides[1])) >= 2:
            _, out["lo"], out["hi"] = welch_interval(sides[0], sides[1], confidence)
            out.update(p=welch_test(sides[0], sides[1], "less").p, interval=OVER_SEEDS)
        elif len(sides[0]) == len(sides[1]) == 1:
            va, vb = (next(np.where(w > 0, v, np.nan) for v, w in (metric_values(x, metric)
                                                                    for x in lvl["_arrays"].values()))
                      for lvl in (a, b))
            if min(np.isfinite(va).sum(), np.isfinite(vb).sum()) >= 2:
                out["lo"], out["hi"] = bootstrap_difference_interval(va, vb, False, confidence, resamples, seed)
                out["interval"] = ONE_SEED
    out["direction"] = direction(out["lo"], out["hi"])
    out["excludes_zero"] = out["direction"] is not None
    power = power_statement(sides[0], sides[1], SMALLEST_EFFECTS[name], paired)
    if power is not None:
        out["power"] = power
    return out


__all__ = ["DIFFERENCES", "difference_cell", "direction", "level_cell", "mean_cell", "paired_series", "rate_cell"]
