"""The sensitivity study of the prediction coefficient σ and the generalisation study, as tables (paper §VIII-C,
§VIII-D), and how their final evaluations fail.

The checks of both studies are :mod:`mergestudy.claims.study_claims`; this module sets their numbers out as
the tables the README quotes, read from the same files and cells, so that a table and a check never give
two numbers for one quantity:

- :func:`sigma_table`: per σ, the training-log values (learning speed, final training return and cost,
  :func:`mergestudy.claims.study_claims.sigma_log_values`) and the final evaluations (success at each
  density, cost at medium: :func:`mergestudy.claims.study_claims.sigma_eval_table`), each a mean over
  seeds with its Student t interval over seeds;
- :func:`generalisation_grid_table`: train density × test density, success over seeds with its t interval
  (:func:`mergestudy.claims.study_claims.generalisation_table`) and each seed's rate;
- :func:`failure_breakdown`: how a group's failed episodes fail (:func:`failure_kind`: a timeout, a cost
  failure, a crash), per seed, with the shield's replacements per episode of each kind.

:func:`write_study_tables` writes ``sensitivity/sigma.md`` and ``generalisation/generalisation.md`` (and their
JSON). Nothing is evaluated here.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mergelab.training.checkpoint import atomic_write_json, atomic_write_text, git_commit
from mergestudy.claims import study_claims as S
from mergestudy.claims import verdicts as V
from mergestudy.stats import seed_interval
from mergelab.sim.density import DENSITY_NAMES
from mergestudy.tables.curves import generalisation_groups, parameter_groups

FAILURE_KINDS = ("timeout", "cost", "crash", "other")
"""How a failed episode fails (:func:`failure_kind`)."""
KIND_WORDS = {"timeout": ("timeout", "timeouts"), "cost": ("cost failure", "cost failures"),
              "crash": ("crash", "crashes"), "other": ("other failure", "other failures")}
"""Each kind's name, one and several."""


def episode_duration() -> float:
    """The scenario's episode length [s] (the environment's ``duration``): an episode that reaches it times out."""
    from mergelab.sim.env import OnRampMergeEnv

    return float(OnRampMergeEnv.default_config()["duration"])


def failure_kind(row: dict, duration: float) -> str | None:
    """How one evaluated episode ended: None if it succeeded; ``"crash"`` (a collision); ``"timeout"`` (no
    collision, the episode ran its whole ``duration`` without reaching the goal); ``"cost"`` (no collision,
    it ended before ``duration`` with an episode cost of at least
    :data:`mergelab.core.costs.SUCCESS_MAX_COST`, which counts as a failure); ``"other"`` otherwise."""
    from mergelab.core.costs import SUCCESS_MAX_COST

    if row["success"]:
        return None
    if row.get("crashed"):
        return "crash"
    if float(row.get("time", 0.0)) >= duration - 1e-9:
        return "timeout"
    return "cost" if float(row["cost"]) >= SUCCESS_MAX_COST else "other"


def failure_breakdown(rows_by_seed: dict, duration: float | None = None) -> dict:
    """How the failed episodes of a group fail, from each seed's per-episode rows.

    Parameters
    ----------
    rows_by_seed : dict
        ``seed -> per-episode rows`` (as ``mergelab evaluate --json`` writes them; several densities' rows
        may be joined).
    duration : float, optional
        The episode length (default :func:`episode_duration`).

    Returns
    -------
    dict
        ``{"episodes", "failures", "success_replacements", "kinds": {kind: {"count", "by_seed": {seed: n},
        "replacements"}}}``: the episodes and failed episodes, the shield's mean replacements
        (``interventions``) per successful episode, and per kind of :data:`FAILURE_KINDS` its count, its count per
        seed (seeds with none left out) and its mean replacements per episode (None where it has none).
    """
    duration = episode_duration() if duration is None else float(duration)
    kinds = {k: {"count": 0, "by_seed": {}, "replacements": []} for k in FAILURE_KINDS}
    success, episodes = [], 0
    for seed, rows in rows_by_seed.items():
        for row in rows:
            episodes += 1
            kind = failure_kind(row, duration)
            if kind is None:
                success.append(float(row.get("interventions", 0)))
                continue
            k = kinds[kind]
            k["count"] += 1
            k["by_seed"][seed] = k["by_seed"].get(seed, 0) + 1
            k["replacements"].append(float(row.get("interventions", 0)))
    for k in kinds.values():
        k["replacements"] = float(np.mean(k["replacements"])) if k["replacements"] else None
    return {"episodes": episodes, "failures": sum(k["count"] for k in kinds.values()),
            "success_replacements": float(np.mean(success)) if success else None, "kinds": kinds}


