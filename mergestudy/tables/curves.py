"""Curves and final numbers over seeds: logs and evaluations averaged with a Student-t 95 % interval.

The paper's training-curve figures (§VI-C and §VI-D, "the shadow area is the
confidence interval of 95 % over five runs"), its sensitivity figures (§VI-E)
and its generalisation figure (§VI-F) all show a mean over seeds and an
interval. Here the interval is the Student-t interval of the mean,
``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` over the ``n`` seeds
(:func:`mergelab.core.intervals.t_interval`, the interval of every summary of
several training runs): with three to five seeds a percentile bootstrap of the
mean can only take a handful of distinct values and is too narrow.

:func:`campaign_groups` reads the layout of a training campaign: ``results/<method>/seed<k>/``,
``sensitivity/<parameter><value>/seed<k>/`` and ``generalisation/train-<density>/seed<k>/``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path
from typing import Iterable

import numpy as np

from mergelab.core.checks import check_integer
from mergelab.core.intervals import t_interval
from mergelab.sim.density import DENSITY_NAMES
from mergelab.training.logs import read_log
from mergestudy.stats import BOUNDS
from mergestudy.tables.results_table import Run, method_sort_key
from mergelab.training.run_files import CONFIG_FILE, LOG_FILE

CURVE_COLUMNS = ("return", "cost", "crash")
"""``log.csv`` columns of the paper's training-curve figure: average reward, average cost, crash ratio."""


