"""``mergelab fuzzy --density RHO --risk PCT [--plot out.png]``: the cost limit eta, step by step."""

from __future__ import annotations

import argparse

from mergelab.core import fuzzy
from mergelab.ui import arguments as C

MAX_RESOLUTION = 1_000_000
PLOT_FORMATS = ("png", "pdf", "svg", "jpg", "jpeg")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "fuzzy",
        help="cost limit eta from traffic density and risk preference (Mamdani inference)",
        description="Print the memberships, firing strengths and cost limit eta of paper §III-C "
        "(Table I rules, centroid defuzzification). Example: mergelab fuzzy --density 0.57 --risk 45",
    )
    parser.add_argument("--density", type=float, required=True, help="traffic density in [0.5, 1]")
    parser.add_argument("--risk", type=float, required=True, help="risk preference in percent, [0, 100]")
    parser.add_argument("--resolution", type=int, default=fuzzy.RESOLUTION,
                        help=f"grid points on the eta universe, 3..{MAX_RESOLUTION} (default {fuzzy.RESOLUTION})")
    parser.add_argument("--plot", metavar="PNG", help="save the aggregation picture to this file "
                        f"({', '.join('.' + f for f in PLOT_FORMATS)})")
    parser.set_defaults(func=run)


def check(args: argparse.Namespace) -> None:
    """Every argument, before anything is computed or written."""
    C.number("--density", args.density, 0.5, 1.0)
    C.risk("--risk", args.risk)
    C.integer("--resolution", args.resolution, 3, MAX_RESOLUTION)
    if args.plot is not None:
        C.output_file("--plot", args.plot)
        suffix = args.plot.rsplit(".", 1)[-1].lower() if "." in args.plot else ""
        if suffix not in PLOT_FORMATS:
            raise ValueError(f"--plot {args.plot!r}: expected a file name ending in one of "
                             f"{['.' + f for f in PLOT_FORMATS]}")


def run(args: argparse.Namespace) -> int:
    check(args)
    system = fuzzy.default_cost_limit(args.resolution)
    m = system.memberships(args.density, args.risk)
    strengths = system.firing_strengths(args.density, args.risk)
    eta = system.cost_limit(args.density, args.risk)
    print(f"density = {args.density:g}, risk = {args.risk:g} %")
    for variable, sets in m.items():
        print(f"  {variable:8s} " + "  ".join(f"{name} {float(mu):.4f}" for name, mu in sets.items()))
    print("firing strengths (max over rules of min of antecedents):")
    print("  " + "  ".join(f"{name} {float(s):.4f}" for name, s in strengths.items()))
    print(f"eta = {eta:.6f}  (centroid on {system.resolution} points over [0, 0.1])")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import io

        from mergelab.training.checkpoint import atomic_write_bytes
        from mergelab.ui.plots.fuzzy_plots import plot_aggregation

        buf = io.BytesIO()
        plot_aggregation(args.density, args.risk, system).savefig(buf, format=args.plot.rsplit(".", 1)[-1].lower(),
                                                                  dpi=120)
        atomic_write_bytes(C.make_parent(args.plot), lambda f: f.write(buf.getvalue()))
        print(f"saved {args.plot}")
    return 0
