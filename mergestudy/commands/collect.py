"""``mergelab collect``: copy a campaign's finished runs (their small files) into ``data/`` and regenerate
``data/runs.md`` (see :mod:`mergestudy.experiments.collect`)."""

from __future__ import annotations

import argparse

from mergelab.ui import arguments as C


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "collect", help="copy a campaign's finished runs (small files only) into data/ and regenerate runs.md",
        description="For every run of the paper's campaign under CAMPAIGN_DIR that is trained and fully "
        "evaluated, copy done.json, policy.pt, config.json, log.csv, eval_log.csv and eval_<density>.json into "
        "INTO/<the same relative path>/ (each file atomically; never checkpoint.pt or the *.out/*.err logs), "
        "with each evaluation's policy field rewritten to the policy's path in the repository. Files already "
        "there are not overwritten; a run whose destination holds another policy.pt is a conflict and gets "
        "nothing. Then INTO/runs.md is regenerated. Prints one line per run and a summary.")
    p.add_argument("campaign_dir", metavar="CAMPAIGN_DIR", help="campaign directory (mergelab sweep --preset paper "
                   "--out)")
    p.add_argument("--into", default="data", help="existing data directory to copy into (default data)")
    p.add_argument("--dry-run", action="store_true", help="say what would be copied; write nothing")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> None:
    """Every argument, before any run is read or any file written."""
    C.existing_dir("CAMPAIGN_DIR", args.campaign_dir)
    into = C.existing_dir("--into", args.into)
    C.output_file("--into", into / "runs.md")


def run(args: argparse.Namespace) -> int:
    check(args)
    from pathlib import Path

    from mergestudy.experiments.collect import ACTIONS, RUNS_FILE, collect, table_runs, write_runs_table

    done = collect(args.campaign_dir, args.into, dry_run=args.dry_run)
    width = max([len(c.run) for c in done] + [3])
    for c in done:
        word = "would copy" if args.dry_run and c.action == "copied" else c.action
        print(f"{word:<10}  {c.run:<{width}}  {c.reason}")
    tally = {a: sum(c.action == a for c in done) for a in ACTIONS}
    counts = ", ".join(f"{n} {a}{'s' if a == 'conflict' and n != 1 else ''}" for a, n in tally.items())
    runs_md = Path(args.into) / RUNS_FILE
    if args.dry_run:
        print(f"collect: {len(done)} finished run{'s' if len(done) != 1 else ''} in {args.campaign_dir}: {counts} "
              f"(dry run: nothing written; {runs_md} would be regenerated)")
        return 0
    write_runs_table(args.into)
    print(f"collect: {len(done)} finished run{'s' if len(done) != 1 else ''} in {args.campaign_dir}: {counts}; "
          f"wrote {runs_md} ({len(table_runs(args.into))} runs)")
    return 0