def _rows(runs: list, densities, episodes: int | None) -> dict:
    """``seed -> rows`` of ``runs``' cached evaluations at ``densities`` (each cut to its first ``episodes``)."""
    reports = V.fresh_reports(runs, densities)
    out: dict = {}
    for (method, seed, _), rep in sorted(reports.items(), key=lambda kv: (kv[0][1], kv[0][2])):
        out.setdefault(seed, []).extend(rep["per_episode"][:episodes])
    return out


def _cell(c: dict | None, digits: int) -> dict | None:
    if c is None or c["mean"] is None:
        return None
    return {"mean": c["mean"], "lo": c["lo"], "hi": c["hi"], "per_seed": c.get("per_seed"), "digits": digits}


def _log_cell(vals: dict, digits: int, confidence: float, bounds=(None, None)) -> dict | None:
    x = list(vals.values())
    if not x:
        return None
    lo, hi = seed_interval(x, confidence, bounds) if len(x) >= 2 else (None, None)
    return {"mean": float(np.mean(x)), "lo": lo, "hi": hi, "per_seed": x, "digits": digits}


def sigma_table(results: dict, root: str | os.PathLike, episodes: int | None = 400) -> dict:
    """Per σ, the training-log values and the final evaluations, means over seeds with t intervals.

    Parameters
    ----------
    results : dict
        The results table of ``root/results`` (its SACD-λ-TM row is σ = 5).
    root : path
        The data root holding ``sensitivity/sigma<v>/`` and ``results/``.
    episodes : int, optional
        Episodes per evaluation read for the failure breakdown (the first ones, as the table reads them).

    Returns
    -------
    dict
        ``{"confidence", "budget", "rows": [{"sigma", "key", "seeds", "speed", "return", "cost", "success":
        {density: cell}, "eval_cost", "per_seed_success": {seed: {density: %}}, "failures"}]}``; a cell is
        ``{"mean", "lo", "hi", "per_seed", "digits"}`` or None.
    """
    root, confidence = Path(root), results["confidence"]
    logs, table = S.sigma_log_values(root), S.sigma_eval_table(results, root, confidence)
    rows = []
    for value, key, runs in parameter_groups(root, "sigma"):
        cells = lambda metric, d: V.find_cell(table, key, metric, d)  # noqa: E731
        success = {d: _cell(cells("success_rate", d), 1) for d in DENSITY_NAMES}
        per_seed = {}
        for r in runs:
            reps = V.fresh_reports([r], DENSITY_NAMES)
            per_seed[r.seed] = {d: 100.0 * float(np.mean([e["success"] for e in rep["per_episode"][:episodes]]))
                                for (_, _, d), rep in reps.items()}
        rows.append({"sigma": value, "key": key, "seeds": [r.seed for r in runs],
                     "speed": _log_cell(logs["speed"].get(key, {}), 1, confidence, (0.0, 100.0)),
                     "return": _log_cell(logs["return"].get(key, {}), 2, confidence),
                     "cost": _log_cell(logs["cost"].get(key, {}), 3, confidence, (0.0, None)),
                     "success": success, "eval_cost": _cell(cells("average_cost", "medium"), 3),
                     "per_seed_success": per_seed, "failures": failure_breakdown(_rows(runs, DENSITY_NAMES, episodes))})
    return {"confidence": confidence, "budget": logs["budget"], "rows": rows}


