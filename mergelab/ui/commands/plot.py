"""``mergelab plot``: training curves and cost histograms of a sweep (see :mod:`mergelab.ui.plots.results`)."""

from __future__ import annotations

import argparse

from mergelab.ui.commands import _checks as C


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "plot", help="training curves (mean and 95 %% t-interval over seeds) and per-episode cost histograms",
        description="Draw average reward, average cost and crash ratio against environment steps for every "
        "method of a sweep (mean over seeds, Student-t 95 %% interval of the mean), and the histogram of "
        "per-episode evaluation costs (from the eval_<density>.json files that mergelab table writes). "
        "Writes DIR/training_curves.png and DIR/cost_histogram.png.")
    p.add_argument("dir", help="sweep directory (mergelab sweep --out)")
    p.add_argument("--smooth", type=int, default=1,
                   help="moving average over this many log rows, 1..100000 (default 1)")
    p.add_argument("--density", default="medium", help="density of the cost histogram (default medium)")
    p.add_argument("--confidence", type=float, default=0.95, help="interval confidence in (0, 1) (default 0.95)")
    p.add_argument("--collisions", action="store_true",
                   help="also draw cumulative training collisions against environment steps, one line per run "
                   "(every DIR/<group>/seed<k>/log.csv), as DIR/training_collisions.png")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> None:
    """Every argument and the files it names, before anything is drawn or written."""
    from mergelab.run.curves import CURVE_COLUMNS

    C.integer("--smooth", args.smooth, 1, 100_000)
    C.density("--density", args.density)  # the text names the cached eval_<density>.json files
    C.number("--confidence", args.confidence, 0.0, 1.0, open_lo=True, open_hi=True)
    out = C.sweep_dir("DIR", args.dir, CURVE_COLUMNS)
    C.output_files("DIR", [out / "training_curves.png", out / "cost_histogram.png"]
                   + ([out / "training_collisions.png"] if getattr(args, "collisions", False) else []))


def run(args: argparse.Namespace) -> int:
    check(args)
    from mergelab.ui.plots import results as P

    paths = P.plot_sweep(args.dir, smooth=args.smooth, density=args.density, confidence=args.confidence)
    if getattr(args, "collisions", False):
        paths["training_collisions"] = P.plot_training_collisions(args.dir)
    for kind, path in paths.items():
        print(f"wrote {path}" if path else f"no {kind}: {P.MISSING[kind]}")
    return 0
