"""The risk dial, checked: does a user's risk preference move cost and time to merge (abstract; §I), and how
closely does the achieved cost follow a fixed cost limit eta (§VIII-C)?

The paper promises that a user can "adjust the safety level of the final policy": a conservative user
(risk 10 %) should get a policy that costs less and merges later than an aggressive one (risk 90 %). The
campaign (:mod:`mergestudy.experiments.campaign`) trains two kinds of policy for it, both evaluated on the same
1000 scenes per density:

- **per-level**: one SACD-λ-TM per risk level, ``dial/risk<r>/seed<k>/eval_<density>.json``;
- **conditioned**: one risk-conditioned policy per seed, evaluated at risk 50 (``eval_<density>.json``)
  and at risks 10 and 90 (``eval_r10_<density>.json``, ``eval_r90_<density>.json``).

The same two kinds are trained twice (:data:`GROUPS`): ``dial/`` under the paper's cost, ``dial-tight/``
with the tight-merge term ``c_h`` added to it (docs/modelling.md#tight-merges). An episode's cost is read
as the policy was trained to keep it: the evaluation's cost (the paper's terms) plus the ``c_h`` of the
episode's merge, from its recorded headway and the run's own ``config.json`` (:func:`trained_cost`; 0 for
the runs without it). Each level also reports the mean headway of its merges (``merge_headway``).

:func:`dial_table` gives, per kind and level, the success rate pooled over episodes with its Wilson
interval (:func:`mergestudy.stats.wilson_interval`) and the mean episode cost and mean time to merge
(successful episodes) with a **hierarchical bootstrap** (:func:`hierarchical_bootstrap`): resample the
training seeds with replacement, then the episodes within each chosen seed, so that the interval holds
both how much seeds differ and how noisy each seed's evaluation is. Two differences say whether the dial
moves the policy, both signed so that the paper's claim is a **negative** number:

- ``cost``: cost(risk 10) − cost(risk 90), claimed < 0 (the conservative user pays less cost);
- ``time_to_merge``: time to merge(risk 90) − time to merge(risk 10), claimed < 0 (the aggressive user
  merges sooner).

The conditioned policy's levels share seeds and scenes, so their difference is resampled **paired** (the
same seeds and episode indices for both levels: what is left is the dial's effect, not the scenes'); the
per-level policies are independent runs, resampled independently. :func:`dial_goals` turns the table into
verdicts (holds / fails / undecided / no data, as :mod:`mergestudy.claims.paper_claims`). Where a difference's
interval holds 0, goal (c)'s reading says how many training seeds per level a difference of that size
would need, at the spread between seeds measured here (:func:`mergestudy.stats.seeds_to_separate`):
the answer to "would more seeds decide it?".

:func:`write_dial_report` writes them as Markdown and JSON. The cost-limit study reads its runs the same way
(:mod:`mergestudy.studies.eta_sensitivity`). Nothing here evaluates a policy: every number is read from the files the campaign
leaves.
"""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mergelab.training.checkpoint import atomic_write_json, atomic_write_text, git_commit
from mergestudy.studies.dial_records import (seed_points, metric_values, as_trained, episode_arrays, group_rewards, read_group,
                                    trained_cost)
from mergelab.training.provenance import invocation
from mergestudy.paper.tables import DENSITIES
from mergestudy.experiments.campaign import DIAL_RISKS
from mergestudy.claims.verdicts import VERDICTS
from mergestudy.tables.results_table import WILSON
from mergestudy.stats import (BOOTSTRAP_RESAMPLES, HIERARCHICAL, ONE_SEED, check_confidence,
                                hierarchical_bootstrap, hierarchical_resamples, percentile_interval, separated,
                                seeds_to_separate, wilson_interval)

GROUPS = {"dial": "the paper's cost",
          "dial-tight": "the paper's cost plus the tight-merge term c_h, success judged on that cost as in training"}
