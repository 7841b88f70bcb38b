"""``mergelab evaluate``: SPEC §7 metrics of a trained or hand-written policy (see :mod:`mergelab.run.evaluate`)."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    from mergelab.run.evaluate import AGENTS, DEFAULT_SEED_BASE, SHIELDS

    p = subparsers.add_parser(
        "evaluate", help="success, collision, cost, time, reward and interventions over fixed episodes",
        description="Run a policy over fixed evaluation episodes (seed_base + i), greedily by default, with "
        "the method's own shield (--shield auto), and print / write the metrics of SPEC §7.")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--policy", metavar="PATH", help="policy.pt or checkpoint.pt written by mergelab train")
    who.add_argument("--agent", choices=AGENTS, help="a hand-written policy or the Lattice planner instead "
                     "(lattice also reports its planning time per decision)")
    p.add_argument("--density", default="medium", help="low, medium, high or a float rho (default medium)")
    p.add_argument("--episodes", type=int, default=400, help="episodes (default 400)")
    p.add_argument("--seed-base", type=int, default=DEFAULT_SEED_BASE,
                   help=f"episode i uses seed SEED_BASE + i (default {DEFAULT_SEED_BASE})")
    p.add_argument("--stochastic", action="store_true", help="sample from the policy instead of acting greedily")
    p.add_argument("--shield", choices=SHIELDS, default="auto",
                   help="auto: the method's own (none for --agent); none; mpc; simple")
    p.add_argument("--algo", metavar="METHOD", help="require the policy file to hold this method")
    p.add_argument("--risk", type=float, help="the user's risk preference in %% (required by a risk-conditioned "
                   "policy, whose eta input it sets; recorded for the others)")
    p.add_argument("--json", metavar="OUT", help="write the report (metrics, per-episode rows, provenance) here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mergelab.run import checkpoint as ckpt
    from mergelab.run.evaluate import evaluate, format_report

    report = evaluate(policy=args.policy, agent=args.agent, density=args.density, episodes=args.episodes,
                      seed_base=args.seed_base, stochastic=args.stochastic, shield=args.shield,
                      method=args.algo, progress=True, risk=args.risk)
    print(format_report(report))
    if args.json:
        ckpt.atomic_write_json(args.json, report)
        print(f"wrote {args.json}")
    return 0
