"""What a sweep directory holds, evaluated and tabulated in the paper's layout (paper §VI, Tables II-V).

:func:`discover_runs` finds every ``<method>/seed<k>/policy.pt`` (and every evaluated
hand-written agent); :func:`evaluate_runs` evaluates each at each density
(:mod:`mergelab.run.evaluate`, cached as ``eval_<density>.json`` beside the policy; a
cache is never replaced by a shorter evaluation); :func:`results_table` averages the
paper's metrics over seeds and sets the paper's numbers (:mod:`mergelab.run.paper_results`)
beside them; :func:`table_markdown`, :func:`table_csv` and :func:`write_table` print it.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable

import numpy as np

from mergelab.run import paper_results as paper
from mergelab.run.checkpoint import atomic_write_json, atomic_write_text, git_commit, read_json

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


def cached_evaluation(run: Run, density: str, episodes: int, seed_base: int) -> dict | None:
    """The cached evaluation report if it matches (seed base, at least ``episodes`` episodes) and is newer
    than ``policy.pt``; a longer one is cut to its first ``episodes`` episodes (the same scenes, seeds
    ``seed_base + i``, as a shorter evaluation would run), its metrics recomputed."""
    from mergelab.run.evaluate import metrics

    path = eval_path(run, density)
    rep = read_json(path)
    if not isinstance(rep, dict) or rep.get("seed_base") != seed_base or not isinstance(rep.get("episodes"), int):
        return None
    if rep["episodes"] < episodes or rep["episodes"] != len(rep.get("per_episode") or ()):
        return None
    if not run.agent and path.stat().st_mtime < (run.path / "policy.pt").stat().st_mtime:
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

    from mergelab.run.evaluate import evaluate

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
    episodes, seed_base : as :func:`mergelab.run.evaluate.evaluate` (the same scenes for every run).
    jobs : evaluations at once, in worker processes of one torch thread; default ``os.cpu_count()``;
        1 evaluates in this process.
    reuse : read a matching ``eval_<density>.json`` instead of evaluating again.

    Returns
    -------
    dict
        ``(method, seed, density) -> report`` (the ``mergelab evaluate --json`` content).
    """
    from mergelab.run.evaluate import DEFAULT_SEED_BASE

    seed_base = DEFAULT_SEED_BASE if seed_base is None else seed_base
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
def _mean_std(values: list[float]) -> tuple[float | None, float | None]:
    vals = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return None, None
    return float(np.mean(vals)), (float(np.std(vals, ddof=1)) if len(vals) > 1 else None)


def results_table(runs: list[Run], reports: dict, densities: Iterable[str] = paper.DENSITIES) -> dict:
    """The paper's table: each method's four metrics at each density, mean and sample std over seeds.

    Returns
    -------
    dict
        ``{"densities": [...], "metrics": [...], "methods": [{"method", "label", "seeds", "episodes",
        "cells": {metric: {density: {"mean", "std", "n", "values", "paper"}}}, "paper_table"}]}``.
        ``average_time`` averages only the seeds with a successful episode; ``paper`` is the
        paper's number (:func:`mergelab.run.paper_results.paper_value`) or ``None``.
    """
    densities = list(densities)
    methods = []
    for method in sorted({r.method for r in runs}, key=method_sort_key):
        mruns = [r for r in runs if r.method == method]
        prow = paper.paper_row(method)
        cells = {}
        for metric in paper.METRICS:
            cells[metric] = {}
            for d in densities:
                vals = [reports[(r.method, r.seed, d)]["metrics"][metric] for r in mruns
                        if (r.method, r.seed, d) in reports]
                mean, std = _mean_std(vals)
                ref = prow.value(metric, d) if (prow is not None and d in paper.DENSITIES) else None
                cells[metric][d] = {"mean": mean, "std": std, "n": sum(v is not None for v in vals),
                                    "values": vals, "paper": ref}
        eps = sorted({reports[k]["episodes"] for k in reports if k[0] == method})
        methods.append({"method": method, "label": mruns[0].label, "seeds": [r.seed for r in mruns],
                        "episodes": eps, "cells": cells,
                        "paper_table": None if prow is None else
                        f"Table {paper.PAPER_TABLES[prow.table].number} ({prow.table})"})
    return {"densities": densities, "metrics": list(paper.METRICS), "methods": methods}


_DIGITS = {"success_rate": 1, "collision_rate": 3, "average_cost": 2, "average_time": 2}


def _fmt(value: float | None, metric: str) -> str:
    return "—" if value is None else f"{value:.{_DIGITS[metric]}f}"


def table_markdown(table: dict) -> str:
    """The table as Markdown: per method a row of ours (mean ± std over seeds) and a row of the paper's."""
    ds = table["densities"]
    short = {"success_rate": "success %", "collision_rate": "collision", "average_cost": "cost",
             "average_time": "time s"}
    head = ["method", "source"] + [f"{short[m]} {d}" for m in table["metrics"] for d in ds]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table["methods"]:
        n = len(row["seeds"]) if row["seeds"] != [None] else 0
        ours = [row["label"], f"ours ({n} seed{'s' if n != 1 else ''})" if n else "ours"]
        ref = [row["label"], f"paper, {row['paper_table'].split(' (')[0]}" if row["paper_table"] else "paper"]
        for m in table["metrics"]:
            for d in ds:
                c = row["cells"][m][d]
                txt = _fmt(c["mean"], m)
                if c["std"] is not None:
                    txt += f" ± {_fmt(c['std'], m)}"
                ours.append(txt)
                ref.append(_fmt(c["paper"], m))
        lines.append("| " + " | ".join(ours) + " |")
        lines.append("| " + " | ".join(ref) + " |")
    eps = sorted({e for r in table["methods"] for e in r["episodes"]})
    lines.append("")
    lines.append(f"Ours: mean ± sample std over seeds, {'/'.join(map(str, eps))} evaluation episodes per density "
                 "and seed, greedy policy, the method's own shield. Paper: 400 episodes, five seeds, 0.5 M steps; "
                 "— where the paper has no number. Average time: successful episodes, start to goal.")
    return "\n".join(lines) + "\n"


def table_csv(table: dict) -> str:
    """The table as CSV, one row per (method, source) with columns ``<metric>_<density>`` (and ``_std``)."""
    ds, ms = table["densities"], table["metrics"]
    cols = ["method", "label", "source", "seeds"] + [f"{m}_{d}{s}" for m in ms for d in ds for s in ("", "_std")]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in table["methods"]:
        seeds = " ".join(str(k) for k in row["seeds"] if k is not None)
        ours = [row["method"], row["label"], "ours", seeds]
        ref = [row["method"], row["label"], row["paper_table"] or "paper", ""]
        for m in ms:
            for d in ds:
                c = row["cells"][m][d]
                ours += ["" if c["mean"] is None else repr(c["mean"]), "" if c["std"] is None else repr(c["std"])]
                ref += ["" if c["paper"] is None else repr(c["paper"]), ""]
        w.writerow(ours)
        w.writerow(ref)
    return buf.getvalue()


def write_table(out: str | os.PathLike, table: dict) -> dict[str, Path]:
    """Write ``table.md``, ``table.csv`` and ``table.json`` into ``out`` atomically; returns their paths."""
    out = Path(out)
    paths = {"md": out / "table.md", "csv": out / "table.csv", "json": out / "table.json"}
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
