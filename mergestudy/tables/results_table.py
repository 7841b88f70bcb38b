"""What a sweep directory holds, evaluated and tabulated in the paper's layout (paper §VI, Tables II-V).

:func:`discover_runs` finds every ``<method>/seed<k>/policy.pt`` (and every evaluated
hand-written agent); :func:`evaluate_runs` evaluates each at each density
(:mod:`mergelab.training.evaluation`, cached as ``eval_<density>.json`` beside the policy; a
cache is never replaced by a shorter evaluation); :func:`results_table` gives the
paper's metrics (and the time to merge) as means over seeds with confidence intervals
(:mod:`mergestudy.stats`) and sets the paper's numbers (:mod:`mergestudy.paper.tables`)
beside them; :func:`table_markdown`, :func:`table_csv` and :func:`write_table` print it.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import os
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable

import numpy as np

from mergestudy.paper import tables as paper
from mergestudy.tables.coverage_note import coverage_text, table_coverage
from mergelab.training.checkpoint import atomic_write_json, atomic_write_text, git_commit, read_json
from mergestudy.stats import (BOOTSTRAP_RESAMPLES, BOUNDS, ONE_SEED, ONE_SEED_WILSON, OVER_SEEDS, bootstrap_mean_interval,
                              check_confidence, seed_interval,
                              separability, wilson_interval)

METHOD_ORDER = ("dueling-dqn", "sacd", "ppo", "sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple",
                "lattice")
"""Row order of tables and legends (the paper's); other methods follow alphabetically."""


def method_sort_key(method: str) -> tuple:
    """Sort methods as the paper's tables do (:data:`METHOD_ORDER`), unknown ones after, alphabetically."""
    return (METHOD_ORDER.index(method), "") if method in METHOD_ORDER else (len(METHOD_ORDER), method)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


# ---------------------------------------------------------------- runs on disk
@dataclass(frozen=True)
class Run:
    """A trained run (``policy.pt`` in ``path``), or a hand-written agent (``seed`` None) evaluated into ``path``."""

    method: str
    seed: int | None
    path: Path
    label: str

    @property
    def agent(self) -> bool:
        return self.seed is None


def discover_runs(out: str | os.PathLike) -> list[Run]:
    """Every ``<method>/seed<k>/policy.pt`` under the sweep directory ``out``, in table order, and every
    hand-written agent evaluated into ``<agent>/eval_<density>.json`` (``seed`` None).

    Raises
    ------
    FileNotFoundError
        If ``out`` is not a directory.
    """
    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(f"sweep directory {out} does not exist")
    runs = []
    for mdir in out.iterdir():
        if not mdir.is_dir():
            continue
        if any(read_json(f) is not None and "agent" in read_json(f) for f in mdir.glob("eval_*.json")):
            runs.append(Run(mdir.name, None, mdir, mdir.name))  # a hand-written agent evaluated by `table --agents`
        for sdir in mdir.iterdir():
            m = re.fullmatch(r"seed(\d+)", sdir.name)
            if m and (sdir / "policy.pt").exists():
                cfg = read_json(sdir / "config.json") or {}
                runs.append(Run(mdir.name, int(m.group(1)), sdir, str(cfg.get("label") or mdir.name)))
    return sorted(runs, key=lambda r: (method_sort_key(r.method), r.seed))


def eval_path(run: Run, density: str) -> Path:
    """Where the evaluation of ``run`` at ``density`` is cached."""
    return run.path / f"eval_{density}.json"


@functools.lru_cache(maxsize=256)
def _policy_meta(path: str, mtime_ns: int, size: int) -> dict | None:
    """The metadata of the policy file ``path``, as JSON would give it back (cached per file version)."""
    from mergelab.training.evaluation import load_policy_file

    try:
        return json.loads(json.dumps(load_policy_file(path).meta, default=str))
    except (ValueError, FileNotFoundError, OSError, KeyError, TypeError):
        return None


IDENTITY = ("seed", "env_steps", "date", "wall_time")
"""Fields of a policy's metadata that tell one training run's policy from another's."""


def evaluated_policy(rep: dict, path: Path, policy: Path) -> bool:
    """Whether the report ``rep`` (read from ``path``) evaluated the policy now in ``policy``: every
    field of its ``policy_meta`` (the training run's seed, steps, commit, end date, wall time, ...)
    equals the file's, and it has the :data:`IDENTITY` fields; a report without ``policy_meta``
    counts if it is newer than the file. (A fresh clone gives every file the time of the checkout,
    so file times alone cannot tell.)"""
    if not policy.exists():
        return False
    st = policy.stat()
    theirs = rep.get("policy_meta")
    if isinstance(theirs, dict) and all(k in theirs for k in IDENTITY):
        ours = _policy_meta(str(policy), st.st_mtime_ns, st.st_size)
        return ours is not None and all(k in ours and ours[k] == v for k, v in theirs.items())
    return path.stat().st_mtime >= st.st_mtime


def cached_evaluation(run: Run, density: str, episodes: int, seed_base: int) -> dict | None:
    """The cached evaluation report if it matches (seed base, at least ``episodes`` episodes) and is newer
    than ``policy.pt``; a longer one is cut to its first ``episodes`` episodes (the same scenes, seeds
    ``seed_base + i``, as a shorter evaluation would run), its metrics recomputed."""
    from mergelab.training.evaluation import metrics

    path = eval_path(run, density)
    rep = read_json(path)
    if not isinstance(rep, dict) or rep.get("seed_base") != seed_base or not isinstance(rep.get("episodes"), int):
        return None
    if rep["episodes"] < episodes or rep["episodes"] != len(rep.get("per_episode") or ()):
        return None
    if not run.agent and not evaluated_policy(rep, path, run.path / "policy.pt"):
        return None
    if rep["episodes"] > episodes:
        rows = rep["per_episode"][:episodes]
        if [isinstance(r, dict) and r.get("seed") for r in rows] != list(range(seed_base, seed_base + episodes)):
            return None
        try:
            summary = metrics(rows)
        except (KeyError, TypeError, ValueError):  # rows of another layout
            return None
        rep = {**rep, "episodes": episodes, "per_episode": rows, "metrics": summary,
               "first_episodes_of": {"path": str(path), "episodes": len(rep["per_episode"])}}
    return rep


def _evaluate_task(task: tuple) -> tuple:
    """Evaluate one (run, density) in this process and cache the report (a process-pool task)."""
    import torch

    from mergelab.training.evaluation import evaluate

    run, density, episodes, seed_base = task
    torch.set_num_threads(1)
    if run.agent:
        rep = evaluate(agent=run.method, density=density, episodes=episodes, seed_base=seed_base)
    else:
        rep = evaluate(policy=run.path / "policy.pt", density=density, episodes=episodes, seed_base=seed_base)
    run.path.mkdir(parents=True, exist_ok=True)
    atomic_write_json(eval_path(run, density), rep)
    return run, density, rep


def evaluate_runs(runs: list[Run], densities: Iterable[str] = paper.DENSITIES, episodes: int = 400,
                  seed_base: int | None = None, jobs: int | None = None, progress: bool = True,
                  reuse: bool = True) -> dict[tuple[str, int | None, str], dict]:
    """Evaluate every run at every density (docs/modelling.md#evaluation), reusing cached reports.

    Parameters
    ----------
    runs : from :func:`discover_runs` (plus hand-written agents as ``Run(name, None, dir, label)``).
    densities : "high", "medium", "low" (or floats).
    episodes, seed_base : as :func:`mergelab.training.evaluation.evaluate` (the same scenes for every run).
    jobs : evaluations at once, in worker processes of one torch thread; default ``os.cpu_count()``;
        1 evaluates in this process.
    reuse : read a matching ``eval_<density>.json`` instead of evaluating again.

    Returns
    -------
    dict
        ``(method, seed, density) -> report`` (the ``mergelab evaluate --json`` content).
    """
    from mergelab.training.seeds import FINAL_EVAL_SEED_BASE

    seed_base = FINAL_EVAL_SEED_BASE if seed_base is None else seed_base
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r}; expected an integer >= 1")
    densities = list(densities)
    reports, tasks = {}, []
    for run in runs:
        for d in densities:
            rep = cached_evaluation(run, d, episodes, seed_base) if reuse else None
            if rep is not None:
                reports[(run.method, run.seed, d)] = rep
            else:
                tasks.append((run, d, int(episodes), int(seed_base)))
    for run, d, *_ in tasks:  # before any evaluation: a cache is never replaced by a shorter evaluation
        old = read_json(eval_path(run, d))
        longer = old.get("episodes") if isinstance(old, dict) else None
        if isinstance(longer, int) and longer > episodes:
            raise ValueError(f"{eval_path(run, d)} holds a {longer}-episode evaluation that {episodes} episode(s) "
                             f"would replace; evaluate at least {longer} episodes (or move the file)")
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), unit="eval", desc="evaluate", disable=not progress or not tasks)
    jobs = min(jobs or os.cpu_count() or 1, max(len(tasks), 1))
    try:
        if jobs == 1:
            for t in tasks:
                run, d, rep = _evaluate_task(t)
                reports[(run.method, run.seed, d)] = rep
                bar.update(1)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # spawn, not fork: a forked copy of a process that already ran torch threads can hang
            with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
                for run, d, rep in pool.map(_evaluate_task, tasks):
                    reports[(run.method, run.seed, d)] = rep
                    bar.update(1)
    finally:
        bar.close()
    return reports