"""The dial's groups of runs (directories of a data root) and the cost each was trained under."""
KINDS = ("per-level", "conditioned")
"""The two kinds of dial policy: one run per level (``dial/risk<r>``), one risk-conditioned run
(``dial/conditioned``)."""
SUCCESS_GOAL = 97.0
"""Success rate [%] the dial may not trade away at any level (goal d)."""
DIFFERENCES = {"cost": ("cost", 10, 90, "cost(risk 10) − cost(risk 90)"),
               "time_to_merge": ("time_to_merge", 90, 10, "time to merge(risk 90) − time to merge(risk 10)")}
"""``name -> (metric, minuend risk, subtrahend risk, words)``; the paper's claim is that each is negative."""


def check_resamples(resamples) -> int:
    """``resamples`` as an int if it is an integer >= 1; else ``ValueError``."""
    if isinstance(resamples, bool) or not isinstance(resamples, (int, np.integer)) or resamples < 1:
        raise ValueError(f"resamples={resamples!r}; expected an integer >= 1")
    return int(resamples)


# ---------------------------------------------------------------- cells
def mean_cell(arrays: list[dict], metric: str, confidence: float, resamples: int, seed: int) -> dict:
    """Mean over seeds of the per-seed means of ``metric``, with its hierarchical bootstrap interval."""
    series = [metric_values(a, metric) for a in arrays]
    per_seed = seed_points(series)
    cell = {"mean": float(np.mean(per_seed)) if per_seed else None, "lo": None, "hi": None,
            "per_seed": per_seed, "n_episodes": int(sum(w.sum() for _, w in series)), "interval": None}
    kept = [(v[None, :], w[None, :]) for v, w in series if w.sum() > 0]
    if kept and cell["n_episodes"] >= 2:
        draws = hierarchical_resamples(kept, resamples, np.random.default_rng(seed))[:, 0]
        cell["lo"], cell["hi"] = percentile_interval(draws, confidence)
        cell["interval"] = HIERARCHICAL if len(kept) >= 2 else ONE_SEED
    return cell


def rate_cell(arrays: list[dict], confidence: float) -> dict:
    """Success rate [%] pooled over every episode of every seed, with its Wilson interval."""
    k, n = int(sum(a["success"].sum() for a in arrays)), int(sum(len(a["success"]) for a in arrays))
    lo, hi = wilson_interval(k, n, confidence)
    return {"mean": 100.0 * k / n, "lo": 100.0 * lo, "hi": 100.0 * hi, "k": k, "n": n, "interval": WILSON}


def _level(risk: int, where: str, found: dict[int, list[dict]], confidence: float, resamples: int,
           seed: int) -> dict:
    arrays = [episode_arrays(rows) for rows in found.values()]
    return {"risk": risk, "where": where, "seeds": sorted(found), "episodes": [len(r) for r in found.values()],
            "n_episodes": sum(len(r) for r in found.values()), "success": rate_cell(arrays, confidence),
            "cost": mean_cell(arrays, "cost", confidence, resamples, seed),
            "time_to_merge": mean_cell(arrays, "time_to_merge", confidence, resamples, seed),
            "merge_headway": mean_cell(arrays, "merge_headway", confidence, resamples, seed),
            "_arrays": dict(zip(sorted(found), arrays))}


def _direction(lo: float | None, hi: float | None) -> str | None:
    """``"claimed"`` (the interval lies below 0), ``"opposite"`` (above 0), ``None`` (it holds 0 or is missing)."""
    if lo is None:
        return None
    return "claimed" if hi < 0 else "opposite" if lo > 0 else None


