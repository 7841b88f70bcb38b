"""Figures of the risk dial and of the cost-limit study (see :mod:`mergestudy.studies.risk_dial`, :mod:`mergestudy.studies.eta_sensitivity`).

* :func:`plot_dial_pareto` — average cost against time to merge, one point per risk level and policy kind,
  with interval bars in both directions: a working dial moves the policy along a trade-off, from the
  conservative corner (low cost, late merge) to the aggressive one (higher cost, early merge);
  :func:`mark_policy` adds one more policy's point to it (a learner's own run, lesson 08);
* :func:`plot_eta` — achieved evaluation cost against the cost limit eta, on log-log axes, with the line
  where the cost equals the limit, for both multipliers;
* :func:`plot_limits_beside_methods` — every method's cost and time to merge beside the users' limits:
  where a limit lies right of a method's cost, it has nothing to bind.

``mergelab plot --all`` (:func:`mergestudy.figures.campaign_figures.plot_campaign`) draws the first two as
``dial_pareto.png``, ``dial_tight_pareto.png`` (the dial trained with the tight-merge cost) and
``eta_cost.png``, through :data:`DIAL_FIGURES`; :func:`dial_figures` draws the same files into any folder. The third
reads ``data/results/table.json``; no command draws it to a file.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

LABEL_OFFSET = {"per-level": (6, 6), "conditioned": (6, -13)}
"""Where each kind's risk labels sit beside its points (points pt), so that close points keep readable labels."""
STYLE = {"per-level": ("C0", "o", "one policy per level ({group}/risk<r>)"),
         "conditioned": ("C3", "s", "one risk-conditioned policy ({group}/conditioned)"),
         "sensitivity": ("C0", "o", "the paper's multiplier (sensitivity/)"),
         "binding": ("C3", "s", "episode-cost multiplier (binding/)")}
"""Colour, marker and legend words of each policy kind and multiplier."""


def _err(cell: dict) -> np.ndarray:
    """Error-bar lengths below and above the mean, shape (2, 1) (0 where there is no interval)."""
    if cell.get("lo") is None or cell["mean"] is None:
        return np.zeros((2, 1))
    return np.array([[max(cell["mean"] - cell["lo"], 0.0)], [max(cell["hi"] - cell["mean"], 0.0)]])


def plot_dial_pareto(table: dict, confidence: float | None = None):
    """Average cost (x) against average time to merge (y) of every level of every dial policy.

    Parameters
    ----------
    table : dict
        From :func:`mergestudy.studies.risk_dial.dial_table`.
    confidence : float, optional
        For the legend and title (default the table's).

    Returns
    -------
    matplotlib.figure.Figure
        One point per level with its t intervals over seeds in both directions, labelled with its
        risk %, the levels of one kind joined in risk order.
    """
    import matplotlib.pyplot as plt

    confidence = table["confidence"] if confidence is None else confidence
    group = table.get("group", "dial")
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    episodes = set()
    for kind, k in table["kinds"].items():
        levels = [lv for lv in k["levels"] if lv is not None and lv["cost"]["mean"] is not None
                  and lv["time_to_merge"]["mean"] is not None]
        if not levels:
            continue
        colour, marker, words = STYLE[kind]
        words = words.format(group=group)
        seeds = sorted({len(lv["seeds"]) for lv in levels})
        x = [lv["cost"]["mean"] for lv in levels]
        y = [lv["time_to_merge"]["mean"] for lv in levels]
        ax.plot(x, y, "-", color=colour, lw=1.0, alpha=0.6)
        for lv in levels:
            episodes.update(lv["episodes"])
            ax.errorbar(lv["cost"]["mean"], lv["time_to_merge"]["mean"], xerr=_err(lv["cost"]),
                        yerr=_err(lv["time_to_merge"]), fmt=marker, color=colour, capsize=3, ms=7)
            ax.annotate(f"{lv['risk']} %", (lv["cost"]["mean"], lv["time_to_merge"]["mean"]),
                        textcoords="offset points", xytext=LABEL_OFFSET[kind], fontsize=9, color=colour)
        ax.plot([], [], marker, color=colour, label=f"{words}, {'/'.join(map(str, seeds))} "
                f"seed{'s' * (seeds != [1])}")
    ax.set_xlabel("average cost per episode" + ("" if group == "dial" else " (with c_h)"))
    ax.set_ylabel("average time to merge (s, successful episodes)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    eps = "/".join(str(e) for e in sorted(episodes)) or "no"
    trained = "" if group == "dial" else ", trained with the tight-merge cost"
    ax.set_title(f"risk dial{trained} at {table['density']} density, {eps} episodes per seed and level\n"
                 f"mean over seeds, {round(confidence * 100)} % Student t interval over seeds; "
                 "label: risk %", fontsize=9)
    fig.tight_layout()
    return fig


def mark_policy(fig, point: dict, label: str):
    """One more policy on a :func:`plot_dial_pareto` figure, for instance a learner's own run beside the
    committed levels: a large star at ``(point["cost"], point["time_to_merge"])``, named ``label`` in the
    legend.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        From :func:`plot_dial_pareto` (its first axes is drawn on).
    point : dict
        ``{"cost", "time_to_merge"}``, counted as the dial counts them: the mean episode cost as the policy
        was trained to keep it (:func:`mergestudy.studies.dial_records.as_trained`) and the mean time to merge
        of its successful episodes.
    label : str
        The legend's words for it.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``, the axes rescaled to hold the star.

    Raises
    ------
    ValueError
        If ``point`` lacks a finite ``cost`` or ``time_to_merge`` (a policy that never merged has no time to
        merge to draw).
    """
    for key in ("cost", "time_to_merge"):
        v = point.get(key) if isinstance(point, dict) else None
        if not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"point[{key!r}]={v!r}; expected a finite number")
    ax = fig.axes[0]
    ax.plot(point["cost"], point["time_to_merge"], "*", ms=18, color="gold", mec="black", mew=1.0,
            label=label, zorder=5)
    ax.relim()
    ax.autoscale_view()
    ax.legend(fontsize=8)
    return fig


