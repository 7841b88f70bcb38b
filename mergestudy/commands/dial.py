"""``mergelab dial``: the risk dial and the cost-limit study of a data root, checked with intervals (see
:mod:`mergestudy.studies.risk_dial` and :mod:`mergestudy.studies.eta_sensitivity`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from mergelab.core.checks import check_integer
from mergelab.training.seeds import FRONTIER_SEED_BASE
from mergelab.ui import arguments as C
from mergestudy.paper.tables import DENSITIES

TIGHT_BLOCK = "dial-tight/dial.md"
"""The block quoting the dial trained with the tight-merge cost, filled where a --readme file has one."""
DIAL_BLOCKS = ("dial/dial.md", "sensitivity/eta.md", TIGHT_BLOCK)
"""Every block a --readme file may hold (each file at least one): the dial, the cost limit against eta and the
dial trained with the tight-merge cost, named by their paths under ROOT (``dial/dial.md`` is not
``dial-tight/dial.md``)."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "dial", help="does the user's risk preference move cost and time to merge? and the cost against eta",
        description="Read the final evaluations of ROOT/dial/risk<r>/seed<k>/ (one policy per risk level 10, 50, "
        "90 %%) and ROOT/dial/conditioned/seed<k>/ (one risk-conditioned policy, eval_<density>.json at risk 50 and "
        "eval_r10_/eval_r90_<density>.json), and of ROOT/sensitivity/eta<e>/ and ROOT/binding/eta<e>/. Per policy "
        "kind and level: success %%, mean cost and time to merge as means over training seeds with the Student t "
        "interval over seeds; the differences cost(10) - cost(90) and time to merge(90) - time to merge(10) "
        "(claimed negative) with their t intervals and one-sided tests, paired for the conditioned policy, and the "
        "tests' power for a smallest effect of interest; the goals (holds / "
        "fails / undecided / no data). Per eta: achieved cost, cost / eta, success, time to merge, final lambda. "
        "Prints the tables and writes ROOT/dial/dial.md, dial.json and ROOT/sensitivity/eta.md, eta.json (or all "
        "four into --out); where ROOT/dial-tight/ holds runs (the dial trained with the tight-merge cost c_h), also "
        "ROOT/dial-tight/dial.md, dial.json (--out: dial-tight.md, dial-tight.json); a ROOT of dial-tight/ runs "
        "alone (data/dial-time/) gets that report only. Nothing is evaluated, except with --frontier.")
    p.add_argument("root", metavar="ROOT", help="data root or campaign directory holding dial/ (and sensitivity/, "
                   "binding/)")
    p.add_argument("--density", default="medium", help=f"one of {', '.join(DENSITIES)} (default medium)")
    p.add_argument("--out", help="directory for all four files (default ROOT/dial/ and ROOT/sensitivity/)")
    p.add_argument("--confidence", type=float, default=0.95,
                   help="coverage of every interval, strictly between 0 and 1 (default 0.95)")
    p.add_argument("--frontier", type=int, metavar="EPISODES",
                   help="also drive the scripted gap driver, careful to loose, EPISODES medium scenes each (seeds "
                   f"{FRONTIER_SEED_BASE} + i), and write its time to merge against its cost with and without c_h to "
                   "ROOT/dial-tight/frontier.md, frontier.json (--out: frontier.md, frontier.json)")
    p.add_argument("--gap-jitter", type=float, default=0.0, metavar="S",
                   help="with --frontier: drive scenes whose gaps differ, each gap's v_rear / rho scaled by U[1 - S, "
                   "1 + S], S in [0, 0.9] (default 0, the paper's spacing), into frontier-gaps<S>.md, .json instead")
    p.add_argument("--readme", metavar="FILE", action="append",
                   help="also replace FILE's generated blocks, those it holds of dial/dial.md, sensitivity/eta.md and "
                   "dial-tight/dial.md (each between '<!-- generated ... NAME -->' and '<!-- end of ... NAME -->'), "
                   "keeping every other byte; may be given more than once, and each FILE must hold at least one of "
                   "them (docs/results.md holds all three)")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> dict[str, Path]:
    """Every argument, before anything is read or written; returns the files that will be written."""
    root = C.existing_dir("ROOT", args.root)
    if args.density not in DENSITIES:
        raise ValueError(f"--density {args.density!r}: expected one of {', '.join(DENSITIES)}")
    C.number("--confidence", args.confidence, 0.0, 1.0, open_lo=True, open_hi=True)
    if args.out is not None:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {args.out!r}: expected a directory, not a file")
        dial_dir = eta_dir = out
        tight = {"md": out / "dial-tight.md", "json": out / "dial-tight.json"}
        front_dir = out
    else:
        dial_dir, eta_dir = root / "dial", root / "sensitivity"
        tight = {"md": root / "dial-tight" / "dial.md", "json": root / "dial-tight" / "dial.json"}
        front_dir = root / "dial-tight"
    paths = {"dial_md": dial_dir / "dial.md", "dial_json": dial_dir / "dial.json", "eta_md": eta_dir / "eta.md",
             "eta_json": eta_dir / "eta.json", "tight_md": tight["md"], "tight_json": tight["json"]}
    C.number("--gap-jitter", args.gap_jitter, 0.0, 0.9)
    if args.gap_jitter and args.frontier is None:
        raise ValueError(f"--gap-jitter {args.gap_jitter!r}: only with --frontier (it sets the frontier's scenes)")
    if args.frontier is not None:
        check_integer("--frontier", args.frontier, 2, expected="a number of episodes >= 2")
        from mergestudy.studies.dial_scenes import frontier_name

        stem = frontier_name(args.gap_jitter)
        paths.update(frontier_md=front_dir / f"{stem}.md", frontier_json=front_dir / f"{stem}.json")
    C.output_files("--out" if args.out is not None else "ROOT", paths.values())
    if args.readme is not None:
        from mergestudy.reports.markdown_blocks import check_files

        check_files(args.readme, DIAL_BLOCKS)
    return paths