def generalisation_grid_table(results: dict, root: str | os.PathLike, episodes: int | None = 400) -> dict:
    """Train density × test density: success over seeds with its t interval, each seed's rate and how its
    failures fail. ``{"confidence", "rows": [{"train", "seeds", "cells": {test: cell}, "per_seed": {seed: {test:
    %}}, "failures": {test: breakdown}}]}`` (:func:`failure_breakdown` per test density)."""
    root, confidence = Path(root), results["confidence"]
    table = S.generalisation_table(results, root, confidence)
    rows = []
    for train, runs in generalisation_groups(root):
        key = f"train-{train}"
        per_seed, failures = {}, {}
        for test in DENSITY_NAMES:
            by_seed = _rows(runs, [test], episodes)
            failures[test] = failure_breakdown(by_seed)
            for seed, rs in by_seed.items():
                per_seed.setdefault(seed, {})[test] = 100.0 * float(np.mean([e["success"] for e in rs]))
        rows.append({"train": train, "seeds": [r.seed for r in runs], "per_seed": per_seed, "failures": failures,
                     "cells": {t: _cell(V.find_cell(table, key, "success_rate", t), 1) for t in DENSITY_NAMES}})
    return {"confidence": confidence, "rows": rows}


# ---------------------------------------------------------------- Markdown
def _text(c: dict | None) -> str:
    if c is None:
        return "—"
    f = lambda v: f"{v:.{c['digits']}f}"  # noqa: E731
    return f(c["mean"]) + (f" [{f(c['lo'])}, {f(c['hi'])}]" if c["lo"] is not None else "")


def _by_seed(counts: dict) -> str:
    return ", ".join(f"seed {s}: {n}" for s, n in sorted(counts.items()))


def failure_text(b: dict) -> str:
    """A failure breakdown in one sentence."""
    parts = []
    for kind in FAILURE_KINDS:
        k = b["kinds"][kind]
        if k["count"]:
            parts.append(f"{k['count']} {KIND_WORDS[kind][k['count'] != 1]} ({_by_seed(k['by_seed'])}; "
                         f"{k['replacements']:.1f} replacements per episode)")
    succ = "" if b["success_replacements"] is None else \
        f"; a successful episode has {b['success_replacements']:.1f} replacements"
    return f"{b['failures']} of {b['episodes']} episodes fail: " + ("; ".join(parts) or "none") + succ


def _failure_words() -> str:
    from mergelab.core.costs import SUCCESS_MAX_COST

    t = f"{episode_duration():g} s"
    return (f"A timeout runs the whole episode ({t}) without a collision or the goal; a cost failure ends before "
            f"{t} without a collision but with an episode cost of at least {SUCCESS_MAX_COST:g}, which §VII-D "
            "counts as a failure (for instance a RIGHT on the ramp, whose cost is 0.5); a crash is a collision. "
            "Replacements: the shield's interventions per episode (actions it replaced).")