def _difference(name: str, a: dict, b: dict, paired: bool, confidence: float, resamples: int,
                seed: int) -> dict:
    """A difference of :data:`DIFFERENCES` between level dicts ``a`` (minuend) and ``b``.

    Paired: over the seeds both levels have, and within each over the scenes both evaluated (matched by
    episode seed), the same drawn indices for both. Independent: each level resampled on its own.
    """
    metric, _, _, words = DIFFERENCES[name]
    out = {"name": name, "definition": words, "claimed": "< 0", "paired": paired, "mean": None, "lo": None,
           "hi": None, "n_seeds": 0, "n_episodes": 0, "direction": None, "excludes_zero": False}
    rng = np.random.default_rng(seed)
    if paired:
        series = []
        for k in sorted(set(a["_arrays"]) & set(b["_arrays"])):
            xa, xb = a["_arrays"][k], b["_arrays"][k]
            ia, ib = {key: i for i, key in enumerate(xa["key"])}, {key: i for i, key in enumerate(xb["key"])}
            common = [key for key in xa["key"] if key in ib]
            if not common:
                continue
            (va, wa), (vb, wb) = metric_values(xa, metric), metric_values(xb, metric)
            sa, sb = [ia[key] for key in common], [ib[key] for key in common]
            series.append((np.vstack([va[sa], vb[sb]]), np.vstack([wa[sa], wb[sb]])))
        if not series:
            return out
        means = [seed_points([(v[j], w[j]) for v, w in series]) for j in (0, 1)]
        if not means[0] or not means[1]:
            return out
        out.update(n_seeds=len(series), n_episodes=int(sum(v.shape[1] for v, _ in series)),
                   mean=float(np.mean(means[0]) - np.mean(means[1])))
        per_seed = means if len(means[0]) == len(means[1]) else None  # a seed without weight on one side
        draws = hierarchical_resamples(series, resamples, rng)
        draws = draws[:, 0] - draws[:, 1]
    else:
        ca, cb = a[metric], b[metric]
        if ca["mean"] is None or cb["mean"] is None:
            return out
        sides = []
        for lvl in (a, b):
            kept = [(v[None, :], w[None, :]) for v, w in (metric_values(x, metric) for x in lvl["_arrays"].values())
                    if w.sum() > 0]
            sides.append(hierarchical_resamples(kept, resamples, rng)[:, 0])  # one generator: independent streams
        out.update(n_seeds=len(a["seeds"]) + len(b["seeds"]), n_episodes=ca["n_episodes"] + cb["n_episodes"],
                   mean=ca["mean"] - cb["mean"])
        per_seed = (ca["per_seed"], cb["per_seed"])
        draws = sides[0] - sides[1]
    out["lo"], out["hi"] = percentile_interval(draws, confidence)
    out["direction"] = _direction(out["lo"], out["hi"])
    out["excludes_zero"] = out["direction"] is not None
    if per_seed is not None and min(len(per_seed[0]), len(per_seed[1])) >= 2:
        out["seeds_needed"] = seeds_to_separate(per_seed[0], per_seed[1], confidence=confidence, paired=paired)
    return out


# ---------------------------------------------------------------- the dial's table
def dial_sources(root: Path, kind: str, risk: int, density: str, group: str = "dial") -> tuple[Path, str, str]:
    """``(group directory, file name, where)`` of one level (risk %) of one kind (:data:`KINDS`) of a dial group
    (:data:`GROUPS`): where that level's evaluation at ``density`` lies in each seed directory of the group."""
    group = check_group(group)
    if kind == "per-level":
        return (root / group / f"risk{risk}", f"eval_{density}.json",
                f"{group}/risk{risk}/seed<k>/eval_{density}.json")
    file = f"eval_{density}.json" if risk == 50 else f"eval_r{risk}_{density}.json"
    return root / group / "conditioned", file, f"{group}/conditioned/seed<k>/{file}"


def check_group(group) -> str:
    """``group`` if it is a dial group (:data:`GROUPS`); else ``ValueError``."""
    if group not in GROUPS:
        raise ValueError(f"group={group!r}; expected one of {', '.join(GROUPS)}")
    return group


