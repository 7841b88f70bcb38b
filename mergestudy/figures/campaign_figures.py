"""The figures of a training campaign (paper §VI), drawn from the files the campaign leaves on disk.

A campaign directory holds ``results/<method>/seed<k>/`` (the comparative and
ablation runs, and the hand-written drivers ``results/gap`` and
``results/lattice`` as references), ``sensitivity/sigma<value>/seed<k>/`` and
``sensitivity/eta<value>/seed<k>/``, ``generalisation/train-<density>/seed<k>/``
and ``shield/<shield>/seed<k>/`` (see :mod:`mergestudy.tables.curves` for how the
main runs ``results/sacd-lag-tm`` stand in for sigma = 5 and train-medium).
:func:`plot_campaign` writes every figure whose inputs exist into
``<campaign>/figures/``:

* ``training_comparative.png`` and ``training_ablation.png`` — the paper's
  training-curve figure (§VI-C, §VI-D): average reward, average cost, success
  ratio and crash ratio of the training episodes of each log row, against
  environment steps;
* ``eval_comparative.png`` and ``eval_ablation.png`` — the greedy evaluations
  during training (``eval_log.csv``): success rate, collision rate and average
  cost, with the hand-written drivers' final evaluation as dashed references;
* ``sigma_final.png`` / ``eta_final.png`` — final evaluation (success,
  collisions, cost) against the parameter, and ``sigma_training.png`` /
  ``eta_training.png`` — the training curves per value (§VI-E);
* ``generalisation.png`` — success rate by training density and test density
  (§VI-F) as a heatmap;
* ``cost_histogram.png`` — per-episode evaluation costs per method, pooled over
  seeds (§VI-C);
* ``training_collisions.png`` and ``shield_collisions.png`` — cumulative
  collisions during training per method, and per shield (``shield/<shield>``
  beside SACD-λ without a shield and SACD-λ-TM behind the paper's MPC shield):
  safety *during* training, the paper's second claim.

Every line is the mean over seeds and every band or error bar the Student-t
95 % interval of that mean over the seeds (:func:`mergestudy.tables.curves.t_interval`),
clipped to the range a value can take; the figures say so in their titles.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mergelab.core.costs import SUCCESS_MAX_COST
from mergelab.sim.density import DENSITY_NAMES
from mergestudy.tables import curves as C
from mergestudy.tables import results_table as R
from mergestudy.figures import sweep_figures as PR
from mergestudy.figures.dial_figures import DIAL_FIGURES
from mergelab.training.run_files import CONFIG_FILE, EVAL_LOG_FILE, LOG_FILE

TRAINING_COLUMNS = ("return", "cost", "success", "crash")
"""``log.csv`` columns of the paper's training-curve figure."""
EVAL_FIGURE_COLUMNS = ("success_rate", "collision_rate", "average_cost")
"""``eval_log.csv`` columns of the evaluation-during-training figures (and the final metrics)."""
TITLES = {"return": "average reward", "cost": "average cost", "success": "success ratio", "crash": "crash ratio",
          "success_rate": "success rate (%)", "collision_rate": "collision rate", "average_cost": "average cost"}
CAMPAIGN_BOUNDS = {"cost": (0.0, np.inf), "success": (0.0, 1.0), "crash": (0.0, 1.0), "success_rate": (0.0, 100.0),
          "collision_rate": (0.0, 1.0), "average_cost": (0.0, np.inf), "collisions": (0.0, np.inf)}
"""Where a value can lie; drawn intervals are clipped to it (a t-interval from few seeds is not)."""
REFERENCE_AGENTS = ("gap", "lattice")
"""Hand-written drivers drawn as references in the evaluation figures (no learning)."""
DPI = 100
COLOURS = {"dueling-dqn": "C0", "sacd": "C1", "ppo": "C2", "sacd-lag": "C4", "sacd-lag-m": "C8",
           "sacd-lag-simple": "C9", "sacd-lag-tm": "C3"}