def plot_eta(eta_table: dict):
    """Achieved evaluation cost against the cost limit eta, log-log, with the line cost = eta.

    Parameters
    ----------
    eta_table : dict
        From :func:`mergestudy.studies.eta_sensitivity.eta_table`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.4))
    etas = sorted(eta_table["etas"])
    floor = []
    for i, v in enumerate(eta_table["variants"]):
        rows = sorted([r for r in v["rows"] if r["cost"]["mean"] is not None], key=lambda r: r["eta"])
        if not rows:
            continue
        colour, marker, words = STYLE.get(v["variant"], (f"C{i}", "o", v["variant"]))
        # a cost of 0 cannot be drawn on a log axis: drawn at a floor below the smallest positive value
        x = np.array([r["eta"] for r in rows]) * (1.0 + 0.04 * (i - 0.5))  # side by side, not on top
        y = np.array([r["cost"]["mean"] for r in rows])
        lo = np.array([r["cost"]["lo"] if r["cost"]["lo"] is not None else r["cost"]["mean"] for r in rows])
        hi = np.array([r["cost"]["hi"] if r["cost"]["hi"] is not None else r["cost"]["mean"] for r in rows])
        floor += [val for val in np.concatenate([y, lo, hi]) if val > 0]
        seeds = sorted({len(r["seeds"]) for r in rows})
        ax.errorbar(x, y, yerr=np.vstack([np.maximum(y - lo, 0), np.maximum(hi - y, 0)]), fmt=marker + "-",
                    color=colour, capsize=4, lw=1.2,
                    label=f"{words}, {'/'.join(map(str, seeds))} seed{'s' * (seeds != [1])}")
    low = min(floor + etas) / 3.0
    ax.plot([min(etas) / 2, max(etas) * 2], [min(etas) / 2, max(etas) * 2], "k--", lw=1.0,
            label="cost = η (the limit)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(bottom=low)
    ax.set_xticks(etas)
    ax.set_xticklabels([f"{e:g}" for e in etas])
    ax.set_xlabel("cost limit η")
    ax.set_ylabel("average evaluation cost per episode")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(f"SACD-λ-TM with a fixed cost limit, evaluated at {eta_table['density']} density\n"
                 f"mean over seeds, {round(eta_table['confidence'] * 100)} % Student t interval over seeds", fontsize=9)
    fig.tight_layout()
    return fig


def plot_limits_beside_methods(results_table: dict, users: dict[str, float], density: str = "medium"):
    """Every method's greedy average cost (x, log axis) against its time to merge (y) at one density, with
    both intervals, and each user's cost limit averaged over that density's traffic
    (:func:`mergelab.sim.density.mean_cost_limit`) as a vertical line: where a limit lies right of a method's
    cost, it does not bind on that method's car as evaluated.

    Parameters
    ----------
    results_table : dict
        ``mergelab table``'s ``table.json`` (:func:`mergestudy.tables.results_table.results_table`).
    users : dict
        ``{name: risk %}``, e.g. ``{"conservative": 10, "neutral": 50, "aggressive": 90}``.
    density : str
        A density the table holds.

    Returns
    -------
    (matplotlib.figure.Figure, dict)
        The figure and ``{"limits": {name: mean eta}, "methods": [{"method", "label", "seeds", "cost",
        "time_to_merge", "below_every_limit"}]}`` for the methods drawn (those with both cells and
        intervals at ``density``).

    Raises
    ------
    ValueError
        If the table does not hold ``density``, or ``users`` is empty or holds a risk outside [0, 100].
    """
    import matplotlib.pyplot as plt

    from mergelab.sim.density import mean_cost_limit

    if density not in results_table.get("densities", ()):
        raise ValueError(f"density={density!r}; expected one of {results_table.get('densities')}")
    if not users:
        raise ValueError("users is empty; expected {name: risk %}")
    limits = {name: mean_cost_limit(risk, density) for name, risk in users.items()}
    fig, ax = plt.subplots(figsize=(8.5, 4.2), layout="constrained")
    drawn = []
    for m in results_table["methods"]:
        c, t = m["cells"]["average_cost"][density], m["cells"]["average_time_to_merge"][density]
        if None in (c["mean"], t["mean"], c.get("lo"), t.get("lo")):
            continue
        seeds = len(m.get("seeds") or [0])
        ax.errorbar(c["mean"], t["mean"], xerr=_err(c), yerr=_err(t), fmt="o", capsize=3,
                    label=f"{m['label']} ({seeds} seed{'s' * (seeds != 1)})")
        drawn.append({"method": m["method"], "label": m["label"], "seeds": seeds, "cost": c, "time_to_merge": t,
                      "below_every_limit": c["hi"] < min(limits.values())})
    for name, eta in limits.items():
        ax.axvline(eta, ls="--", color="grey", lw=1)
        ax.annotate(f" η {name}", (eta, 1.0), xycoords=("data", "axes fraction"), rotation=90, va="top",
                    fontsize=8, color="grey")
    ax.set_xscale("log")
    ax.set_xlabel("average cost per episode (log scale)")
    ax.set_ylabel("time to merge [s]")
    ax.set_title(f"greedy policies at {density} density beside the users' mean limits", fontsize=10)
    if drawn:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig, {"limits": limits, "methods": drawn}


def dial_figure(root: str | os.PathLike, density: str = "medium", confidence: float = 0.95, group: str = "dial"):
    """:func:`plot_dial_pareto` of one dial group (:data:`mergestudy.studies.risk_dial.GROUPS`) under ``root``, or None
    where the group has no evaluated run."""
    from mergestudy.studies import risk_dial as D

    try:
        table = D.dial_table(root, density, confidence, group=group)
    except ValueError:  # no dial runs
        return None
    return plot_dial_pareto(table, confidence)


def eta_figure(root: str | os.PathLike, density: str = "medium", confidence: float = 0.95):
    """:func:`plot_eta` of the cost-limit study under ``root``, or None where no eta group is evaluated."""
    from mergestudy.studies import eta_sensitivity as E

    table = E.eta_table(root, density, confidence)
    return plot_eta(table) if any(v["rows"] for v in table["variants"]) else None


DIAL_FIGURES = {"dial_pareto": lambda root, d, c: dial_figure(root, d, c, "dial"),
           "dial_tight_pareto": lambda root, d, c: dial_figure(root, d, c, "dial-tight"),
           "eta_cost": eta_figure}
"""File stem -> how to draw it from ``(root, density, confidence)``; shared by :func:`dial_figures` and
``mergelab plot --all``."""


def dial_figures(root: str | os.PathLike, out_dir: str | os.PathLike | None = None, density: str = "medium",
                 confidence: float = 0.95, dpi: int = 100) -> dict[str, Path | None]:
    """Draw ``dial_pareto.png``, ``dial_tight_pareto.png`` and ``eta_cost.png`` of ``root`` into ``out_dir``
    (default ``root/figures``).

    Returns
    -------
    dict
        ``name -> path``, or None where the runs it needs are missing (no run of the group; no eta group
        evaluated).
    """
    import matplotlib.pyplot as plt

    from mergestudy.figures.sweep_figures import save_figure

    root = Path(root)
    out_dir = root / "figures" if out_dir is None else Path(out_dir)
    drawn: dict[str, Path | None] = {}
    for name, draw in DIAL_FIGURES.items():
        fig = draw(root, density, confidence)
        drawn[name] = None if fig is None else save_figure(fig, out_dir / f"{name}.png", dpi=dpi)
        if fig is not None:
            plt.close(fig)
    return drawn


__all__ = ["DIAL_FIGURES", "dial_figure", "dial_figures", "eta_figure", "mark_policy", "plot_dial_pareto", "plot_eta",
           "plot_limits_beside_methods"]
