"""Pictures of a sweep: the paper's training-curve and cost-histogram figures (paper §VI).

Face layer: matplotlib over the tested aggregation functions of
:mod:`mergestudy.tables.results_table` and :mod:`mergestudy.tables.curves` (:func:`~mergestudy.tables.curves.training_curves`,
:func:`~mergestudy.tables.results_table.episode_costs`).

* **Training curves** (the paper's "Training process" figure): average reward,
  average cost and crash ratio of the episodes of each log row, against
  environment steps; the line is the mean over seeds and the band a Student-t
  95 % confidence interval of that mean, ``mean ± t_{0.975, n-1} s / sqrt(n)``
  (the paper says "confidence interval of 95 % over five runs" without naming
  the kind; with five seeds the t-interval is the textbook one, and bootstrap
  intervals from five values are too narrow).
* **Cost histogram** (the paper's "histogram of the average cost"): the
  per-episode evaluation costs of each method, pooled over seeds, as the
  fraction of episodes per bin; the legend gives the share of episodes above
  0.5, the success threshold the paper quotes ("more than 40 % of the cost of
  Dueling DQN and SACD is higher than 0.5").

* **Cumulative training collisions** (safety *during* training, the paper's
  second claim): collisions since step 0 against environment steps, one line per
  run (seeds of a method share a colour). From the log's ``crashes_total`` column
  when it has one; an older log has only ``crash``, the fraction of the epoch's
  episodes that ended in a collision, and ``episodes``, the episodes so far, so the
  count of an epoch is ``crash x (episodes - previous episodes)``.

PNG files are written atomically (rendered to memory, then moved into place).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from mergestudy.tables import curves as C
from mergestudy.tables import results_table as R
from mergelab.core.costs import SUCCESS_MAX_COST
from mergelab.training.checkpoint import atomic_write_bytes
from mergestudy.tables.curves import cumulative_collisions
from mergelab.training.run_files import CONFIG_FILE, LOG_FILE

CURVE_TITLES = {"return": "average reward", "cost": "average cost", "crash": "crash ratio",
                "success": "success ratio"}
LOG_BOUNDS = {"crash": (0.0, 1.0), "success": (0.0, 1.0), "cost": (0.0, np.inf)}
"""Where a column's values can lie; the drawn band is clipped to them (a t-interval from few seeds is not)."""
MISSING = {"training_curves": "no log.csv in any run directory",
           "cost_histogram": "no evaluation JSON beside the runs; run `mergelab table DIR` first",
           "training_collisions": "no log.csv with crashes_total, or crash and episodes, under <group>/seed<k>/"}


def save_figure(fig, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Save ``fig`` as a PNG at ``path`` atomically (rendered to memory, written to a temporary file
    beside it, then moved into place); the directory above ``path`` is created if missing."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return atomic_write_bytes(path, lambda f: f.write(buf.getvalue()))


def plot_training_curves(curves: dict, columns=C.CURVE_COLUMNS, axes=None, confidence: float = 0.95,
                         title: str | None = None, titles: dict | None = None, bounds: dict | None = None,
                         legend_below: bool = False, colours: dict | None = None):
    """One panel per column: each method's mean over seeds and its confidence band, against env steps.

    Parameters
    ----------
    curves : from :func:`mergestudy.tables.curves.training_curves`.
    columns : the log columns to draw (default reward, cost, crash ratio).
    axes : optional sequence of matplotlib axes, one per column.
    title : the figure's title (default: the kind of interval).
    titles, bounds : panel titles and value ranges by column (default :data:`CURVE_TITLES`, :data:`LOG_BOUNDS`).
    legend_below : one legend for the figure, below the panels (else in the first panel).
    colours : ``method -> matplotlib colour`` (default: the colour cycle in the order of ``curves``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    columns = list(columns)
    if axes is None:
        fig, axes = plt.subplots(1, len(columns), figsize=(4.6 * len(columns), 3.6), squeeze=False)
        axes = axes[0]
    fig = axes[0].figure
    for method, c in curves.items():
        x = c["env_steps"]
        n_seeds = len(c["seeds"])
        for ax, col in zip(axes, columns):
            k = c[col]
            (line,) = ax.plot(x, k["mean"], lw=1.6, color=(colours or {}).get(method), label=f"{c['label']} ({n_seeds} seed{'s' * (n_seeds != 1)})")
            ok = ~np.isnan(k["lower"])
            lo, hi = (bounds or LOG_BOUNDS).get(col, (-np.inf, np.inf))
            if ok.any():
                ax.fill_between(x, np.clip(np.where(ok, k["lower"], np.nan), lo, hi),
                                np.clip(np.where(ok, k["upper"], np.nan), lo, hi),
                                color=line.get_color(), alpha=0.2, lw=0)
    for ax, col in zip(axes, columns):
        ax.set_title((titles or CURVE_TITLES).get(col, col))
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"training: mean over seeds, {int(round(confidence * 100))} % t-interval", fontsize=10)
    fig.tight_layout()
    if curves and legend_below:
        handles, labels = axes[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(len(labels), 5),
                   fontsize=8, frameon=False)
    elif curves:
        axes[0].legend(fontsize=8)
    return fig


def plot_cost_histogram(costs: dict, labels: dict | None = None, bins=None, ax=None, density_name: str = ""):
    """Per-episode evaluation cost, fraction of episodes per bin, one step-line per method.

    Parameters
    ----------
    costs : ``method -> array of episode costs`` (:func:`mergestudy.tables.results_table.episode_costs`).
    labels : ``method -> name`` for the legend (default the method names).
    bins : histogram bin edges (default 0 to the largest cost in steps of 0.1).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.6))
    fig = ax.figure
    labels = labels or {}
    top = max([float(np.max(v)) for v in costs.values() if len(v)] + [1.0])
    bins = np.arange(0.0, top + 0.1, 0.1) if bins is None else np.asarray(bins)
    for method, v in costs.items():
        v = np.asarray(v, dtype=float)
        if not len(v):
            continue
        weights = np.full(len(v), 1.0 / len(v))
        above = 100.0 * float(np.mean(v > SUCCESS_MAX_COST))
        share = f"{above:.1f}" if 0 < above < 10 else f"{above:.0f}"  # a few episodes in 400 are not 0 %
        ax.hist(v, bins=bins, weights=weights, histtype="step", lw=1.6,
                label=f"{labels.get(method, method)}: {share} % > {SUCCESS_MAX_COST}")
    ax.axvline(SUCCESS_MAX_COST, color="k", ls=":", lw=1)
    ax.set_xlabel("episode cost")
    ax.set_ylabel("fraction of episodes")
    ax.set_title(f"per-episode evaluation cost{f' ({density_name} density)' if density_name else ''}")
    ax.grid(alpha=0.3)
    if costs:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_sweep(out: str | os.PathLike, smooth: int = 1, density: str = "medium",
               confidence: float = 0.95) -> dict[str, Path | None]:
    """Both figures of a sweep directory, saved as ``training_curves.png`` and ``cost_histogram.png``.

    Returns
    -------
    dict
        ``{"training_curves": path or None, "cost_histogram": path or None}`` (None: nothing to draw,
        see :data:`MISSING`).

    Raises
    ------
    FileNotFoundError, ValueError
        If ``out`` is not a directory or holds no runs.
    """
    import matplotlib.pyplot as plt

    out = Path(out)
    runs = R.discover_runs(out)
    if not runs:
        raise ValueError(f"no runs (<method>/seed<k>/policy.pt) under {out}; run mergelab sweep first")
    paths: dict[str, Path | None] = {"training_curves": None, "cost_histogram": None}
    curves = C.training_curves(runs, smooth=smooth, confidence=confidence)
    if curves:
        fig = plot_training_curves(curves, confidence=confidence)
        paths["training_curves"] = save_figure(fig, out / "training_curves.png")
        plt.close(fig)
    costs = R.episode_costs(runs, R.load_evaluations(runs, [density]), density)
    if costs:
        labels = {r.method: r.label for r in runs}
        fig = plot_cost_histogram(costs, labels, density_name=density)
        paths["cost_histogram"] = save_figure(fig, out / "cost_histogram.png")
        plt.close(fig)
    return paths