# ---------------------------------------------------------------- the table
TABLE_METRICS = (*paper.METRICS, "average_time_to_merge")
"""The paper's four metrics, then the time to merge (start to the first step on the main lane), which the
paper does not report: its "average time" numbers match start to goal (docs/modelling.md#evaluation)."""
_RATES = {"success_rate": ("success", 100.0), "collision_rate": ("crashed", 1.0)}
"""Rates counted over episodes: per-episode key, and the scale of the reported number (success in %)."""
_MEANS = {"average_cost": ("cost", False), "average_time": ("time", True),
          "average_time_to_merge": ("time_to_merge", True)}
"""Means: per-episode key, and whether only successful episodes count."""
WILSON = ONE_SEED_WILSON
OVER_EPISODES = ONE_SEED
"""The ``interval`` of a cell: :data:`OVER_SEEDS` (the t interval over its seeds' values), or, for one seed or
one run, the evaluation noise of that one policy: :data:`WILSON` for a rate, :data:`OVER_EPISODES` for a mean."""
_PAPER_DIGITS = {"success_rate": 1, "collision_rate": 3, "average_cost": 2, "average_time": 2}
"""Decimals the paper prints: its number stands for every value that rounds to it."""


def _seed_cell(metric: str, per_seed: list[float], confidence: float) -> dict:
    """The mean over seeds of ``per_seed`` with its t interval (two or more seeds), as a cell."""
    lo, hi = seed_interval(per_seed, confidence, BOUNDS.get(metric, (None, None)))
    return {"mean": float(np.mean(per_seed)), "lo": lo, "hi": hi, "interval": OVER_SEEDS, "per_seed": per_seed}


