"""``mergelab evaluate``: the evaluation metrics of a trained or hand-written policy (see :mod:`mergelab.training.evaluation`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergelab.ui.deferred import DeferredChoices
from mergelab.ui import arguments as C
from mergelab.training.run_files import POLICY_FILE

# mergelab.training.evaluation imports torch: its names are read only when a choice is checked or shown
_EVALUATE = "mergelab.training.evaluation"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate", help="success, collision, cost, time, reward and interventions over fixed episodes",
        description="Run a policy over fixed evaluation episodes (seed_base + i), greedily by default, with "
        "the method's own shield (--shield auto), and print / write the metrics (success, collision, cost, time to merge and to goal, shield interventions per situation; docs/modelling.md#evaluation).")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--policy", metavar="PATH", help="policy.pt or checkpoint.pt written by mergelab train")
    who.add_argument("--agent", choices=DeferredChoices(_EVALUATE, "AGENTS"), metavar="AGENT",
                     help="%(choices)s: a hand-written policy or the Lattice planner instead "
                     "(lattice also reports its planning time per decision)")
    p.add_argument("--density", default="medium", help=f"{C.DENSITY_HELP} (default medium)")
    p.add_argument("--episodes", type=int, default=400, help="episodes (default 400)")
    p.add_argument("--seed-base", type=int,
                   help=f"episode i uses seed SEED_BASE + i (default {FINAL_EVAL_SEED_BASE}, the fixed evaluation "
                   "seeds, disjoint from training seeds)")
    p.add_argument("--stochastic", action="store_true", help="sample from the policy instead of acting greedily")
    p.add_argument("--shield", choices=DeferredChoices("mergelab.training.config", "SHIELD_CHOICES"), default="auto",
                   metavar="SHIELD", help="%(choices)s: auto is the method's own shield (none for --agent), none "
                   "no shield, the others a shield by name (default auto)")
    p.add_argument("--algo", metavar="METHOD", help="require the policy file to hold this method")
    p.add_argument("--risk", type=float, help="the user's risk preference in %% (required by a risk-conditioned "
                   "policy, whose eta input it sets; recorded for the others)")
    p.add_argument("--json", metavar="OUT", help="write the report (metrics, per-episode rows, provenance) here")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> None:
    """Every argument, before anything runs (see :mod:`mergelab.ui.arguments`)."""
    policy = None if args.policy is None else Path(args.policy)
    if policy is not None:
        policy = C.existing_file("--policy", policy / POLICY_FILE if policy.is_dir() else policy)
    args.density = C.density("--density", args.density)
    C.integer("--episodes", args.episodes, 1, C.MAX_EPISODES)
    C.optional(C.seed, "--seed-base", args.seed_base)
    C.optional(C.risk, "--risk", args.risk)
    if args.algo is not None and not args.algo.strip():
        raise ValueError(f"--algo {args.algo!r}: expected a method name such as sacd-lag-tm")
    if args.json is not None:
        C.output_file("--json", args.json, inputs=[policy])


def run(args: argparse.Namespace) -> int:
    check(args)
    from mergelab.training import checkpoint as ckpt
    from mergelab.training.evaluation import evaluate, format_report

    seed_base = FINAL_EVAL_SEED_BASE if args.seed_base is None else args.seed_base
    report = evaluate(policy=args.policy, agent=args.agent, density=args.density, episodes=args.episodes,
                      seed_base=seed_base, stochastic=args.stochastic, shield=args.shield,
                      method=args.algo, progress=True, risk=args.risk)
    print(format_report(report))
    if args.json:
        ckpt.atomic_write_json(C.make_parent(args.json), report)
        print(f"wrote {args.json}")
    return 0