def check_density(density) -> str:
    """``density`` if it names the campaign's evaluations (:data:`DENSITIES`); else ``ValueError``."""
    if density not in DENSITIES:
        raise ValueError(f"density={density!r}; expected one of {', '.join(DENSITIES)}")
    return density


def dial_table(root: str | os.PathLike, density: str = "medium", confidence: float = 0.95,
               resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0, group: str = "dial") -> dict:
    """The risk dial at one density: each kind and level, and the 10-versus-90 differences.

    Parameters
    ----------
    root : path
        A data root (or campaign directory) holding ``dial/risk<r>/seed<k>/`` and ``dial/conditioned/seed<k>/``.
    density : str
        ``"high"``, ``"medium"`` or ``"low"``: the evaluation files read.
    confidence : float
        Coverage of every interval, in (0, 1).
    resamples, seed : int
        Of every bootstrap (the same seed gives the same table).
    group : str
        The runs read (:data:`GROUPS`): ``"dial"`` (the paper's cost) or ``"dial-tight"`` (with ``c_h``).

    Returns
    -------
    dict
        ``{"root", "group", "cost_counted", "reward", "density", "confidence", "resamples", "seed", "risks",
        "kinds": {kind: {"levels": [level], "differences": {name: difference}, "missing": [where], "wheres": [where per risk]}}, "missing": [where]}``.
        A level holds ``risk``, ``where``, ``seeds``, ``episodes`` (per seed), ``n_episodes``, ``success``
        (% pooled over episodes, Wilson interval, ``k`` of ``n``), ``cost`` and ``time_to_merge`` (``mean``
        over seeds of the per-seed means, ``lo``/``hi`` of the hierarchical bootstrap, ``per_seed``,
        ``n_episodes`` counted,
        ``interval``); a level without runs is ``None`` and named in ``missing``. ``reward`` lists the distinct
        reward overrides the runs trained under (``[{}]``: the paper's reward). A difference (of
        :data:`DIFFERENCES`, claimed negative) holds ``mean``, ``lo``, ``hi``, ``paired``, ``direction``
        (``"claimed"``, ``"opposite"`` or None: its interval holds 0), ``excludes_zero`` and, where both
        sides have two or more seeds, ``seeds_needed``: the training seeds per level at which a difference
        of that size would clear a Student-t interval at the spread between seeds measured here
        (:func:`mergestudy.stats.seeds_to_separate`; None: no practical number).

    Raises
    ------
    ValueError
        If there are no dial runs under ``root`` at all, or an argument is out of range.
    """
    root, density, group = Path(root), check_density(density), check_group(group)
    confidence, resamples = check_confidence(confidence), check_resamples(resamples)
    kinds, missing, read = {}, [], []
    for kind in KINDS:
        levels, lost, wheres = [], [], []
        for risk in DIAL_RISKS:
            directory, file, where = dial_sources(root, kind, risk, density, group)
            wheres.append(where)
            found = read_group(directory, file)
            if found and directory not in read:
                read.append(directory)
            levels.append(_level(risk, where, found, confidence, resamples, seed) if found else None)
            if not found:
                lost.append(where)
        by_risk = {lv["risk"]: lv for lv in levels if lv is not None}
        diffs = {}
        for name, (_, ra, rb, _) in DIFFERENCES.items():
            if ra in by_risk and rb in by_risk:
                diffs[name] = _difference(name, by_risk[ra], by_risk[rb], kind == "conditioned", confidence,
                                          resamples, seed)
        kinds[kind] = {"levels": levels, "differences": diffs, "missing": lost, "wheres": wheres}
        missing += lost
    if all(lv is None for k in kinds.values() for lv in k["levels"]):
        raise ValueError(f"no dial runs under {root}: expected {root}/{group}/risk<r>/seed<k>/eval_{density}.json "
                         f"or {root}/{group}/conditioned/seed<k>/eval_{density}.json")
    for k in kinds.values():
        for lv in k["levels"]:
            if lv is not None:
                lv.pop("_arrays")
    return {"root": str(root), "group": group, "cost_counted": GROUPS[group], "reward": group_rewards(*read) or [{}],
            "density": density, "confidence": confidence, "resamples": resamples, "seed": seed,
            "risks": list(DIAL_RISKS), "kinds": kinds, "missing": missing}


