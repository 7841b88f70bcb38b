"""Training curves over seeds: the logs of a sweep averaged with a Student-t 95 % interval (paper Fig. 5)."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Iterable

import numpy as np

from mergelab.run.results import Run, method_sort_key

CURVE_COLUMNS = ("return", "cost", "crash")
"""``log.csv`` columns of the paper's training-curve figure: average reward, average cost, crash ratio."""


def read_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A ``log.csv`` as column arrays (empty cells and ``nan`` as NaN)."""
    rows = list(csv.DictReader(io.StringIO(Path(path).read_text())))
    if not rows:
        return {}

    def num(text: str) -> float:
        try:
            return float(text)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r[k]) for r in rows]) for k in rows[0]}


def moving_average(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` non-NaN values up to each point (``window`` 1: unchanged)."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window={window!r}; expected an integer >= 1")
    y = np.asarray(y, dtype=float)
    out = np.full_like(y, np.nan)
    for i in range(len(y)):
        seg = y[max(0, i - window + 1): i + 1]
        seg = seg[~np.isnan(seg)]
        out[i] = seg.mean() if len(seg) else np.nan
    return out


def t_interval(samples: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean and Student-t interval of the mean over axis 0 (seeds), ignoring NaN.

    ``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` with ``s`` the sample std of the ``n`` seeds with a
    value; the bounds are NaN where ``n < 2``.

    Returns
    -------
    mean, lower, upper, n : arrays over axis 1.
    """
    from scipy import stats

    if not 0 < confidence < 1:
        raise ValueError(f"confidence={confidence!r}; expected a number in (0, 1)")
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    n = np.sum(~np.isnan(x), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(x, axis=0)
            sd = np.nanstd(x, axis=0, ddof=1)
        half = np.where(n >= 2, stats.t.ppf((1 + confidence) / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(n), np.nan)
    return mean, mean - half, mean + half, n


def training_curves(runs: list[Run], columns: Iterable[str] = CURVE_COLUMNS, smooth: int = 1,
                    confidence: float = 0.95) -> dict:
    """Each method's training curves, mean and t-interval over seeds, against env steps.

    Parameters
    ----------
    runs : from :func:`discover_runs` (hand-written agents are ignored).
    columns : ``log.csv`` columns (default: average reward, average cost, crash ratio).
    smooth : trailing moving average over this many log rows, per seed, before averaging.

    Returns
    -------
    dict
        ``method -> {"label", "env_steps", "seeds", column: {"mean", "lower", "upper", "n"}}`` on
        the union of the seeds' ``env_steps`` (a seed without a row there counts as missing).
    """
    columns = list(columns)
    curves = {}
    for method in sorted({r.method for r in runs if not r.agent}, key=method_sort_key):
        mruns = [r for r in runs if r.method == method and (r.path / "log.csv").exists()]
        logs = [read_log(r.path / "log.csv") for r in mruns]
        logs = [lg for lg in logs if lg]
        if not logs:
            continue
        steps = np.unique(np.concatenate([lg["env_steps"] for lg in logs]))
        entry = {"label": mruns[0].label, "env_steps": steps, "seeds": [r.seed for r in mruns]}
        for col in columns:
            grid = np.full((len(logs), len(steps)), np.nan)
            for i, lg in enumerate(logs):
                if col not in lg:
                    raise ValueError(f"column={col!r} is not in {mruns[i].path / 'log.csv'} "
                                     f"(columns: {sorted(lg)})")
                grid[i, np.searchsorted(steps, lg["env_steps"])] = moving_average(lg[col], smooth)
            mean, lo, hi, n = t_interval(grid, confidence)
            entry[col] = {"mean": mean, "lower": lo, "upper": hi, "n": n}
        curves[method] = entry
    return curves