def sigma_markdown(table: dict) -> str:
    """The σ table, each seed's success and the failure breakdown, as Markdown."""
    pct = f"{100 * table['confidence']:g} %"
    steps = f"{table['budget']:,.0f}".replace(",", " ") if table["budget"] else "—"
    lines = ["### Prediction coefficient σ: training and final evaluations", "",
             "| σ | seeds | learning speed, % | final training return | final training cost | success %, low | "
             "success %, medium | success %, high | cost, medium |", "|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        lines.append(f"| {r['sigma']:g} | {len(r['seeds'])} | {_text(r['speed'])} | {_text(r['return'])} | "
                     f"{_text(r['cost'])} | " + " | ".join(_text(r["success"][d]) for d in DENSITY_NAMES)
                     + f" | {_text(r['eval_cost'])} |")
    lines += ["", f"Means over seeds of one value per seed with the Student t {pct} interval over those values. "
              f"Training columns read the first {steps} env steps of every run's logs: learning speed is the mean "
              "greedy success over the evaluations during training, final return and cost the logged training "
              "episodes of the last 10 000 env steps. Success and cost are the final evaluations, every policy "
              "behind the paper's σ = 5 shield.", "", f"Each seed's success %, {' / '.join(DENSITY_NAMES)}:", ""]
    for r in table["rows"]:
        seeds = "; ".join(f"seed {s} " + " / ".join(f"{v[d]:.2f}" for d in DENSITY_NAMES if d in v)
                          for s, v in sorted(r["per_seed_success"].items()))
        lines.append(f"- σ = {r['sigma']:g}: {seeds}.")
    lines += ["", "How the final evaluations fail (every seed, all three densities):", ""]
    lines += [f"- σ = {r['sigma']:g}: {failure_text(r['failures'])}." for r in table["rows"]]
    lines += ["", _failure_words()]
    return "\n".join(lines) + "\n"


def generalisation_markdown(table: dict) -> str:
    """The generalisation grid, each seed's success and how each row fails, as Markdown."""
    pct = f"{100 * table['confidence']:g} %"
    lines = ["### Generalisation: trained at one density, tested at all three", "",
             "| trained at | seeds | " + " | ".join(f"tested at {d}" for d in DENSITY_NAMES) + " |",
             "|---|---|" + "---|" * len(DENSITY_NAMES)]
    for r in table["rows"]:
        lines.append(f"| {r['train']} | {len(r['seeds'])} | " + " | ".join(_text(r["cells"][d]) for d in DENSITY_NAMES)
                     + " |")
    lines += ["", f"Success %: the mean over seeds of each seed's rate with the Student t {pct} interval over seeds "
              "(the training seed is the unit of replication), each seed on the same scenes at every density.",
              "", f"Each seed's success %, {' / '.join(DENSITY_NAMES)}, and how its row's failures fail:", ""]
    for r in table["rows"]:
        seeds = "; ".join(f"seed {s} " + " / ".join(f"{v[d]:.2f}" for d in DENSITY_NAMES if d in v)
                          for s, v in sorted(r["per_seed"].items()))
        fails = "; ".join(f"at {d}, {failure_text(b)}" for d, b in r["failures"].items() if b["failures"])
        lines.append(f"- trained at {r['train']}: {seeds}. {fails[0].upper() + fails[1:] if fails else ''}.")
    lines += ["", _failure_words()]
    return "\n".join(lines) + "\n"


def write_study_tables(results: dict, root: str | os.PathLike, episodes: int | None = 400) -> dict[str, Path]:
    """Write ``root/sensitivity/sigma.md|json`` and ``root/generalisation/generalisation.md|json`` (where their runs
    exist) atomically; returns ``{"sigma_md", "sigma_json", "generalisation_md", "generalisation_json"} -> path``
    for those written."""
    root, paths = Path(root), {}
    for name, build, markdown in (("sigma", sigma_table, sigma_markdown),
                                  ("generalisation", generalisation_grid_table, generalisation_markdown)):
        folder = root / ("sensitivity" if name == "sigma" else "generalisation")
        if not folder.is_dir():
            continue
        table = build(results, root, episodes)
        if not table["rows"]:
            continue
        paths[f"{name}_md"], paths[f"{name}_json"] = folder / f"{name}.md", folder / f"{name}.json"
        atomic_write_text(paths[f"{name}_md"], markdown(table))
        atomic_write_json(paths[f"{name}_json"], {**table, "commit": git_commit()})
    return paths


__all__ = ["FAILURE_KINDS", "episode_duration", "failure_breakdown", "failure_kind", "failure_text", "generalisation_grid_table",
           "generalisation_markdown", "sigma_markdown", "sigma_table", "write_study_tables"]
