"""Reading the risk dial's evaluation files: each seed's per-episode rows of a group of runs, with every
episode's cost counted as its policy was trained to keep it (the paper's cost, plus the tight-merge term
``c_h`` for runs trained with it, docs/modelling.md#tight-merges), and the per-episode arrays the dial's
cells are computed from (:mod:`mergestudy.studies.risk_dial`, :mod:`mergestudy.studies.eta_sensitivity`)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from mergelab.training.checkpoint import read_json
from mergelab.training.run_files import CONFIG_FILE, POLICY_FILE


def _rows(path: Path) -> list[dict] | None:
    """The per-episode rows of an evaluation report, or None where there is no report with rows, or a
    ``policy.pt`` lies beside it that the report did not evaluate (a policy trained again since:
    :func:`mergestudy.tables.results_table.evaluated_policy`)."""
    from mergestudy.tables.results_table import evaluated_policy

    rep = read_json(path)
    rows = rep.get("per_episode") if isinstance(rep, dict) else None
    if not isinstance(rows, list) or not rows:
        return None
    policy = path.parent / POLICY_FILE
    if policy.exists() and not evaluated_policy(rep, path, policy):
        return None
    for r in rows:
        if not isinstance(r, dict) or not isinstance(r.get("cost"), (int, float)) or "success" not in r:
            raise ValueError(f"{path}: expected per-episode rows with cost and success (as mergelab evaluate "
                             "--json writes them)")
    return rows


def _seed_dirs(group: Path) -> list[tuple[int, Path]]:
    found = []
    for d in group.iterdir() if group.is_dir() else ():
        m = re.fullmatch(r"seed(\d+)", d.name)
        if m and d.is_dir():
            found.append((int(m.group(1)), d))
    return sorted(found)


def _env_override(seed_dir: Path, key: str):
    """``train.env.<key>`` of a run's ``config.json`` as written (``{}`` where there is none)."""
    cfg = read_json(seed_dir / CONFIG_FILE) if (seed_dir / CONFIG_FILE).exists() else None
    return ((cfg or {}).get("train") or {}).get("env", {}).get(key, {}) if isinstance(cfg, dict) else {}


def trained_cost(seed_dir: Path):
    """The :class:`mergelab.core.costs.CostParams` a run trained under, from its ``config.json``
    (``train.env.cost``; the defaults, the paper's cost, when there is none)."""
    from mergelab.core.costs import CostParams

    over = _env_override(seed_dir, "cost")
    try:
        return CostParams(**(over if isinstance(over, dict) else {}))
    except TypeError as err:
        raise ValueError(f"{seed_dir / 'config.json'}: train.env.cost={over!r} is not a cost: {err}") from None


def trained_reward(seed_dir: Path) -> dict:
    """The reward overrides a run trained under, from its ``config.json`` (``train.env.reward``, for instance
    ``{"waiting": -0.25}``); ``{}`` for the paper's reward or where there is no config."""
    over = _env_override(seed_dir, "reward")
    return dict(over) if isinstance(over, dict) else {}


def group_rewards(*groups: Path) -> list[dict]:
    """The distinct reward overrides (:func:`trained_reward`) of the seed directories of ``groups``, in order."""
    out = []
    for group in groups:
        for _, d in _seed_dirs(group):
            r = trained_reward(d)
            if r not in out:
                out.append(r)
    return out


def as_trained(rows: list[dict], params) -> list[dict]:
    """``rows`` with each episode's cost as the policy was trained to count it: plus the tight-merge term of
    its merge (:func:`mergelab.core.costs.tight_merge_cost` of the row's ``merge_headway``), where ``params``
    switch it on, and its success judged on that cost as the training environment judges it
    (:data:`mergelab.core.costs.SUCCESS_MAX_COST`); the evaluation's own cost and success are kept as
    ``paper_cost`` and ``paper_success``."""
    from mergelab.core.costs import SUCCESS_MAX_COST, tight_merge_cost

    if params.tight_merge <= 0:
        return rows
    out = []
    for r in rows:
        h = r.get("merge_headway")
        cost = float(r["cost"]) + (tight_merge_cost(float(h), params) if isinstance(h, (int, float)) else 0.0)
        out.append({**r, "paper_cost": r["cost"], "cost": cost, "paper_success": r["success"],
                    "success": bool(r["success"]) and cost < SUCCESS_MAX_COST})
    return out


def read_group(group: Path, file: str) -> dict[int, list[dict]]:
    """``seed -> per-episode rows`` of every ``group/seed<k>/file`` that holds some, each cost counted as the
    run trained under it (:func:`as_trained`)."""
    out = {}
    for k, d in _seed_dirs(group):
        rows = _rows(d / file)
        if rows is not None:
            out[k] = as_trained(rows, trained_cost(d))
    return out


def episode_arrays(rows: list[dict]) -> dict[str, np.ndarray]:
    """Per-episode arrays: the scene key, cost, success, and time to merge and merge headway (NaN unless
    successful and known)."""
    success = np.array([bool(r["success"]) for r in rows])

    def known(name):
        return np.array([float(r[name]) if isinstance(r.get(name), (int, float)) else np.nan for r in rows])

    return {"key": [r.get("seed", i) for i, r in enumerate(rows)], "cost": np.array([float(r["cost"]) for r in rows]),
            "success": success, "time_to_merge": np.where(success, known("time_to_merge"), np.nan),
            "merge_headway": np.where(success, known("merge_headway"), np.nan)}


def metric_values(a: dict[str, np.ndarray], metric: str) -> tuple[np.ndarray, np.ndarray]:
    """``(values, weights)`` of a metric: every episode's cost; the time to merge of the successful ones."""
    v = a[metric]
    w = np.isfinite(v).astype(float)
    return np.where(w > 0, v, 0.0), w


def seed_points(series: list[tuple[np.ndarray, np.ndarray]]) -> list[float]:
    """Each seed's weighted mean (seeds without weight left out)."""
    return [float(np.sum(v * w) / np.sum(w)) for v, w in series if np.sum(w) > 0]