def training_logs(out: str | os.PathLike) -> list[tuple[str, int, Path]]:
    """Every ``<group>/seed<k>/log.csv`` under ``out``: ``(label, seed, path)`` sorted by group and seed.

    The label is the run's ``config.json`` label when it has one, else the group's folder name
    (a method, or a shield in ``data/shield/<shield>/seed<k>/``).
    """
    import re

    from mergelab.training.checkpoint import read_json

    found = []
    for log in Path(out).glob(f"*/seed*/{LOG_FILE}"):
        m = re.fullmatch(r"seed(\d+)", log.parent.name)
        if not m:
            continue
        config = read_json(log.parent / CONFIG_FILE)
        label = str((config.get("label") if isinstance(config, dict) else None) or log.parent.parent.name)
        found.append((log.parent.parent.name, label, int(m.group(1)), log))
    return [(label, seed, path) for _, label, seed, path in sorted(found, key=lambda t: (t[0], t[2]))]


def plot_cumulative_collisions(runs: list[tuple[str, int, dict]], ax=None):
    """Cumulative training collisions against environment steps, one line per ``(label, seed, log)``.

    Runs of one label share a colour; the legend names each label once with its seeds' final counts.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 3.8))
    fig = ax.figure
    colours: dict[str, str] = {}
    finals: dict[str, list[int]] = {}
    for label, _seed, log in runs:
        steps, total = cumulative_collisions(log)
        colour = colours.setdefault(label, f"C{len(colours) % 10}")
        ax.plot(steps, total, color=colour, lw=1.4, alpha=0.85)
        finals.setdefault(label, []).append(int(total[-1]) if len(total) else 0)
    for label, colour in colours.items():
        ax.plot([], [], color=colour, label=f"{label}: {', '.join(map(str, finals[label]))}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("collisions since step 0")
    ax.set_title("cumulative training collisions (one line per run; final counts)")
    ax.grid(alpha=0.3)
    if colours:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_training_collisions(out: str | os.PathLike) -> Path | None:
    """:func:`plot_cumulative_collisions` of every run under ``out``, saved as ``training_collisions.png``.

    Logs with neither ``crashes_total`` nor ``crash`` and ``episodes`` are left out; None when no log
    can be drawn (see :data:`MISSING`).

    Raises
    ------
    FileNotFoundError
        If ``out`` is not a directory.
    """
    import matplotlib.pyplot as plt

    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(f"directory {out} does not exist")
    runs = []
    for label, seed, path in training_logs(out):
        log = C.read_log(path)
        if C.has_collision_counts(log):
            runs.append((label, seed, log))
    if not runs:
        return None
    fig = plot_cumulative_collisions(runs)
    path = save_figure(fig, out / "training_collisions.png")
    plt.close(fig)
    return path


__all__ = ["cumulative_collisions", "plot_cost_histogram", "plot_cumulative_collisions",
           "plot_sweep", "plot_training_collisions", "plot_training_curves", "save_figure", "training_logs"]