def moving_average(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` non-NaN values up to each point (``window`` 1: unchanged)."""
    window = check_integer("window", window, 1)
    y = np.asarray(y, dtype=float)
    out = np.full_like(y, np.nan)
    for i in range(len(y)):
        seg = y[max(0, i - window + 1): i + 1]
        seg = seg[~np.isnan(seg)]
        out[i] = seg.mean() if len(seg) else np.nan
    return out


def seed_band(steps: list[np.ndarray], values: list[np.ndarray], confidence: float = 0.95) -> dict:
    """Curves of several seeds on the union of their steps, with their mean and t-interval.

    Parameters
    ----------
    steps, values : one array of env steps and one of values per seed (same lengths per seed).

    Returns
    -------
    dict
        ``{"env_steps", "mean", "lower", "upper", "n"}``; a seed without a value at a step counts as
        missing there (see :func:`t_interval`).
    """
    grid_steps = np.unique(np.concatenate([np.asarray(s, dtype=float) for s in steps])) if steps else np.array([])
    grid = np.full((len(steps), len(grid_steps)), np.nan)
    for i, (s, v) in enumerate(zip(steps, values)):
        grid[i, np.searchsorted(grid_steps, np.asarray(s, dtype=float))] = v
    mean, lo, hi, n = t_interval(grid, confidence)
    return {"env_steps": grid_steps, "mean": mean, "lower": lo, "upper": hi, "n": n}


def training_curves(runs: list[Run], columns: Iterable[str] = CURVE_COLUMNS, smooth: int = 1,
                    confidence: float = 0.95, log_name: str = LOG_FILE) -> dict:
    """Each method's training curves, mean and t-interval over seeds, against env steps.

    Parameters
    ----------
    runs : from :func:`discover_runs` (hand-written agents are ignored).
    columns : ``log.csv`` columns (default: average reward, average cost, crash ratio).
    smooth : trailing moving average over this many log rows, per seed, before averaging.
    log_name : the log file of each run: ``log.csv`` (training episodes) or ``eval_log.csv``
        (greedy evaluations during training).

    Returns
    -------
    dict
        ``method -> {"label", "env_steps", "seeds", column: {"mean", "lower", "upper", "n"}}`` on
        the union of the seeds' ``env_steps`` (a seed without a row there counts as missing).
    """
    columns = list(columns)
    curves = {}
    for method in sorted({r.method for r in runs if not r.agent}, key=method_sort_key):
        found = [(r, read_log(r.path / log_name)) for r in runs
                 if r.method == method and (r.path / log_name).exists()]
        found = [(r, lg) for r, lg in found if lg]
        if not found:
            continue
        mruns, logs = [r for r, _ in found], [lg for _, lg in found]
        entry = {"label": mruns[0].label, "seeds": [r.seed for r in mruns]}
        for col in columns:
            for r, lg in found:
                if col not in lg:
                    raise ValueError(f"column={col!r} is not in {r.path / log_name} (columns: {sorted(lg)})")
            band = seed_band([lg["env_steps"] for lg in logs], [moving_average(lg[col], smooth) for lg in logs],
                             confidence)
            entry["env_steps"] = band.pop("env_steps")
            entry[col] = band
        entry.setdefault("env_steps", np.unique(np.concatenate([lg["env_steps"] for lg in logs])))
        curves[method] = entry
    return curves


def cumulative_collisions(log: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(env_steps, collisions since step 0)`` of one training log (:func:`read_log`).

    Uses ``crashes_total`` when the log has it (every row finite); otherwise accumulates
    ``crash x (episodes - previous episodes)`` (``crash`` is the fraction of the epoch's episodes
    that ended in a collision, ``episodes`` the episodes so far), an epoch without episodes
    (``crash`` NaN) counting 0.

    Raises
    ------
    ValueError
        If the log has neither ``crashes_total`` nor both ``crash`` and ``episodes``.
    """
    steps = np.asarray(log.get("env_steps", []), dtype=float)
    total = log.get("crashes_total")
    if total is not None and len(total) and np.all(np.isfinite(total)):
        return steps, np.asarray(total, dtype=float)
    if "crash" not in log or "episodes" not in log:
        raise ValueError(f"log columns {sorted(log)}: expected crashes_total, or crash and episodes")
    episodes = np.nan_to_num(np.asarray(log["episodes"], dtype=float))
    ended = np.diff(np.concatenate([[0.0], episodes]))
    per_epoch = np.round(np.nan_to_num(np.asarray(log["crash"], dtype=float)) * ended)
    return steps, np.cumsum(per_epoch)


def has_collision_counts(log: dict) -> bool:
    """Whether :func:`cumulative_collisions` can count the collisions of ``log``."""
    return bool(log) and ("crashes_total" in log or {"crash", "episodes"} <= set(log))


def collision_curves(runs: list[Run], confidence: float = 0.95) -> dict:
    """Each method's cumulative training collisions, mean and t-interval over seeds, against env steps.

    Returns
    -------
    dict
        ``method -> {"label", "env_steps", "seeds", "finals", "collisions": {"mean", "lower", "upper",
        "n"}}`` (``finals``: each seed's count at its last log row), in the order of ``runs``'
        methods; runs whose log cannot be counted are left out.
    """
    curves = {}
    for method in dict.fromkeys(r.method for r in runs if not r.agent):
        found = []
        for r in runs:
            if r.method == method and (r.path / LOG_FILE).exists():
                log = read_log(r.path / LOG_FILE)
                if has_collision_counts(log):
                    found.append((r, cumulative_collisions(log)))
        if not found:
            continue
        band = seed_band([s for _, (s, _) in found], [t for _, (_, t) in found], confidence)
        curves[method] = {"label": found[0][0].label, "env_steps": band.pop("env_steps"),
                          "seeds": [r.seed for r, _ in found],
                          "finals": [int(t[-1]) if len(t) else 0 for _, (_, t) in found], "collisions": band}
    return curves


FINAL_METRICS = ("success_rate", "collision_rate", "average_cost")
"""Evaluation metrics of the sensitivity figures (success in %, collisions and cost per episode)."""


def final_metrics(runs: list[Run], reports: dict, density: str, metrics: Iterable[str] = FINAL_METRICS,
                  confidence: float = 0.95) -> dict:
    """Each method's evaluation metrics at ``density``: the seeds' values, their mean and t-interval.

    Parameters
    ----------
    reports : ``(method, seed, density) -> report`` (:func:`mergestudy.tables.results_table.load_evaluations`).

    Returns
    -------
    dict
        ``method -> {"label", "seeds", metric: {"mean", "lower", "upper", "n", "values"}}`` for the
        methods with at least one report at ``density``, in the order of ``runs``' methods; the interval
        is clipped to where the metric can lie (:data:`mergestudy.stats.BOUNDS`: a rate to [0, 100] % or
        [0, 1]), as every table cell's is.
    """
    metrics = list(metrics)
    out = {}
    for method in dict.fromkeys(r.method for r in runs):
        found = [(r, reports[(r.method, r.seed, density)]) for r in runs
                 if r.method == method and (r.method, r.seed, density) in reports]
        if not found:
            continue
        entry = {"label": found[0][0].label, "seeds": [r.seed for r, _ in found]}
        for m in metrics:
            vals = np.array([float(rep["metrics"].get(m, math.nan)) for _, rep in found])
            mean, lo, hi, n = t_interval(vals[:, None], confidence)
            low, high = BOUNDS.get(m, (None, None))
            lo, hi = (np.clip(v, low, high) if (low, high) != (None, None) else v for v in (lo, hi))
            entry[m] = {"mean": float(mean[0]), "lower": float(lo[0]), "upper": float(hi[0]), "n": int(n[0]),
                        "values": vals}
        out[method] = entry
    return out


# ---------------------------------------------------------------- a campaign's layout
COMPARATIVE = ("dueling-dqn", "sacd", "ppo", "sacd-lag-tm")
"""The paper's comparative study (§VI-C): constraint-free RL methods against SACD-λ-TM."""
ABLATION = ("sacd", "sacd-lag", "sacd-lag-m", "sacd-lag-simple", "sacd-lag-tm")
"""The paper's ablation study (§VI-D: no constraint, no shield, no n-step TD) and the simple-predictor shield."""
MAIN_METHOD = "sacd-lag-tm"
"""The paper's method: ``results/sacd-lag-tm`` is also the sigma = 5 and the train-medium run."""
MAIN_SIGMA = 5
"""The prediction coefficient of the main runs when their config does not set one (paper §VI-A: sigma = 5)."""
MAIN_TRAIN_DENSITY = "medium"
"""The training density of the main runs (paper §VI-F: trained at medium density)."""
PARAMETERS = {"sigma": "σ", "eta": "η"}
"""Sensitivity parameters (``sensitivity/<parameter><value>/``) and their symbols."""


def _relabel(runs: list[Run], method: str, label: str) -> list[Run]:
    return [dataclasses.replace(r, method=method, label=label) for r in runs]


def _main_sigma(runs: list[Run]) -> float:
    from mergelab.training.checkpoint import read_json

    for r in runs:
        cfg = read_json(r.path / CONFIG_FILE) or {}
        env = (cfg.get("train") or {}).get("env") if isinstance(cfg.get("train"), dict) else None
        if isinstance(env, dict) and isinstance(env.get("sigma"), (int, float)):
            return float(env["sigma"])
    return float(MAIN_SIGMA)


def parameter_groups(root: str | os.PathLike, parameter: str) -> list[tuple[float, str, list[Run]]]:
    """The runs of one sensitivity study, ``(value, key, runs)`` sorted by value.

    ``sensitivity/<parameter><value>/seed<k>/`` (trained runs with ``policy.pt``); for ``sigma`` also
    the main runs ``results/sacd-lag-tm`` at their sigma (5 unless their config says otherwise) when
    no ``sensitivity/sigma<that value>`` exists. The runs' method is the key (e.g. ``sigma10``) and
    their label ``"σ = 10"``.
    """
    from mergestudy.tables.results_table import discover_runs

    if parameter not in PARAMETERS:
        raise ValueError(f"parameter={parameter!r}; expected one of {sorted(PARAMETERS)}")
    root = Path(root)
    symbol = PARAMETERS[parameter]
    groups: dict[float, tuple[str, list[Run]]] = {}
    sens = root / "sensitivity"
    for run in discover_runs(sens) if sens.is_dir() else []:
        m = re.fullmatch(rf"{parameter}([0-9.eE+-]+)", run.method)
        if not m or run.agent:
            continue
        try:
            value = float(m.group(1))
        except ValueError:
            continue
        key, found = groups.setdefault(value, (run.method, []))
        found.extend(_relabel([run], key, f"{symbol} = {m.group(1)}"))
    main = root / "results" / MAIN_METHOD
    if parameter == "sigma" and main.is_dir():
        runs = [r for r in discover_runs(root / "results") if r.method == MAIN_METHOD]
        value = _main_sigma(runs)
        if runs and value not in groups:
            key = f"sigma{value:g}"
            groups[value] = (key, _relabel(runs, key, f"{symbol} = {value:g} (main runs)"))
    return [(v, key, runs) for v, (key, runs) in sorted(groups.items())]


def generalisation_groups(root: str | os.PathLike) -> list[tuple[str, list[Run]]]:
    """The runs of the generalisation study, ``(train density, runs)`` in the order low, medium, high.

    ``generalisation/train-<density>/seed<k>/``, and the main runs ``results/sacd-lag-tm`` as the
    train-medium row when ``generalisation/train-medium`` does not exist. The runs' method is
    ``train-<density>``.
    """
    from mergestudy.tables.results_table import discover_runs

    root = Path(root)
    rows: dict[str, list[Run]] = {}
    gen = root / "generalisation"
    for run in discover_runs(gen) if gen.is_dir() else []:
        m = re.fullmatch(r"train-(\w+)", run.method)
        if m and not run.agent:
            rows.setdefault(m.group(1), []).extend(_relabel([run], run.method, f"trained at {m.group(1)}"))
    if MAIN_TRAIN_DENSITY not in rows and (root / "results" / MAIN_METHOD).is_dir():
        main = [r for r in discover_runs(root / "results") if r.method == MAIN_METHOD]
        if main:
            rows[MAIN_TRAIN_DENSITY] = _relabel(main, f"train-{MAIN_TRAIN_DENSITY}",
                                                f"trained at {MAIN_TRAIN_DENSITY} (main runs)")
    order = list(DENSITY_NAMES) + sorted(set(rows) - set(DENSITY_NAMES))
    return [(d, rows[d]) for d in order if d in rows]


def generalisation_grid(groups: list[tuple[str, list[Run]]], reports: dict,
                        test_densities: Iterable[str] = DENSITY_NAMES, metric: str = "success_rate",
                        confidence: float = 0.95) -> dict:
    """Train density x test density: the mean over seeds of ``metric`` and its t-interval.

    Parameters
    ----------
    groups : from :func:`generalisation_groups`.
    reports : ``(method, seed, density) -> report`` for the groups' runs.

    Returns
    -------
    dict
        ``{"train": [...], "test": [...], "metric", "mean", "lower", "upper", "n"}``, the last four
        arrays of shape (train, test), NaN (and n 0) where no seed was evaluated.
    """
    test = list(test_densities)
    shape = (len(groups), len(test))
    out = {"train": [d for d, _ in groups], "test": test, "metric": metric,
           **{k: np.full(shape, np.nan) for k in ("mean", "lower", "upper")}, "n": np.zeros(shape, dtype=int)}
    for i, (_, runs) in enumerate(groups):
        for j, d in enumerate(test):
            cell = final_metrics(runs, reports, d, [metric], confidence)
            for entry in cell.values():
                for k in ("mean", "lower", "upper", "n"):
                    out[k][i, j] = entry[metric][k]
    return out


def campaign_groups(root: str | os.PathLike) -> dict[str, list[Run]]:
    """Every trained run of a campaign directory by part: ``{"results", "shield"}`` (from
    :func:`mergestudy.tables.results_table.discover_runs`, hand-written agents included in ``results``), empty
    lists where the folder does not exist."""
    from mergestudy.tables.results_table import discover_runs

    root = Path(root)
    return {part: discover_runs(root / part) if (root / part).is_dir() else [] for part in ("results", "shield")}