def _rate_cell(metric: str, reps: list[dict], confidence: float) -> dict:
    """A rate: the mean over seeds of each seed's rate with its t interval over seeds; with one seed (or one
    run), that policy's rate over its episodes with their Wilson interval (its evaluation noise only)."""
    key, scale = _RATES[metric]
    per_seed, k, n = [], 0, 0
    for rep in reps:
        rows = rep.get("per_episode")
        if rows:
            kk, nn = sum(bool(r[key]) for r in rows), len(rows)
        elif rep["metrics"].get(metric) is not None:  # a summary without episodes: its counts
            kk, nn = round(rep["metrics"][metric] / scale * rep["episodes"]), rep["episodes"]
        else:
            continue
        per_seed.append(scale * kk / nn)
        k, n = k + kk, n + nn
    if n == 0:
        return {"mean": None, "lo": None, "hi": None, "n_episodes": 0, "interval": None, "per_seed": []}
    if len(per_seed) >= 2:
        return {**_seed_cell(metric, per_seed, confidence), "k": k, "n_episodes": n}
    lo, hi = wilson_interval(k, n, confidence)
    p = k / n
    return {"mean": scale * p, "lo": scale * lo, "hi": scale * hi, "k": k, "n_episodes": n, "interval": WILSON,
            "per_seed": per_seed, "episode_sd": scale * math.sqrt(p * (1 - p) * n / (n - 1)) if n >= 2 else None}


