"""``mergelab plot``: training curves and cost histograms of a sweep, or every figure of a campaign
(see :mod:`mergestudy.figures.sweep_figures` and :mod:`mergestudy.figures.campaign_figures`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mergelab.ui import arguments as C
from mergelab.training.run_files import EVAL_LOG_FILE

CAMPAIGN_PARTS = ("results", "sensitivity", "generalisation", "shield")
"""The folders of a campaign directory (``mergelab plot DIR --all``)."""
EVAL_LOG_COLUMNS = ("success_rate", "collision_rate", "average_cost")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="training curves (mean and 95 %% t-interval over seeds), cost histograms, or --all: "
        "every figure of a campaign",
        description="Draw average reward, average cost and crash ratio against environment steps for every "
        "method of a sweep (mean over seeds, Student-t 95 %% interval of the mean), and the histogram of "
        "per-episode evaluation costs (from the eval_<density>.json files that mergelab table writes). "
        "Writes DIR/training_curves.png and DIR/cost_histogram.png. With --all, DIR is a campaign directory "
        "(results/<method>/seed<k>/, sensitivity/sigma<value>/ and eta<value>/, generalisation/train-<density>/, "
        "shield/<shield>/): every figure whose inputs exist is written into DIR/figures/ (training curves of "
        "the comparative and ablation studies, evaluation during training, sigma and eta sensitivity, "
        "generalisation heatmap, cost histogram, cumulative training collisions), and for each figure the "
        "path or the inputs it lacks is printed. Existing figures are replaced.")
    p.add_argument("dir", help="sweep directory (mergelab sweep --out), or with --all a campaign directory")
    p.add_argument("--all", action="store_true", dest="campaign",
                   help="DIR is a campaign directory: write all its figures into DIR/figures/")
    p.add_argument("--smooth", type=int, default=1,
                   help="moving average over this many log rows, 1..100000 (default 1)")
    p.add_argument("--density", default="medium",
                   help="density of the cost histogram and, with --all, of the sensitivity figures' final "
                   "evaluation (default medium)")
    p.add_argument("--confidence", type=float, default=0.95, help="interval confidence in (0, 1) (default 0.95)")
    p.add_argument("--collisions", action="store_true",
                   help="also draw cumulative training collisions against environment steps, one line per run "
                   "(every DIR/<group>/seed<k>/log.csv), as DIR/training_collisions.png (--all draws the "
                   "per-method figures in DIR/figures/ instead)")
    p.set_defaults(func=run)


def _eval_logs(flag: str, out: Path) -> None:
    """Every ``*/seed*/eval_log.csv`` under ``out`` has env_steps of numbers and the evaluation columns."""
    import math

    from mergestudy.tables.curves import read_log

    for f in sorted(out.glob(f"*/seed*/{EVAL_LOG_FILE}")):
        try:
            log = read_log(f)
        except (OSError, ValueError) as err:
            raise ValueError(f"{f}: unreadable evaluation log ({err})") from None
        if not log:
            continue
        missing = [c for c in ("env_steps", *EVAL_LOG_COLUMNS) if c not in log]
        if missing:
            raise ValueError(f"{f}: expected an evaluation log with the columns {missing} (columns: {sorted(log)})")
        if not all(math.isfinite(v) for v in log["env_steps"]):
            raise ValueError(f"{f}: the env_steps column holds values that are not numbers")


def check_campaign(args: argparse.Namespace) -> None:
    """``DIR`` of ``--all``: a directory with at least one campaign folder, whose logs and evaluations
    can be read, and ``DIR/figures/`` writable."""
    from mergestudy.figures.campaign_figures import TRAINING_COLUMNS, figure_paths

    root = C.existing_dir("DIR", args.dir)
    parts = [root / p for p in CAMPAIGN_PARTS if (root / p).is_dir()]
    if not parts:
        raise ValueError(f"DIR {args.dir!r}: expected a campaign directory holding "
                         f"{', '.join(p + '/' for p in CAMPAIGN_PARTS)} (none is there; without --all, DIR is "
                         "one sweep)")
    for part in parts:
        C.sweep_dir("DIR", part, TRAINING_COLUMNS)
        _eval_logs("DIR", part)
    C.output_files("DIR", figure_paths(root))


def check(args: argparse.Namespace) -> None:
    """Every argument and the files it names, before anything is drawn or written."""
    from mergestudy.tables.curves import CURVE_COLUMNS

    C.integer("--smooth", args.smooth, 1, 100_000)
    C.density("--density", args.density)  # the text names the cached eval_<density>.json files
    C.number("--confidence", args.confidence, 0.0, 1.0, open_lo=True, open_hi=True)
    if getattr(args, "campaign", False):
        check_campaign(args)
        return
    out = C.sweep_dir("DIR", args.dir, CURVE_COLUMNS)
    C.output_files("DIR", [out / "training_curves.png", out / "cost_histogram.png"]
                   + ([out / "training_collisions.png"] if getattr(args, "collisions", False) else []))


def run(args: argparse.Namespace) -> int:
    check(args)
    if getattr(args, "campaign", False):
        from mergestudy.figures import campaign_figures as K

        for drawn in K.plot_campaign(args.dir, smooth=args.smooth, density=args.density,
                                     confidence=args.confidence):
            print(drawn.line())
        return 0
    from mergestudy.figures import sweep_figures as P

    paths = P.plot_sweep(args.dir, smooth=args.smooth, density=args.density, confidence=args.confidence)
    if getattr(args, "collisions", False):
        paths["training_collisions"] = P.plot_training_collisions(args.dir)
    for kind, path in paths.items():
        print(f"wrote {path}" if path else f"no {kind}: {P.MISSING[kind]}")
    return 0