"""One colour per method in every figure, distinct within each study; the paper's method in red."""
SETS = {"comparative": (C.COMPARATIVE, "comparative study"), "ablation": (C.ABLATION, "ablation study")}

CAMPAIGN_FIGURES = {
    "training_comparative": "results/<method>/seed<k>/log.csv of " + ", ".join(C.COMPARATIVE),
    "training_ablation": "results/<method>/seed<k>/log.csv of " + ", ".join(C.ABLATION),
    "eval_comparative": "results/<method>/seed<k>/eval_log.csv of " + ", ".join(C.COMPARATIVE),
    "eval_ablation": "results/<method>/seed<k>/eval_log.csv of " + ", ".join(C.ABLATION),
    "sigma_final": "eval_{density}.json of two or more sigma values (sensitivity/sigma<value>/seed<k>/, "
                   "results/sacd-lag-tm)",
    "sigma_training": "log.csv of two or more sigma values (sensitivity/sigma<value>/seed<k>/, results/sacd-lag-tm)",
    "eta_final": "eval_{density}.json of two or more eta values (sensitivity/eta<value>/seed<k>/)",
    "eta_training": "log.csv of two or more eta values (sensitivity/eta<value>/seed<k>/)",
    "generalisation": "eval_<density>.json of generalisation/train-<density>/seed<k>/ (and results/sacd-lag-tm)",
    "cost_histogram": "results/<method>/.../eval_{density}.json",
    "training_collisions": "results/<method>/seed<k>/log.csv with crashes_total (or crash and episodes)",
    "shield_collisions": "shield/<shield>/seed<k>/log.csv with crashes_total (or crash and episodes); drawn "
                         "beside results/sacd-lag (no shield) and results/sacd-lag-tm (MPC shield)",
    "dial_pareto": "eval_{density}.json of dial/risk<r>/seed<k>/ or dial/conditioned/seed<k>/ (with "
                   "eval_r<risk>_{density}.json)",
    "dial_tight_pareto": "the same files under dial-tight/ (the dial trained with the tight-merge cost)",
    "eta_cost": "eval_{density}.json of sensitivity/eta<value>/seed<k>/ or binding/eta<value>/seed<k>/",
}
"""Every figure (``<name>.png``) and the inputs it is drawn from."""


@dataclass(frozen=True)
class Drawn:
    """One figure of :func:`plot_campaign`: where it was written (None: not drawn) and a note — the
    inputs it lacks (all of them when not drawn)."""

    name: str
    path: Path | None
    note: str = ""

    def line(self) -> str:
        """The line ``mergelab plot --all`` prints for it."""
        if self.path is None:
            return f"no {self.name}.png: needs {self.note}"
        return f"wrote {self.path}" + (f" ({self.note})" if self.note else "")


def figure_paths(root: str | os.PathLike) -> list[Path]:
    """Every file :func:`plot_campaign` may write."""
    return [Path(root) / "figures" / f"{name}.png" for name in CAMPAIGN_FIGURES]


def _interval_words(confidence: float) -> str:
    return f"mean over seeds, {int(round(confidence * 100))} % Student-t interval"


def _smooth_words(smooth: int) -> str:
    return f", moving average of {smooth} log rows" if smooth > 1 else ""