def run(args: argparse.Namespace) -> int:
    paths = check(args)
    from mergestudy.studies import risk_dial as D
    from mergestudy.studies import eta_sensitivity as E

    # the tables first: with neither dial/ nor dial-tight/ runs it refuses before anything is written
    try:
        table = D.dial_table(args.root, args.density, args.confidence, group="dial-tight")
    except ValueError:  # no dial-tight runs (every argument was checked above)
        table = None
    try:
        dial_table = D.dial_table(args.root, args.density, args.confidence)
    except ValueError:
        if table is None:
            raise
        dial_table = None  # a root of dial-tight/ runs alone (such as data/dial-time/): their report only
        if args.readme is not None:
            raise ValueError(f"--readme {args.readme[0]!r}: {args.root} holds no dial/ runs, so there is no "
                             "dial/dial.md block to fill") from None
    written, dial, eta = [], None, None
    if dial_table is not None:
        dial = D.write_report(paths["dial_md"].parent, "dial", dial_table, D.dial_goals(dial_table), D.dial_markdown)
        eta = E.write_eta_report(args.root, args.out, density=args.density, confidence=args.confidence)
        written += [dial, eta]
    if table is None:
        tight = None
    else:
        tight = D.write_report(paths["tight_md"].parent, paths["tight_md"].stem, table, D.dial_goals(table),
                               D.dial_markdown)
        written.append(tight)
    if args.frontier is not None:
        from mergestudy.studies import dial_scenes as anatomy

        written.append(anatomy.write_frontier(paths["frontier_md"].parent, args.frontier, progress=True,
                                              gap_jitter=args.gap_jitter))
    for p in written:
        print(p["md"].read_text())
    print("wrote " + ", ".join(str(p) for w in written for p in w.values()))
    if args.readme is not None:
        from mergestudy.reports.markdown_blocks import fill_files, report_body

        made = {DIAL_BLOCKS[0]: report_body(dial["md"].read_text(encoding="utf-8")),
                DIAL_BLOCKS[1]: report_body(eta["md"].read_text(encoding="utf-8"))}
        if tight is not None:  # without dial-tight runs, a dial-tight block is left as it is
            made[TIGHT_BLOCK] = report_body(tight["md"].read_text(encoding="utf-8"))
        fill_files(args.readme, DIAL_BLOCKS, made)
    return 0
