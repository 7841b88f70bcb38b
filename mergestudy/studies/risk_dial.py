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

:func:`dial_table` gives, per kind and level (the cells of :mod:`mergestudy.studies.dial_cells`), the success
rate, the mean episode cost and the mean time to merge (successful episodes) as means over training seeds of one value per seed, with the Student t
interval over those values (:func:`mergelab.core.intervals.seed_interval`, the interval of every summary of
several training runs: the training seed is the unit of replication); with one seed, the evaluation noise
of that one policy (Wilson for its success rate, a bootstrap over its episodes for its means), labelled so.
Two differences say whether the dial moves the policy, both signed so that the paper's claim is a
**negative** number:

- ``cost``: cost(risk 10) − cost(risk 90), claimed < 0 (the conservative user pays less cost);
- ``time_to_merge``: time to merge(risk 90) − time to merge(risk 10), claimed < 0 (the aggressive user
  merges sooner).

The conditioned policy's levels are one network on the same seeds and scenes, so their difference is
**paired**: per seed, the difference of its two levels' means over the scenes both evaluated, and the t
interval of those per-seed differences (:func:`mergelab.core.intervals.paired_interval`), with the one-sided
paired t test (:func:`mergestudy.stats.paired_test`); the per-level policies are independent runs, whose
difference has Welch's t interval and test (:func:`mergelab.core.intervals.welch_interval`,
:func:`mergestudy.stats.welch_test`). :func:`dial_goals` turns the table into verdicts (holds / fails /
undecided / no data, as :mod:`mergestudy.claims.paper_claims`). Where a difference's interval holds 0, goal
(c)'s reading says what the seed-level test could see: its power for a stated smallest effect of interest
(:data:`mergestudy.stats.SMALLEST_EFFECTS`: 0.1 s of time to merge, 0.005 of cost) at the spread between
seeds measured and the seeds used, and the seeds that would give 80 % power
(:func:`mergestudy.stats.power_statement`): the answer to "would more seeds decide it?".

:func:`write_dial_report` writes them as Markdown and JSON. The cost-limit study reads its runs the same way
(:mod:`mergestudy.studies.eta_sensitivity`). Nothing here evaluates a policy: every number is read from the files the campaign
leaves.
"""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from mergelab.core.checks import check_integer
from mergelab.training.checkpoint import atomic_write_json, atomic_write_text, git_commit
from mergestudy.studies.dial_records import (as_trained, episode_arrays, group_rewards, read_group,
                                             trained_cost)
from mergelab.training.provenance import invocation
from mergestudy.stats import (BOOTSTRAP_RESAMPLES, ONE_SEED, ONE_SEED_WILSON, SMALLEST_EFFECTS, check_confidence,
                              separated)
from mergestudy.studies.dial_cells import DIFFERENCES, difference_cell, level_cell, mean_cell, rate_cell
from mergestudy.paper.tables import DENSITIES
from mergestudy.experiments.campaign import DIAL_RISKS
from mergestudy.claims.verdicts import VERDICTS

GROUPS = {"dial": "the paper's cost",
          "dial-tight": "the paper's cost plus the tight-merge term c_h, success judged on that cost as in training"}
"""The dial's groups of runs (directories of a data root) and the cost each was trained under."""
KINDS = ("per-level", "conditioned")
"""The two kinds of dial policy: one run per level (``dial/risk<r>``), one risk-conditioned run
(``dial/conditioned``)."""
SUCCESS_GOAL = 97.0
"""Success rate [%] the dial may not trade away at any level (goal d)."""