# ---------------------------------------------------------------- curves of the two sets of methods
def _set_figure(runs: list[R.Run], which: str, kind: str, smooth: int, confidence: float, refs: dict):
    """The training (``kind`` "training") or evaluation ("eval") curves of one set; ``(fig, missing)``."""
    methods, words = SETS[which]
    chosen = [r for r in runs if r.method in methods]
    if kind == "training":
        columns, log_name, what = TRAINING_COLUMNS, LOG_FILE, "training episodes"
    else:
        columns, log_name, what = EVAL_FIGURE_COLUMNS, EVAL_LOG_FILE, "greedy evaluation during training"
    curves = C.training_curves(chosen, columns, smooth=smooth, confidence=confidence, log_name=log_name)
    curves = {m: curves[m] for m in methods if m in curves}
    missing = [m for m in methods if m not in curves]
    if not curves:
        return None, missing
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(columns), figsize=(3.6 * len(columns), 3.0), squeeze=False)
    axes = axes[0]
    if kind == "eval":
        for i, (agent, entry) in enumerate(refs.items()):
            for ax, col in zip(axes, columns):
                ax.axhline(entry[col]["mean"], color="0.35", ls=("--", ":")[i % 2], lw=1.1,
                           label=f"{entry['label']} (hand-written driver, evaluated at {C.MAIN_TRAIN_DENSITY})")
        episodes = _episodes_per_point(chosen)
        if episodes:
            what += f", {episodes} episodes per point"
    PR.plot_training_curves(curves, columns, axes=axes, confidence=confidence, titles=TITLES, bounds=CAMPAIGN_BOUNDS,
                            legend_below=True, colours=COLOURS,
                            title=f"{words}, {what}: {_interval_words(confidence)}{_smooth_words(smooth)}")
    return fig, missing


def _episodes_per_point(runs: list[R.Run]) -> str:
    counts = set()
    for r in runs:
        log = C.read_log(r.path / EVAL_LOG_FILE) if (r.path / EVAL_LOG_FILE).exists() else {}
        counts.update(int(v) for v in log.get("episodes", []) if np.isfinite(v))
    return "/".join(str(c) for c in sorted(counts))


def _references(runs: list[R.Run], density: str = C.MAIN_TRAIN_DENSITY) -> dict:
    agents = [r for r in runs if r.agent and r.method in REFERENCE_AGENTS]
    return C.final_metrics(agents, R.load_evaluations(agents, [density]), density, EVAL_FIGURE_COLUMNS)