# ---------------------------------------------------------------- the dial's goals
def number_text(v: float | None, digits: int = 3) -> str:
    """``v`` with ``digits`` decimals, ``—`` for None."""
    return "—" if v is None else f"{v:.{digits}f}"


def interval_text(c: dict, digits: int = 3) -> str:
    """A cell as ``mean [lo, hi]`` (``mean`` alone without an interval)."""
    lo = f" [{number_text(c['lo'], digits)}, {number_text(c['hi'], digits)}]" if c.get("lo") is not None else ""
    return number_text(c["mean"], digits) + lo


DIGITS = {"cost": 3, "time_to_merge": 2, "success": 1}
WORDS = {"cost": "average cost", "time_to_merge": "time to merge (s)", "success": "success %"}


def _order_goal(kind: str, k: dict, metric: str, rising: bool, gid: str) -> dict:
    """Goal (a) or (b): the means of ``metric`` strictly rise (or fall) from risk 10 to 50 to 90."""
    arrow = "<" if rising else ">"
    goal = (f"{WORDS[metric]} strictly {'increases' if rising else 'decreases'} from risk 10 to 50 to 90 % "
            "(means)")
    head = {"id": gid, "kind": kind, "goal": goal}
    levels = [lv for lv in k["levels"] if lv is not None and lv[metric]["mean"] is not None]
    if len(levels) < len(DIAL_RISKS):
        lost = [lv["where"] + " (no successful episode)" if lv is not None else where for lv, where in
                zip(k["levels"], k["wheres"])
                if lv is None or lv[metric]["mean"] is None]
        return {**head, "verdict": "no data", "numbers": "—", "difference_excludes_zero": None,
                "reading": f"cannot be checked: no {WORDS[metric]} at " + ", ".join(map(str, lost))}
    means = [lv[metric]["mean"] for lv in levels]
    ordered = all((a < b) if rising else (a > b) for a, b in zip(means, means[1:]))
    d = k["differences"].get(metric) or {}
    numbers = f" {arrow} ".join(f"{lv['risk']} %: {interval_text(lv[metric], DIGITS[metric])}" for lv in levels)
    if d.get("mean") is not None:
        numbers += f"; difference {d['definition']} = {interval_text(d, DIGITS[metric])}"
    excludes = d.get("direction") == "claimed" if d.get("lo") is not None else None
    overlap = [f"{a['risk']}/{b['risk']}" for a, b in zip(levels, levels[1:])
               if not separated((a[metric]["lo"], a[metric]["hi"]), (b[metric]["lo"], b[metric]["hi"]))]
    if ordered:
        reading = f"the means are in the claimed order ({' → '.join(number_text(m, DIGITS[metric]) for m in means)})"
        if excludes:
            reading += ", and the 10-versus-90 interval excludes 0 in the claimed direction"
        else:
            reading += ", but the 10-versus-90 interval " + ("contains 0" if d.get("direction") is None else
                                                             "lies on the wrong side of 0") + \
                ": these seeds and episodes do not show that the dial moves it"
        if overlap:
            reading += f"; the intervals of neighbouring levels overlap ({', '.join(overlap)})"
    else:
        order = " → ".join(number_text(m, DIGITS[metric]) for m in means)
        reading = (f"the means are not in the claimed order ({order})"
                   + ("; the neighbouring intervals overlap, so the reversal may be noise" if overlap else
                      "; the neighbouring intervals are separated"))
    return {**head, "verdict": "holds" if ordered else "fails", "numbers": numbers,
            "difference_excludes_zero": excludes, "reading": reading}