def _mean_cell(metric: str, reps: list[dict], confidence: float, resamples: int, seed: int) -> dict:
    """The mean over seeds of the per-seed means with its t interval over seeds; with one seed (or one run),
    a bootstrap over that policy's episodes (its evaluation noise only)."""
    key, successful_only = _MEANS[metric]
    per_seed, episodes = [], []
    for rep in reps:
        rows = rep.get("per_episode")
        if rows:
            vals = [float(r[key]) for r in rows if r.get(key) is not None and (r["success"] or not successful_only)]
            if vals:
                per_seed.append(float(np.mean(vals)))
                episodes.append(vals)
        elif rep["metrics"].get(metric) is not None:
            per_seed.append(float(rep["metrics"][metric]))
            episodes.append(None)
    n_episodes = sum(len(v) for v in episodes if v is not None)
    if len(per_seed) >= 2:
        return {**_seed_cell(metric, per_seed, confidence), "n_episodes": n_episodes}
    cell = {"mean": float(np.mean(per_seed)) if per_seed else None, "lo": None, "hi": None,
            "n_episodes": n_episodes, "interval": None, "per_seed": per_seed}
    if per_seed and episodes[0] is not None and len(episodes[0]) >= 2:
        cell["lo"], cell["hi"] = bootstrap_mean_interval(episodes[0], confidence, resamples, seed)
        cell["interval"] = OVER_EPISODES
        cell["episode_sd"] = float(np.std(episodes[0], ddof=1))
    return cell


def _paper_outside(ref: float | None, metric: str, lo: float | None, hi: float | None) -> bool:
    """Whether no value that rounds to the paper's printed ``ref`` lies in ``[lo, hi]``."""
    if ref is None or lo is None or hi is None:
        return False
    half = 0.5 * 10.0 ** -_PAPER_DIGITS[metric]
    return bool(ref + half < lo or ref - half > hi)


