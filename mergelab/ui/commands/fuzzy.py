"""``mergelab fuzzy --density RHO --risk PCT [--plot out.png]``: the cost limit eta, step by step."""

from __future__ import annotations

import argparse

from mergelab.core import fuzzy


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
                        help=f"grid points on the eta universe (default {fuzzy.RESOLUTION})")
    parser.add_argument("--plot", metavar="PNG", help="save the aggregation picture to this file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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
        from mergelab.ui.plots.fuzzy import plot_aggregation

        plot_aggregation(args.density, args.risk, system).savefig(args.plot, dpi=120)
        print(f"saved {args.plot}")
    return 0