def _differences_goal(kind: str, k: dict) -> dict:
    """Goal (c): both 10-versus-90 differences' intervals exclude 0 in the claimed (negative) direction."""
    head = {"id": "c-differences", "kind": kind,
            "goal": "both 10-versus-90 differences (cost, time to merge) exceed their 95 % intervals: the interval "
                    "lies below 0"}
    diffs = [k["differences"].get(name) for name in DIFFERENCES]
    if any(d is None or d["lo"] is None for d in diffs):
        return {**head, "verdict": "no data", "numbers": "—",
                "reading": "cannot be checked: a difference lacks a level or an interval (missing: "
                           + (", ".join(k["missing"]) or "an interval") + ")"}
    dirs = [d["direction"] for d in diffs]
    verdict = "fails" if "opposite" in dirs else "holds" if all(x == "claimed" for x in dirs) else "undecided"
    how = "paired (same seeds and scenes)" if diffs[0]["paired"] else "independent runs"
    numbers = "; ".join(f"{d['definition']} = {interval_text(d, DIGITS[d['name']])}" for d in diffs) + f" ({how})"
    words = {"claimed": "below 0 (as claimed)", "opposite": "above 0 (the other way)", None: "contains 0"}
    reading = "; ".join(f"{d['name'].replace('_', ' ')}: the interval {words[d['direction']]}"
                        + ("" if d["direction"] else _seeds_text(d)) for d in diffs)
    return {**head, "verdict": verdict, "numbers": numbers, "reading": reading}


def _seeds_text(d: dict) -> str:
    """How many training seeds per level the difference ``d`` would need to clear its interval, in words."""
    if "seeds_needed" not in d:  # a side with one seed: no spread between seeds to measure
        return ""
    size = number_text(abs(d["mean"]), DIGITS[d["name"]] + 1) + (" s" if d["name"] == "time_to_merge" else "")
    if d["seeds_needed"] is None:
        return f" (a difference of {size}: no practical number of seeds tells it from 0 at this spread between seeds)"
    seeds = "training seeds" if d["paired"] else "training seeds per level"
    return (f" (a difference of {size} needs about {d['seeds_needed']} {seeds} to clear a Student-t interval at "
            f"this spread between seeds)")


def _success_goal(kind: str, k: dict) -> dict:
    """Goal (d): success >= :data:`SUCCESS_GOAL` % at every level (point estimate), and the Wilson lower bound."""
    head = {"id": "d-success", "kind": kind, "goal": f"success ≥ {SUCCESS_GOAL:g} % at every level (point estimate)"}
    levels = [lv for lv in k["levels"] if lv is not None]
    low = [lv for lv in levels if lv["success"]["mean"] < SUCCESS_GOAL]
    numbers = "; ".join(f"{lv['risk']} %: {interval_text(lv['success'], 1)} ({lv['success']['k']}/{lv['success']['n']})"
                        for lv in levels) or "—"
    lower_ok = [lv["success"]["lo"] >= SUCCESS_GOAL for lv in levels]
    if low:
        verdict = "fails"
    elif len(levels) < len(DIAL_RISKS):
        verdict = "no data"
    else:
        verdict = "holds"
    reading = (f"below {SUCCESS_GOAL:g} % at risk {', '.join(str(lv['risk']) for lv in low)} %" if low else
               f"every level present is at or above {SUCCESS_GOAL:g} %")
    if levels:
        reading += ("; the Wilson lower bound is ≥ " if all(lower_ok) else "; the Wilson lower bound is < ") + \
            f"{SUCCESS_GOAL:g} % at " + ("every level" if all(lower_ok) else "risk " + ", ".join(
                str(lv["risk"]) for lv, ok in zip(levels, lower_ok) if not ok) + " %")
    if k["missing"]:
        reading += f"; missing: {', '.join(k['missing'])}"
    return {**head, "verdict": verdict, "numbers": numbers, "wilson_lower_ok": all(lower_ok) if levels else None,
            "reading": reading}


