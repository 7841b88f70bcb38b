"""``mergelab table``: the paper's results table from a sweep directory, with confidence intervals (see
:mod:`mergestudy.tables.results_table` and :mod:`mergestudy.stats`)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergelab.ui import arguments as C
from mergestudy.paper.tables import DENSITIES

STUDY_BLOCKS = ("sensitivity/sigma.md", "generalisation/generalisation.md")
"""The blocks quoting the σ and generalisation studies' tables, filled where a --readme file has them."""
TABLE_BLOCKS = ("headline.md", "table.md", "claims.md", *STUDY_BLOCKS)
"""Every block a --readme file may hold (each file at least one): the headline (the README's), the table, the
claims' list and the studies' tables (the results document's)."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "table", help="evaluate every run of a sweep and print the paper's table beside the paper's numbers",
        description="Evaluate every OUT/<method>/seed<k>/policy.pt at each density (or read its cached "
        "eval_<density>.json); give success rate, collision rate, average cost, average time (start to goal) and "
        "time to merge as means over training seeds of one value per seed with the Student t interval over "
        "seeds (with one seed: that policy's evaluation noise, Wilson for a rate, a bootstrap over its episodes "
        "for a mean); set the "
        "paper's numbers beside them, mark where the paper's number lies outside our interval, say which "
        "comparisons these seeds and episodes can separate, print the table and write DIR/table.md, "
        "table.csv and table.json.")
    p.add_argument("dir", help="sweep directory (mergelab sweep --out)")
    p.add_argument("--episodes", type=int, default=400,
                   help=f"evaluation episodes per run and density, 1..{C.MAX_EPISODES} (default 400); a cached "
                   "evaluation of more episodes is read (its first episodes), never replaced by a shorter one")
    p.add_argument("--densities", default=",".join(DENSITIES),
                   help=f"comma-separated (default {','.join(DENSITIES)})")
    p.add_argument("--agents", default="", help="hand-written agents to evaluate once and add (e.g. lattice)")
    p.add_argument("--seed-base", type=int, help=f"first evaluation seed (default {FINAL_EVAL_SEED_BASE})")
    p.add_argument("--jobs", type=int, help="evaluations at once (default os.cpu_count(); 1: in this process)")
    p.add_argument("--confidence", type=float, default=0.95,
                   help="coverage of every interval, strictly between 0 and 1 (default 0.95)")
    p.add_argument("--methods", default="",
                   help="only these methods of DIR (comma-separated, e.g. sacd-lag-tm for the headline row on more "
                   "episodes); the files are then named by --stem")
    p.add_argument("--stem", default="table",
                   help="name of the files written into DIR: STEM.md, STEM.csv, STEM.json (default table)")
    p.add_argument("--fresh", action="store_true", help="evaluate again even where a matching evaluation exists")
    p.add_argument("--claims", nargs="?", const="", default=None, metavar="ROOT",
                   help="also check the paper's claims against the table (holds / fails / undecided / no data, by "
                   "seed-level Welch tests, per check and after Holm's correction; mergestudy.claims.paper_claims), "
                   "print them and write DIR/claims.md and claims.json, and the sensitivity and generalisation "
                   "studies' tables ROOT/sensitivity/sigma.md and ROOT/generalisation/generalisation.md; the runs "
                   "outside DIR (shield/, sensitivity/, generalisation/, dial/) are read from ROOT (default: DIR's "
                   "parent)")
    p.add_argument("--readme", metavar="FILE", action="append",
                   help="with --claims: also replace FILE's generated blocks, those it holds of headline.md (the "
                   "headline DIR/headline.md: SACD-λ-TM beside the paper at each density, the interval's coverage, the "
                   "claims surviving Holm's correction), table.md, claims.md (its list), sensitivity/sigma.md and "
                   "generalisation/generalisation.md (each between '<!-- generated ... NAME -->' and '<!-- end of "
                   "... NAME -->'), keeping every other byte; may be given more than once (README.md holds the "
                   "headline, docs/results.md the others), and each FILE must hold at least one of them")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    """Every argument and the files it names, before anything is evaluated or written; returns the
    densities and the agents."""
    from mergelab.training.evaluation import AGENTS

    out = C.sweep_dir("DIR", args.dir)
    C.integer("--episodes", args.episodes, 1, C.MAX_EPISODES)
    densities = C.names("--densities", args.densities, [d for d in args.densities.split(",") if d.strip()])
    for d in densities:
        C.density("--densities", d)  # each names a cached eval_<density>.json: the text is kept
    agents = C.names("--agents", args.agents, list(AGENTS)) if args.agents.strip() else []
    C.optional(C.seed, "--seed-base", args.seed_base)
    C.optional(C.integer, "--jobs", args.jobs, 1, C.MAX_JOBS)
    C.number("--confidence", args.confidence, 0.0, 1.0, open_lo=True, open_hi=True)
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}", args.stem):
        raise ValueError(f"--stem {args.stem!r}: expected a file name stem of letters, digits, '.', '_' or '-'")
    if args.methods.strip() and args.claims is not None:
        raise ValueError("--methods with --claims: the claims compare every method; give one of them")
    if args.methods.strip() and args.stem == "table":
        raise ValueError("--methods: give --stem too, so that the table of every method (table.md) is kept")
    if args.methods.strip():
        from mergelab.training.methods import method_names

        C.names("--methods", args.methods, [*method_names(), *AGENTS])
    from mergestudy.reports.headline import HEADLINE_FILE

    if args.stem == Path(HEADLINE_FILE).stem:
        raise ValueError(f"--stem {args.stem!r}: that is the name of the headline --claims writes "
                         f"({HEADLINE_FILE}); give another")
    C.output_files("DIR", [out / f"{args.stem}.md", out / f"{args.stem}.csv", out / f"{args.stem}.json"]
                   + ([out / "claims.md", out / "claims.json", out / HEADLINE_FILE] if args.claims is not None else []))
    if args.claims:
        C.existing_dir("--claims", args.claims)
    if args.readme is not None:
        _check_readme(args)
    for name in agents:
        if (out / name).exists() and not (out / name).is_dir():
            raise ValueError(f"--agents {args.agents!r}: {out / name} is a file; the evaluations of {name} go in a "
                             "directory of that name")
    return densities, agents


def _check_readme(args: argparse.Namespace) -> None:
    from mergestudy.reports.markdown_blocks import check_files

    if args.claims is None or args.stem != "table":
        raise ValueError(f"--readme {args.readme[0]!r}: give --claims too (and no --stem), so that its blocks are made")
    check_files(args.readme, TABLE_BLOCKS)


def run(args: argparse.Namespace) -> int:
    densities, agents = check(args)
    from mergestudy.tables import results_table as R
    runs = R.discover_runs(args.dir)
    if args.methods.strip():
        wanted = [m.strip() for m in args.methods.split(",") if m.strip()]
        found = {r.method for r in runs}
        stray = [m for m in wanted if m not in found]
        if stray:
            raise ValueError(f"--methods {args.methods!r}: no runs of {', '.join(stray)} under {args.dir}; "
                             f"expected some of {', '.join(sorted(found))}")
        runs = [r for r in runs if r.method in wanted]
    have = {r.method for r in runs if r.agent}
    for name in agents:
        if name not in have:
            runs.append(R.Run(name, None, Path(args.dir) / name, name))
    if not runs:
        raise ValueError(f"no runs (<method>/seed<k>/policy.pt) under {args.dir}; run mergelab sweep first")
    reports = R.evaluate_runs(runs, densities, episodes=args.episodes, seed_base=args.seed_base, jobs=args.jobs,
                              reuse=not args.fresh)
    table = R.results_table(runs, reports, densities, confidence=args.confidence)
    paths = R.write_table(args.dir, table, stem=args.stem)
    print(R.table_markdown(table))
    print(f"wrote {paths['md']}, {paths['csv']}, {paths['json']}")
    if args.claims is not None:
        from mergestudy.claims import paper_claims as K
        from mergelab.training.checkpoint import atomic_write_json, atomic_write_text

        found = K.check_claims(table, args.dir, args.claims or None)
        md, js = Path(args.dir) / "claims.md", Path(args.dir) / "claims.json"
        short = K.claims_markdown(found, detail=False, confidence=args.confidence)
        atomic_write_text(md, short + "\n#### Every check, with its numbers\n\n"
                          + K.claims_markdown(found, confidence=args.confidence, header=False))
        atomic_write_json(js, K.claims_json(found))
        print(short)
        print(f"wrote {md}, {js}")
        from mergestudy.studies.sigma_and_generalisation import write_study_tables

        studies = write_study_tables(table, Path(args.claims) if args.claims else Path(args.dir).parent, args.episodes)
        if studies:
            print("wrote " + ", ".join(str(p) for p in studies.values()))
        from mergestudy.reports.headline import write_headline

        headline = write_headline(args.dir, table, K.family_summary(found))
        print(f"wrote {headline}")
        if args.readme is not None:
            from mergestudy.reports.markdown_blocks import claims_list, fill_files, report_body

            made = {"headline.md": headline.read_text(encoding="utf-8"), "table.md": R.table_markdown(table),
                    "claims.md": claims_list(md.read_text(encoding="utf-8"))}
            for key, name in (("sigma_md", STUDY_BLOCKS[0]), ("generalisation_md", STUDY_BLOCKS[1])):
                if key in studies:  # a block of a study whose runs are not in yet is left as it is
                    made[name] = report_body(studies[key].read_text(encoding="utf-8"))
            fill_files(args.readme, TABLE_BLOCKS, made)
    return 0