def results_table(runs: list[Run], reports: dict, densities: Iterable[str] = paper.DENSITIES,
                  confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> dict:
    """The paper's table with intervals: each method's metrics at each density, over seeds and episodes.

    The training seed is the unit of replication. Every cell is the mean over seeds of one value per seed
    (its success % or collision rate over its episodes, its mean cost, its mean start-to-goal time and
    time to merge over its successful episodes) with the Student t interval over those per-seed values,
    clipped to where the metric can lie (:func:`mergelab.core.intervals.seed_interval`). With one seed (or
    a hand-written driver's one run) there is no spread over seeds to measure: a rate gets the Wilson
    interval of that policy's episodes, a mean a bootstrap over them, both its evaluation noise only.

    Parameters
    ----------
    runs, reports : from :func:`discover_runs` and :func:`evaluate_runs` (or :func:`load_evaluations`).
    densities : the table's columns.
    confidence : coverage of every interval, in (0, 1).
    resamples, seed : of each bootstrap (the same seed gives the same table).

    Returns
    -------
    dict
        ``{"densities", "metrics", "confidence", "resamples", "methods": [{"method", "label", "seeds",
        "episodes", "cells": {metric: {density: cell}}, "paper_table"}]}``; a cell holds ``mean``,
        ``lo``, ``hi``, ``interval`` (:data:`OVER_SEEDS`, :data:`WILSON`, :data:`OVER_EPISODES`, or
        ``None`` where there is none), ``per_seed`` (the per-seed values the interval and the seed-level
        tests read), ``n_seeds`` (= ``n``: seeds with a value), ``n_episodes`` (episodes counted; for the
        times, the successful ones), ``values`` (each seed's reported metric), ``paper`` (the paper's number
        or ``None``) and ``paper_outside`` (the paper's number exists and no value that rounds to it lies in
        ``[lo, hi]``); a rate also holds ``k`` (events counted), and a cell of one seed ``episode_sd``, the
        standard deviation of its per-episode values (its mean's evaluation noise is ``episode_sd² /
        n_episodes``).
    """
    confidence = check_confidence(confidence)
    densities = list(densities)
    methods = []
    for method in sorted({r.method for r in runs}, key=method_sort_key):
        mruns = [r for r in runs if r.method == method]
        prow = paper.paper_row(method)
        cells = {}
        for metric in TABLE_METRICS:
            cells[metric] = {}
            for d in densities:
                reps = [reports[(r.method, r.seed, d)] for r in mruns if (r.method, r.seed, d) in reports]
                cell = (_rate_cell(metric, reps, confidence) if metric in _RATES
                        else _mean_cell(metric, reps, confidence, resamples, seed))
                vals = [rep["metrics"].get(metric) for rep in reps]
                n_seeds = len(cell["per_seed"])
                ref = (prow.value(metric, d) if prow is not None and d in paper.DENSITIES
                       and metric in paper.METRICS else None)
                cells[metric][d] = {**cell, "n_seeds": n_seeds, "n": n_seeds, "values": vals, "paper": ref,
                                    "paper_outside": _paper_outside(ref, metric, cell["lo"], cell["hi"])}
        eps = sorted({reports[k]["episodes"] for k in reports if k[0] == method})
        methods.append({"method": method, "label": mruns[0].label, "seeds": [r.seed for r in mruns],
                        "episodes": eps, "cells": cells,
                        "paper_table": None if prow is None else
                        f"Table {paper.PAPER_TABLES[prow.table].number} ({prow.table})"})
    table = {"densities": densities, "metrics": list(TABLE_METRICS), "confidence": confidence,
             "resamples": int(resamples), "methods": methods}
    table["coverage"] = table_coverage(table)
    return table


_DIGITS = {"success_rate": 1, "collision_rate": 3, "average_cost": 3, "average_time": 2, "average_time_to_merge": 2}
"""Decimals of our numbers (cost: one more than the paper prints, our costs are mostly below 0.02)."""
_SHORT = {"success_rate": "success %", "collision_rate": "collision", "average_cost": "cost",
          "average_time": "time s", "average_time_to_merge": "merge s"}


def _fmt(value: float | None, metric: str, digits: dict = _DIGITS) -> str:
    return "—" if value is None else f"{value:.{digits[metric]}f}"


def cell_text(c: dict, metric: str) -> str:
    """``mean [lo, hi]``, starred where the paper's number lies outside the interval."""
    txt = _fmt(c["mean"], metric)
    if c["lo"] is not None:
        txt += f" [{_fmt(c['lo'], metric)}, {_fmt(c['hi'], metric)}]"
    return txt + ("*" if c["paper_outside"] else "")


def paper_text(value: float | None, metric: str) -> str:
    """The paper's number as the table prints it, with the paper's own decimals (``—`` where it has none)."""
    return _fmt(value, metric, _PAPER_DIGITS) if metric in _PAPER_DIGITS else "—"


def n_seeds(row: dict) -> int:
    """A row's training seeds (0 for a hand-written agent's one run)."""
    return 0 if row["seeds"] == [None] else len(row["seeds"])


def table_markdown(table: dict) -> str:
    """The table as Markdown: per method a row of ours (mean [interval]) and a row of the paper's, a footnote
    that says what each number is, and what these seeds and episodes can separate."""
    ds, ms = table["densities"], table["metrics"]
    head = ["method", "source"] + [f"{_SHORT[m]} {d}" for m in ms for d in ds]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table["methods"]:
        n = n_seeds(row)
        ours = [row["label"], f"ours ({n} seed{'s' if n != 1 else ''})" if n else "ours"]
        ref = [row["label"], f"paper, {row['paper_table'].split(' (')[0]}" if row["paper_table"] else "paper"]
        for m in ms:
            for d in ds:
                ours.append(cell_text(row["cells"][m][d], m))
                ref.append(paper_text(row["cells"][m][d]["paper"], m))
        lines.append("| " + " | ".join(ours) + " |")
        lines.append("| " + " | ".join(ref) + " |")
    notes = [x for note in _footnote(table) for x in ("", note)]  # one paragraph each
    return "\n".join(lines + notes + ["", *_separable_section(table)]) + "\n"


def _footnote(table: dict) -> list[str]:
    """What the numbers of the table are (each paragraph one line)."""
    pct = f"{100 * table['confidence']:g} %"
    eps = sorted({e for r in table["methods"] for e in r["episodes"]})
    seeds = "; ".join(f"{r['label']} {n_seeds(r)} seed{'s' if n_seeds(r) != 1 else ''}" if n_seeds(r)
                      else f"{r['label']} one run" for r in table["methods"])
    one = [r["label"] for r in table["methods"]
           if any(c["interval"] in (OVER_EPISODES, WILSON) for cs in r["cells"].values() for c in cs.values())]
    ttm = [c["mean"] for r in table["methods"] for c in r["cells"].get("average_time_to_merge", {}).values()
           if c["mean"] is not None]
    lo, hi = (f"{min(ttm):.1f}", f"{max(ttm):.1f}") if ttm else ("", "")
    ttm_txt = (f"{lo} s here" if lo == hi else f"{lo}–{hi} s here") if ttm else "not in these evaluations"
    resamples = f"{table['resamples']:,}".replace(",", " ")
    return [
        f"Ours: {seeds}; {'/'.join(map(str, eps))} evaluation episodes per density and seed (the same scenes for "
        f"every method), greedy policy, the method's own shield. A cell is mean [{pct} interval].",
        "Intervals: the training seed is the unit of replication. Every cell over two or more seeds is the mean "
        "of one value per seed (its success %, collision rate, mean cost, mean time s and merge s over its "
        f"successful episodes) with the Student t {pct} interval over those values, clipped to where the metric "
        "can lie (a rate to [0, 100] % or [0, 1], a cost to ≥ 0): it is as wide as the seeds differ, however many "
        "episodes each seed has."
        + (f" For {', '.join(one)} (one seed or one run) there is no spread over seeds to measure: a rate has the "
           f"Wilson interval of that run's episodes and a mean a bootstrap over them ({resamples} resamples), its "
           "evaluation noise only." if one else "")
        + coverage_text(table),
        "\\* the paper's number lies outside our interval (a printed number counts as inside when any value that "
        "rounds to it does).",
        "Time s is start to goal; the paper's \"average time\" column (its text says time to merge) is compared with "
        "it, because the paper's numbers, about 10–12 s, match start to goal, not the time to merge (start to the "
        f"first step on the main lane, {ttm_txt}), shown beside it as merge s.",
        "Paper: 400 episodes, five seeds, 0.5 M steps, no spread given. —: no number (the paper has no such column, "
        "an evaluation did not record the time to merge, or no episode succeeded).",
    ]


def _separable_section(table: dict, reference: str = "sacd-lag-tm", density: str = "medium") -> list[str]:
    """What a rate near the paper's can be told from, and which metrics separate each method from ``reference``."""
    pct = f"{100 * table['confidence']:g} %"
    eps = max((e for r in table["methods"] for e in r["episodes"]), default=400)
    k, seeds = max(1, round(0.005 * eps)), max((n_seeds(r) for r in table["methods"]), default=1)
    lo, hi = wilson_interval(k, eps, table["confidence"])
    text = (f"- Collision rate: {k} collisions in {eps} episodes (rate {k / eps:.3f}, the paper's typical value) has "
            f"a {pct} Wilson interval of [{lo:.3f}, {hi:.3f}], so rates near 0.005 cannot be told apart on one "
            "policy's evaluation")
    if seeds > 1:
        text += (f"; over {seeds} seeds a cell's interval is set by how much the seeds' own rates differ, which no "
                 "number of episodes per seed narrows")
    lines = ["### What these seeds and episodes can separate", "", text + "."]
    labels = {r["method"]: r["label"] for r in table["methods"]}
    if reference in labels and density in table["densities"]:
        for other in labels:
            if other == reference:
                continue
            rows = separability(table, other, reference, [density])
            have = [s for s in rows if None not in (*s["a"], *s["b"])]
            sep = [f"{_SHORT[s['metric']]} ({labels[s['lower']]} lower)" for s in have if s["separated"]]
            same = [_SHORT[s["metric"]] for s in have if not s["separated"]]
            none = [_SHORT[s["metric"]] for s in rows if s not in have]
            lines.append(f"- {labels[other]} against {labels[reference]} at {density} density: separated: "
                         f"{', '.join(sep) or 'none'}; not separated: {', '.join(same) or 'none'}"
                         + (f"; no interval for one of them: {', '.join(none)}" if none else "") + ".")
    outside = []
    for r in table["methods"]:
        for m in table["metrics"]:
            for d in table["densities"]:
                c = r["cells"][m][d]
                if c["paper_outside"]:
                    outside.append(f"{r['label']} {_SHORT[m]} {d}")
    lines.append(f"- The paper's number lies outside our interval for: {', '.join(outside) or 'no cell'}.")
    return lines


def table_csv(table: dict) -> str:
    """The table as CSV, one row per (method, source) with columns ``<metric>_<density>`` and its ``_lo``, ``_hi``."""
    ds, ms = table["densities"], table["metrics"]
    cols = ["method", "label", "source", "seeds"] + [f"{m}_{d}{s}" for m in ms for d in ds for s in ("", "_lo", "_hi")]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    num = lambda v: "" if v is None else repr(v)  # noqa: E731
    for row in table["methods"]:
        seeds = " ".join(str(k) for k in row["seeds"] if k is not None)
        ours = [row["method"], row["label"], "ours", seeds]
        ref = [row["method"], row["label"], row["paper_table"] or "paper", ""]
        for m in ms:
            for d in ds:
                c = row["cells"][m][d]
                ours += [num(c["mean"]), num(c["lo"]), num(c["hi"])]
                ref += [num(c["paper"]), "", ""]
        w.writerow(ours)
        w.writerow(ref)
    return buf.getvalue()


def write_table(out: str | os.PathLike, table: dict, stem: str = "table") -> dict[str, Path]:
    """Write ``<stem>.md``, ``.csv`` and ``.json`` into ``out`` atomically; returns their paths."""
    out = Path(out)
    paths = {"md": out / f"{stem}.md", "csv": out / f"{stem}.csv", "json": out / f"{stem}.json"}
    atomic_write_text(paths["md"], table_markdown(table))
    atomic_write_text(paths["csv"], table_csv(table))
    atomic_write_json(paths["json"], {**table, "commit": git_commit(), "date": _now(), "cores": os.cpu_count()})
    return paths


def episode_costs(runs: list[Run], reports: dict, density: str = "medium") -> dict[str, np.ndarray]:
    """Per-episode costs of each method at ``density``, pooled over seeds, from the evaluation reports."""
    out: dict[str, list] = {}
    for r in runs:
        rep = reports.get((r.method, r.seed, density))
        if rep is not None:
            out.setdefault(r.method, []).extend(float(e["cost"]) for e in rep["per_episode"])
    return {m: np.array(v) for m, v in sorted(out.items(), key=lambda kv: method_sort_key(kv[0]))}


def load_evaluations(runs: list[Run], densities: Iterable[str] = paper.DENSITIES) -> dict:
    """Whatever evaluation reports are cached beside the runs, ``(method, seed, density) -> report``."""
    reports = {}
    for r in runs:
        for d in densities:
            rep = read_json(eval_path(r, d))
            if rep is not None:
                reports[(r.method, r.seed, d)] = rep
    return reports