def dial_goals(table: dict) -> list[dict]:
    """The dial's goals, per policy kind, each a verdict with its numbers and a reading.

    (a) average cost strictly increases from risk 10 to 50 to 90 % (the means; ``difference_excludes_zero``
    says whether the interval of cost(10) − cost(90) lies below 0); (b) the time to merge strictly decreases
    (likewise for time to merge(90) − time to merge(10)); (c) both differences' intervals lie below 0
    (holds), one lies above 0 (fails), or one holds 0 (undecided); (d) success ≥ :data:`SUCCESS_GOAL` % at
    every level (point estimates; ``wilson_lower_ok`` says whether every Wilson lower bound is too).
    A goal that needs a missing level is *no data*.

    Parameters
    ----------
    table : dict
        From :func:`dial_table`.

    Returns
    -------
    list of dict
        ``{"id", "kind", "goal", "verdict", "numbers", "reading", ...}``, goals (a)–(d) of each kind in turn.
    """
    out = []
    for kind, k in table["kinds"].items():
        out += [_order_goal(kind, k, "cost", True, "a-cost-order"),
                _order_goal(kind, k, "time_to_merge", False, "b-merge-order"),
                _differences_goal(kind, k), _success_goal(kind, k)]
    return out


# ---------------------------------------------------------------- reports
def now() -> str:
    """The time, UTC, to the second (the date of a report)."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def pct(confidence: float) -> str:
    return f"{100 * confidence:g} %"


def reward_text(table: dict) -> str:
    """The reward the table's runs trained under, as a sentence (none for the paper's reward alone)."""
    over = [r for r in table.get("reward", [{}]) if r]
    if not over:
        return ""
    said = "; ".join(", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v!r}"
                               for k, v in sorted(r.items())) for r in over)
    mixed = " (the runs differ: " + str(len(table["reward"])) + " settings)" if len(table["reward"]) > 1 else ""
    return f"Reward: the paper's, with {said}{mixed} (docs/modelling.md#a-price-on-time). "


def dial_markdown(table: dict, goals: list[dict], command: str = "", date: str = "") -> str:
    """The dial's table, differences and goals as Markdown (``table.md``'s style: ``mean [interval]``)."""
    cov = pct(table["confidence"])
    group = table.get("group", "dial")
    title = "" if group == "dial" else f", trained with the tight-merge cost (`{group}/`)"
    if any(table.get("reward", [{}])):
        title += " and a reward changed from the paper's"
    lines = [f"### The risk dial at {table['density']} density{title}", ""]
    if command or date:
        lines += [f"Written by `{command}` on {date}." if command else f"Written on {date}.", ""]
    lines += [f"| policy | risk % | seeds | episodes | success % [Wilson {cov}] | cost [{cov}] | merge s [{cov}] | "
              f"headway s [{cov}] |", "|---|---|---|---|---|---|---|---|"]
    for kind, k in table["kinds"].items():
        for risk, lv in zip(table["risks"], k["levels"]):
            if lv is None:
                lines.append(f"| {kind} | {risk} | — | — | — | — | — | — |")
                continue
            eps = "/".join(str(e) for e in sorted(set(lv["episodes"])))
            lines.append(f"| {kind} | {risk} | {' '.join(map(str, lv['seeds']))} | {eps} per seed | "
                         f"{interval_text(lv['success'], 1)} | {interval_text(lv['cost'], 3)} | "
                         f"{interval_text(lv['time_to_merge'], 2)} | "
                         f"{interval_text(lv.get('merge_headway') or {'mean': None}, 2)} |")
    lines += ["", f"| policy | difference (claimed < 0) | mean [{cov}] | resampled | interval |",
              "|---|---|---|---|---|"]
    for kind, k in table["kinds"].items():
        for name in DIFFERENCES:
            d = k["differences"].get(name)
            if d is None:
                lines.append(f"| {kind} | {DIFFERENCES[name][3]} | — | — | a level is missing |")
                continue
            where = {"claimed": "below 0", "opposite": "above 0", None: "contains 0"}[d.get("direction")]
            lines.append(f"| {kind} | {d['definition']} | {interval_text(d, DIGITS[name])} | "
                         f"{'paired' if d['paired'] else 'independent'} | {where} |")
    lines += ["", "| policy | goal | verdict | numbers | reading |", "|---|---|---|---|---|"]
    lines += [f"| {g['kind']} | ({g['id'][0]}) {g['goal']} | **{g['verdict']}** | {g['numbers']} | {g['reading']} |"
              for g in goals]
    res = f"{table['resamples']:,}".replace(",", " ")
    lines += ["", f"Cost counted: {table.get('cost_counted', GROUPS['dial'])}. {reward_text(table)}"
              f"Success % pools every episode of every seed with the Wilson score interval. Cost (per episode), "
              f"merge s (time to merge, successful episodes) and headway s (the smaller time headway of the "
              f"merge, successful episodes; — where the evaluations did not record it) are means over seeds of "
              f"per-seed means with a "
              f"hierarchical percentile bootstrap ({res} resamples, generator seed {table['seed']}): seeds drawn "
              "with replacement, then episodes within each drawn seed (with one seed, its episodes only). The "
              "differences are signed so that the paper's claim is negative: cost(risk 10) − cost(risk 90) and "
              "time to merge(risk 90) − time to merge(risk 10). The conditioned policy's levels share seeds and "
              "scenes and are resampled paired (the same seeds and episode indices for both levels); the "
              "per-level policies are separate runs and are resampled independently."]
    if table["missing"]:
        lines += ["", "Missing (no evaluation found): " + ", ".join(table["missing"]) + "."]
    return "\n".join(lines) + "\n"


def write_dial_report(root: str | os.PathLike, out_dir: str | os.PathLike | None = None, density: str = "medium",
                      confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                      seed: int = 0, group: str = "dial") -> dict[str, Path]:
    """Write ``dial.md`` and ``dial.json`` (the table, the goals, the command, the date, the commit) atomically.

    Parameters
    ----------
    root : path
        The data root (:func:`dial_table`).
    out_dir : path, optional
        Where the files go (created if missing); default ``root/<group>/``.
    density, confidence, resamples, seed, group
        As :func:`dial_table`.

    Returns
    -------
    dict
        ``{"md", "json"} -> path``.

    Raises
    ------
    ValueError
        If there are no dial runs under ``root`` (nothing is written).
    """
    root = Path(root)
    table = dial_table(root, density, confidence, resamples, seed, group)
    return write_report(Path(out_dir) if out_dir is not None else root / group, "dial", table, dial_goals(table),
                        dial_markdown)


def write_report(out: Path, stem: str, table: dict, goals: list[dict], markdown) -> dict[str, Path]:
    """``out/<stem>.md`` (``markdown(table, goals, command, date)``) and ``out/<stem>.json`` (the table, the goals,
    the command, the date, the commit), written atomically; ``{"md", "json"} -> path``."""
    command, date = invocation(), now()
    out.mkdir(parents=True, exist_ok=True)
    paths = {"md": out / f"{stem}.md", "json": out / f"{stem}.json"}
    atomic_write_text(paths["md"], markdown(table, goals, command, date))
    atomic_write_json(paths["json"], {**table, "goals": goals, "command": command, "date": date,
                                      "commit": git_commit()})
    return paths


__all__ = ["DIAL_RISKS", "DIFFERENCES", "GROUPS", "KINDS", "SUCCESS_GOAL", "VERDICTS", "as_trained", "check_density",
           "check_group", "dial_goals", "dial_markdown", "dial_sources", "dial_table", "episode_arrays",
           "hierarchical_bootstrap", "interval_text",
           "mean_cell", "number_text", "rate_cell", "read_group", "trained_cost", "write_dial_report",
           "write_report"]