# ---------------------------------------------------------------- sensitivity
def plot_final_against(final: dict, values: dict, parameter: str, density: str, confidence: float = 0.95):
    """Final evaluation metrics against a parameter: mean over seeds with its interval, and each seed.

    Parameters
    ----------
    final : from :func:`mergestudy.tables.curves.final_metrics`, keyed by group.
    values : ``group -> parameter value`` (the x position).
    parameter : ``"sigma"`` or ``"eta"`` (its symbol labels the axis; eta is drawn on a log axis).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(EVAL_FIGURE_COLUMNS), figsize=(3.6 * len(EVAL_FIGURE_COLUMNS), 3.0), squeeze=False)
    keys = sorted(final, key=lambda k: values[k])
    x = np.array([values[k] for k in keys], dtype=float)
    for ax, col in zip(axes[0], EVAL_FIGURE_COLUMNS):
        lo_b, hi_b = CAMPAIGN_BOUNDS[col]
        mean = np.array([final[k][col]["mean"] for k in keys])
        lo = np.clip([final[k][col]["lower"] for k in keys], lo_b, hi_b)
        hi = np.clip([final[k][col]["upper"] for k in keys], lo_b, hi_b)
        err = np.vstack([np.where(np.isnan(lo), 0, mean - lo), np.where(np.isnan(hi), 0, hi - mean)])
        ax.errorbar(x, mean, yerr=np.maximum(err, 0), fmt="o-", color="C0", capsize=4, lw=1.4,
                    label=f"mean, {int(round(confidence * 100))} % t-interval")
        for xi, k in zip(x, keys):
            v = final[k][col]["values"]
            ax.plot(np.full(len(v), xi), v, "x", color="C1", ms=5, alpha=0.8,
                    label="one seed" if k == keys[0] else None)
        if parameter == "eta":
            ax.set_xscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{v:g}" for v in x])
        ax.set_xlabel(f"{'prediction coefficient σ' if parameter == 'sigma' else 'cost limit η'}")
        ax.set_title(TITLES[col])
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    counts = sorted({final[k][EVAL_FIGURE_COLUMNS[0]]["n"] for k in keys})
    seeds = f"{'/'.join(map(str, counts))} seed{'s' * (counts != [1])}"
    fig.suptitle(f"SACD-λ-TM, final evaluation at {density} density against {PARAMETER_WORDS[parameter]}: "
                 f"{_interval_words(confidence)} ({seeds})", fontsize=10)
    fig.tight_layout()
    return fig


PARAMETER_WORDS = {"sigma": "σ", "eta": "η"}


def _sensitivity(root: Path, parameter: str, density: str, smooth: int, confidence: float):
    """``(final figure or None, training figure or None, note)`` of one sensitivity study."""
    groups = C.parameter_groups(root, parameter)
    runs = [r for _, _, rs in groups for r in rs]
    values = {key: v for v, key, _ in groups}
    final = C.final_metrics(runs, R.load_evaluations(runs, [density]), density, EVAL_FIGURE_COLUMNS, confidence)
    fig_final = plot_final_against(final, values, parameter, density, confidence) if len(final) >= 2 else None
    curves = C.training_curves(runs, TRAINING_COLUMNS, smooth=smooth, confidence=confidence)
    curves = {key: curves[key] for _, key, _ in groups if key in curves}
    fig_train = None
    if len(curves) >= 2:
        import matplotlib.pyplot as plt

        fig_train, axes = plt.subplots(1, len(TRAINING_COLUMNS), figsize=(3.6 * len(TRAINING_COLUMNS), 3.0))
        PR.plot_training_curves(
            curves, TRAINING_COLUMNS, axes=axes, confidence=confidence, titles=TITLES, bounds=CAMPAIGN_BOUNDS,
            legend_below=True,
            title=f"SACD-λ-TM trained with {PARAMETER_WORDS[parameter]} = "
                  f"{', '.join(f'{v:g}' for v, key, _ in groups if key in curves)}: training episodes, "
                  f"{_interval_words(confidence)}{_smooth_words(smooth)}")
    return fig_final, fig_train


# ---------------------------------------------------------------- generalisation
def plot_generalisation(grid: dict, confidence: float = 0.95, episodes: str = ""):
    """A train density x test density heatmap of success rates, each cell annotated with its interval.

    Parameters
    ----------
    grid : from :func:`mergestudy.tables.curves.generalisation_grid`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    mean = np.asarray(grid["mean"], dtype=float)
    fig, ax = plt.subplots(figsize=(5.4, 1.2 + 1.0 * len(grid["train"])))
    finite = mean[np.isfinite(mean)]
    vmin = float(np.floor(min(finite.min(), 95.0) / 5) * 5) if finite.size else 0.0
    im = ax.imshow(np.ma.masked_invalid(mean), cmap="viridis", vmin=vmin, vmax=100.0, aspect="auto")
    lo_b, hi_b = CAMPAIGN_BOUNDS["success_rate"]
    for i in range(mean.shape[0]):
        for j in range(mean.shape[1]):
            n = int(grid["n"][i, j])
            if not n:
                text, colour = "not evaluated", "k"
            else:
                text = f"{mean[i, j]:.1f} %"
                if np.isfinite(grid["lower"][i, j]):
                    text += (f"\n[{np.clip(grid['lower'][i, j], lo_b, hi_b):.1f}, "
                             f"{np.clip(grid['upper'][i, j], lo_b, hi_b):.1f}]")
                text += f"\n{n} seed{'s' * (n != 1)}"
                colour = "w" if mean[i, j] < vmin + 0.6 * (100.0 - vmin) else "k"
            ax.text(j, i, text, ha="center", va="center", fontsize=8, color=colour)
    ax.set_xticks(range(len(grid["test"])))
    ax.set_xticklabels(grid["test"])
    ax.set_yticks(range(len(grid["train"])))
    ax.set_yticklabels(grid["train"])
    ax.set_xlabel("test density")
    ax.set_ylabel("training density")
    fig.colorbar(im, ax=ax, label="success rate (%)")
    ax.set_title(f"SACD-λ-TM generalisation: success rate{f' ({episodes} episodes per seed)' if episodes else ''}"
                 f"\n{_interval_words(confidence)} in brackets", fontsize=9)
    fig.tight_layout()
    return fig