def check_resamples(resamples) -> int:
    """``resamples`` as an int if it is an integer >= 1; else ``ValueError``."""
    return check_integer("resamples", resamples, 1)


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
        (% as :func:`rate_cell`: ``mean`` over seeds, ``lo``/``hi``, ``k`` of ``n``, ``per_seed``), ``cost``
        and ``time_to_merge`` (as :func:`mean_cell`: ``mean`` over seeds of the per-seed means, ``lo``/``hi``
        of the t interval over seeds, ``per_seed``, ``n_episodes`` counted, ``interval``); a level without
        runs is ``None`` and named in ``missing``. ``reward`` lists the distinct reward overrides the runs
        trained under (``[{}]``: the paper's reward). A difference (of :data:`DIFFERENCES`, claimed negative)
        holds ``mean``, ``lo``, ``hi``, ``p`` (one-sided, in the claimed direction; None with one seed),
        ``paired``, ``interval``, ``direction`` (``"claimed"``, ``"opposite"`` or None: its interval holds
        0), ``excludes_zero`` and, where both sides have two or more seeds, ``power``: the seed-level
        test's power for the smallest effect of interest (:data:`mergestudy.stats.SMALLEST_EFFECTS`) at the
        spread between seeds measured and the seeds used, and the seeds per level (pairs) for 80 % power
        (:func:`mergestudy.stats.power_statement`).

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
            levels.append(level_cell(risk, where, found, confidence, resamples, seed) if found else None)
            if not found:
                lost.append(where)
        by_risk = {lv["risk"]: lv for lv in levels if lv is not None}
        diffs = {}
        for name, (_, ra, rb, _) in DIFFERENCES.items():
            if ra in by_risk and rb in by_risk:
                diffs[name] = difference_cell(name, by_risk[ra], by_risk[rb], kind == "conditioned", confidence,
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
                        + (f", one-sided p = {d['p']:.2g}" if d.get("p") is not None else "")
                        + ("" if d["direction"] else power_text(d.get("power"), d["name"])) for d in diffs)
    return {**head, "verdict": verdict, "numbers": numbers, "reading": reading}


def power_text(power: dict | None, name: str) -> str:
    """What the seed-level test of a difference could see, in words (:func:`mergestudy.stats.power_statement`)."""
    if power is None:  # a side with one seed: no spread between seeds to measure
        return ""
    unit = " s" if name == "time_to_merge" else ""
    effect = f"{power['effect']:g}{unit}"
    seeds = "training seeds" if power["paired"] else "training seeds per level"
    need = (f"about {power['seeds_for_80']} {seeds} would give 80 %" if power["seeds_for_80"] is not None else
            "no practical number of seeds gives 80 %")
    return (f" (smallest effect of interest {effect}: at this spread between seeds the one-sided test on "
            f"{power['seeds']} {seeds} has a power of {100 * power['power']:.0f} % to detect it; {need})")


def _success_goal(kind: str, k: dict) -> dict:
    """Goal (d): success >= :data:`SUCCESS_GOAL` % at every level (point estimate), and its interval's lower bound."""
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
        reading += ("; the interval's lower bound is ≥ " if all(lower_ok) else "; the interval's lower bound is < ") + \
            f"{SUCCESS_GOAL:g} % at " + ("every level" if all(lower_ok) else "risk " + ", ".join(
                str(lv["risk"]) for lv, ok in zip(levels, lower_ok) if not ok) + " %")
    if k["missing"]:
        reading += f"; missing: {', '.join(k['missing'])}"
    return {**head, "verdict": verdict, "numbers": numbers, "lower_ok": all(lower_ok) if levels else None,
            "reading": reading}


def dial_goals(table: dict) -> list[dict]:
    """The dial's goals, per policy kind, each a verdict with its numbers and a reading.

    (a) average cost strictly increases from risk 10 to 50 to 90 % (the means; ``difference_excludes_zero``
    says whether the interval of cost(10) − cost(90) lies below 0); (b) the time to merge strictly decreases
    (likewise for time to merge(90) − time to merge(10)); (c) both differences' intervals lie below 0
    (holds), one lies above 0 (fails), or one holds 0 (undecided); (d) success ≥ :data:`SUCCESS_GOAL` % at
    every level (point estimates; ``lower_ok`` says whether every interval's lower bound is too).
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
    lines += [f"| policy | risk % | seeds | episodes | success % [{cov}] | cost [{cov}] | merge s [{cov}] | "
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
    lines += ["", f"| policy | difference (claimed < 0) | mean [{cov}] | p (one-sided) | compared | interval |",
              "|---|---|---|---|---|---|"]
    for kind, k in table["kinds"].items():
        for name in DIFFERENCES:
            d = k["differences"].get(name)
            if d is None:
                lines.append(f"| {kind} | {DIFFERENCES[name][3]} | — | — | — | a level is missing |")
                continue
            where = {"claimed": "below 0", "opposite": "above 0", None: "contains 0"}[d.get("direction")]
            p = "—" if d.get("p") is None else f"{d['p']:.2g}"
            how = ("paired" if d["paired"] else "independent") + (", one seed: evaluation noise only"
                                                                   if d.get("interval") == ONE_SEED else "")
            lines.append(f"| {kind} | {d['definition']} | {interval_text(d, DIGITS[name])} | {p} | {how} | {where} |")
    lines += ["", "| policy | goal | verdict | numbers | reading |", "|---|---|---|---|---|"]
    lines += [f"| {g['kind']} | ({g['id'][0]}) {g['goal']} | **{g['verdict']}** | {g['numbers']} | {g['reading']} |"
              for g in goals]
    res = f"{table['resamples']:,}".replace(",", " ")
    one = any(c.get("interval") in (ONE_SEED, ONE_SEED_WILSON) for k in table["kinds"].values()
              for lv in k["levels"] if lv is not None for c in (lv["success"], lv["cost"], lv["time_to_merge"]))
    effects = "; ".join(f"{'time to merge' if n == 'time_to_merge' else n} {v:g}{' s' if n == 'time_to_merge' else ''}"
                        for n, v in SMALLEST_EFFECTS.items() if n in DIFFERENCES)
    lines += ["", f"Cost counted: {table.get('cost_counted', GROUPS['dial'])}. {reward_text(table)}"
              "The training seed is the unit of replication: success %, cost (per episode), merge s (time to "
              "merge, successful episodes) and headway s (the smaller time headway of the merge, successful "
              "episodes; — where the evaluations did not record it) are means over seeds of one value per seed, "
              f"with the Student t {cov} interval over those values (a rate clipped to [0, 100] %, a cost to ≥ 0)"
              + (f"; with one seed, that policy's evaluation noise (success: the Wilson interval of its episodes; "
                 f"means: a bootstrap over them, {res} resamples, generator seed {table['seed']})" if one else "")
              + ". The differences are signed so that the paper's claim is negative: cost(risk 10) − cost(risk 90) "
              "and time to merge(risk 90) − time to merge(risk 10). The conditioned policy's levels are one "
              "network on the same seeds and scenes and are compared paired (per seed, the difference of its two "
              "levels' means over the same scenes; the t interval and one-sided paired t test of those "
              "differences); the per-level policies are separate runs, compared by Welch's t interval and "
              "one-sided test. Where a difference's interval holds 0, goal (c) states the power of that test for "
              f"a smallest effect of interest ({effects}) at the spread between seeds measured, and the seeds "
              "that would give 80 %."]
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
           "interval_text", "power_text",
           "mean_cell", "number_text", "rate_cell", "read_group", "trained_cost", "write_dial_report",
           "write_report"]
