"""``mergelab shields collisions|theorem1``: the shields measured side by side
(:mod:`mergestudy.studies.shields_compared`), with their table written beside their rows and quoted into
documents."""

from __future__ import annotations

import argparse
import time

from mergelab.ui import arguments as C


def register(subparsers) -> None:
    from mergelab.sim.shield_names import SHIELDS
    from mergelab.ui.deferred import DeferredChoices

    p = subparsers.add_parser(
        "shields", help="collisions behind each shield, or Theorem 1 by Monte Carlo, with Wilson intervals",
        description="collisions: an agent evaluated with no shield and with each shield on the evaluation seeds; "
        "theorem1: whether a shielded action costs less (Q_c) where the shield intervenes.")
    p.add_argument("what", choices=("collisions", "theorem1"))
    p.add_argument("--shields", help=f"comma-separated, of none,{','.join(SHIELDS)} (default: all for collisions, "
                   "mpc,horizon for theorem1)")
    p.add_argument("--agent", default="random", choices=DeferredChoices("mergelab.training.methods", "AGENTS"),
                   metavar="AGENT", help="the policy measured: %(choices)s (default random)")
    p.add_argument("--episodes", type=int, default=200, help="collisions: episodes per shield (default 200)")
    p.add_argument("--states", type=int, default=100, help="theorem1: states (default 100)")
    p.add_argument("--rollouts", type=int, default=8, help="theorem1: rollouts per state and action (default 8)")
    p.add_argument("--max-episodes", type=int, help="theorem1: most episodes to find the states (default 20 per state)")
    p.add_argument("--json", metavar="PATH.json", help="write the rows with the command, commit, date, wall time and "
                   "cores to PATH.json and their table to PATH.md (atomically)")
    p.add_argument("--readme", action="append", metavar="FILE",
                   help="with --json: a Markdown file whose generated block of that table is replaced (every other "
                   "byte kept); give it once per file")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> tuple[str, ...]:
    """Every argument, before any episode; returns the shields."""
    from mergestudy.studies.shields_compared import COLLISION_SHIELDS, THEOREM1_SHIELDS

    shields = tuple(args.shields.split(",")) if args.shields else (
        COLLISION_SHIELDS if args.what == "collisions" else THEOREM1_SHIELDS)
    for name in shields:
        if name not in COLLISION_SHIELDS:
            raise ValueError(f"--shields {args.shields!r}: {name!r} is not a shield; expected some of "
                             f"{', '.join(COLLISION_SHIELDS)}")
    for flag, value in (("--episodes", args.episodes), ("--states", args.states), ("--rollouts", args.rollouts),
                        ("--max-episodes", args.max_episodes)):
        if value is not None:
            C.integer(flag, value, 1, C.MAX_EPISODES)
    if args.readme and not args.json:
        raise ValueError("--readme: needs --json, whose table it quotes")
    if args.json is not None:
        if not args.json.endswith(".json"):
            raise ValueError(f"--json {args.json!r}: expected a path ending in .json")
        C.output_file("--json", args.json)
    if args.readme:
        from mergestudy.reports.markdown_blocks import check_files
        from mergestudy.studies.shields_compared import block_name

        check_files(args.readme, (block_name(args.json),))
    return shields


def run(args: argparse.Namespace) -> int:
    shields = check(args)
    from mergestudy.studies import shields_compared as S

    t0 = time.perf_counter()
    if args.what == "collisions":
        rows = S.collision_table(shields, agent=args.agent, episodes=args.episodes)
        print(S.format_collisions(rows))
    else:
        rows = S.theorem1_table(shields, n_states=args.states, n_rollouts=args.rollouts, agent=args.agent,
                                max_episodes=args.max_episodes)
        print(S.format_theorem1(rows))
    if args.json:
        from mergelab.training import checkpoint as ckpt

        doc = S.write(args.what, rows, args.json, ckpt.invocation(), time.perf_counter() - t0)
        if args.readme:
            from mergestudy.reports.markdown_blocks import fill_files

            name = S.block_name(args.json)
            fill_files(args.readme, (name,), {name: S.markdown(args.what, doc)})
    return 0