def _generalisation(root: Path, confidence: float):
    groups = C.generalisation_groups(root)
    if not (root / "generalisation").is_dir() or len(groups) < 2:
        return None
    runs = [r for _, rs in groups for r in rs]
    reports = R.load_evaluations(runs, DENSITY_NAMES)
    grid = C.generalisation_grid(groups, reports, DENSITY_NAMES, confidence=confidence)
    if int(np.sum(grid["n"] > 0, axis=1).astype(bool).sum()) < 2:
        return None
    episodes = "/".join(str(e) for e in sorted({rep.get("episodes") for rep in reports.values()
                                               if isinstance(rep.get("episodes"), int)}))
    return plot_generalisation(grid, confidence, episodes)


# ---------------------------------------------------------------- costs of evaluation episodes
def _cost_histogram(runs: list[R.Run], density: str):
    """:func:`mergestudy.figures.sweep_figures.plot_cost_histogram` of every method of ``runs`` on a log axis
    (most episodes of a good policy cost nothing; the tail is what tells methods apart)."""
    costs = R.episode_costs(runs, R.load_evaluations(runs, [density]), density)
    if not costs:
        return None
    fig = PR.plot_cost_histogram(costs, {r.method: r.label for r in runs}, density_name=density)
    ax = fig.axes[0]
    handles, labels = ax.get_legend_handles_labels()
    sizes = [len(v) for v in costs.values() if len(v)]
    ax.legend(handles, [f"{lab} ({n} episodes)" for lab, n in zip(labels, sizes)], fontsize=8)
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.5 / max(len(v) for v in costs.values()))
    ax.set_ylabel("fraction of episodes (log scale)")
    ax.set_title(f"per-episode evaluation cost at {density} density, pooled over seeds; "
                 f"legend: share above {SUCCESS_MAX_COST}", fontsize=9)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------- collisions during training
def plot_collision_bands(curves: dict, confidence: float = 0.95, title: str = "", colours: dict | None = None):
    """Cumulative training collisions of each method: mean over seeds and its band, final counts in the legend.

    Parameters
    ----------
    curves : from :func:`mergestudy.tables.curves.collision_curves`.
    colours : ``method -> matplotlib colour`` (default: the colour cycle).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    hi_b = CAMPAIGN_BOUNDS["collisions"][1]
    for method, c in curves.items():
        k = c["collisions"]
        n = len(c["seeds"])
        finals = ", ".join(map(str, c["finals"]))
        (line,) = ax.plot(c["env_steps"], k["mean"], lw=1.6, color=(colours or {}).get(method),
                          label=f"{c['label']} ({n} seed{'s' * (n != 1)}; final {finals})")
        ok = ~np.isnan(k["lower"])
        if ok.any():
            ax.fill_between(c["env_steps"], np.clip(np.where(ok, k["lower"], np.nan), 0.0, hi_b),
                            np.where(ok, k["upper"], np.nan), color=line.get_color(), alpha=0.2, lw=0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("collisions since step 0")
    ax.set_title(title or f"cumulative training collisions: {_interval_words(confidence)}", fontsize=9)
    ax.grid(alpha=0.3)
    if curves:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


SHIELD_REFERENCES = ("sacd-lag", "sacd-lag-tm")
"""Runs of ``results`` drawn beside ``shield/<shield>``: SACD-λ without a shield, SACD-λ-TM behind the paper's."""


def _shield_runs(results: list[R.Run], shielded: list[R.Run]) -> list[R.Run]:
    """The runs of the shield comparison, labelled by their shield: ``results``' SACD-λ and SACD-λ-TM,
    then every ``shield/<shield>`` group."""
    import dataclasses

    from mergelab.training.checkpoint import read_json

    out = []
    for r in [r for m in SHIELD_REFERENCES for r in results if r.method == m] + shielded:
        if r.agent:
            continue
        shield = (read_json(r.path / CONFIG_FILE) or {}).get("shield") or ("none" if r.method == "sacd-lag"
                                                                             else r.method)
        words = "no shield" if shield == "none" else f"{'MPC' if shield == 'mpc' else shield} shield"
        # a group whose directory is not its shield's name is a variant (another rule, another buffer): say so
        variant = "" if r.method in (shield, *SHIELD_REFERENCES) else f", {r.method}"
        out.append(dataclasses.replace(r, label=f"{words} ({r.label}{variant})"))
    return out


# ---------------------------------------------------------------- everything
def plot_campaign(root: str | os.PathLike, smooth: int = 1, density: str = "medium",
                  confidence: float = 0.95, dpi: int = DPI) -> list[Drawn]:
    """Every figure of :data:`CAMPAIGN_FIGURES` whose inputs exist, written into ``root/figures/``.

    Parameters
    ----------
    root : a campaign directory (see the module's description).
    smooth : trailing moving average over this many log rows, per seed, before averaging.
    density : density of the cost histogram and of the sensitivity figures' final evaluation.

    Returns
    -------
    list of Drawn
        One per figure, in the order of :data:`CAMPAIGN_FIGURES`: the path written, or None and the inputs
        that are missing. A figure drawn without some of its methods names them in its note.

    Raises
    ------
    FileNotFoundError
        If ``root`` is not a directory.
    """
    import matplotlib.pyplot as plt

    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"campaign directory {root} does not exist")
    parts = C.campaign_groups(root)
    results, drawn = parts["results"], []
    refs = _references(results)

    def save(name: str, fig, note: str = "") -> None:
        if fig is None:
            stale = root / "figures" / f"{name}.png"
            note = CAMPAIGN_FIGURES[name].format(density=density)
            drawn.append(Drawn(name, None, note + (f"; {stale} is left from an earlier run" if stale.exists() else "")))
            return
        path = PR.save_figure(fig, root / "figures" / f"{name}.png", dpi=dpi)
        plt.close(fig)
        drawn.append(Drawn(name, path, note))

    for kind in ("training", "eval"):
        for which in SETS:
            fig, missing = _set_figure(results, which, kind, smooth, confidence, refs)
            log = LOG_FILE if kind == "training" else EVAL_LOG_FILE
            save(f"{kind}_{which}", fig, f"missing {', '.join(missing)}: no results/<method>/seed<k>/ with "
                                         f"policy.pt and {log}" if missing else "")
    for parameter in ("sigma", "eta"):
        fig_final, fig_train = _sensitivity(root, parameter, density, smooth, confidence)
        save(f"{parameter}_final", fig_final)
        save(f"{parameter}_training", fig_train)
    save("generalisation", _generalisation(root, confidence))
    save("cost_histogram", _cost_histogram(results, density))
    curves = C.collision_curves(results, confidence)
    save("training_collisions", plot_collision_bands(
        curves, confidence, f"cumulative training collisions per method: {_interval_words(confidence)}", COLOURS)
        if curves else None)
    curves = C.collision_curves(_shield_runs(results, parts["shield"]), confidence) if parts["shield"] else {}
    save("shield_collisions", plot_collision_bands(
        curves, confidence, f"cumulative training collisions per shield: {_interval_words(confidence)}")
        if curves else None)
    for name, draw in DIAL_FIGURES.items():
        save(name, draw(root, density, confidence))
    return drawn


__all__ = ["CAMPAIGN_BOUNDS", "CAMPAIGN_FIGURES", "Drawn", "EVAL_FIGURE_COLUMNS", "TRAINING_COLUMNS", "figure_paths", "plot_campaign",
           "plot_collision_bands", "plot_final_against", "plot_generalisation"]
