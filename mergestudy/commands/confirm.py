"""``mergelab confirm DIR``: the preregistered test of the per-level risk dial, analysed as its
preregistration fixed it (see :mod:`mergestudy.studies.dial_confirmatory`)."""

from __future__ import annotations

import argparse

from mergelab.ui import arguments as C


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "confirm", help="the preregistered risk-dial test of DIR (paired by seed, Holm over two hypotheses)",
        description="Read DIR/risk10/seed<s>/eval_medium.json and DIR/risk90/seed<s>/eval_medium.json, pair the "
        "two levels by training seed, run the one-sided paired t tests of the preregistration (H1: time to merge "
        "shorter at risk 90 %%; H2: cost as trained higher), correct them with Holm at alpha 0.05, and write "
        "DIR/result.md, DIR/summary.md and DIR/result.json (atomically). Prints the Markdown.")
    p.add_argument("root", metavar="DIR", help="the confirmatory runs (data/dial-time/confirmatory)")
    p.add_argument("--readme", metavar="FILE", action="append",
                   help="a Markdown file whose generated blocks of confirmatory/result.md or confirmatory/summary.md "
                   "are replaced by the new report (every other byte kept); give it once per file")
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> None:
    """Every argument, before anything is read or written."""
    root = C.existing_dir("DIR", args.root)
    for level in ("risk10", "risk90"):
        C.existing_dir("DIR", root / level)
    for name in ("result.md", "summary.md", "result.json"):
        C.output_file("DIR", root / name)
    if args.readme is not None:
        from mergestudy.reports.markdown_blocks import check_files
        from mergestudy.studies.dial_confirmatory import RESULT_BLOCKS

        check_files(args.readme, RESULT_BLOCKS)


def run(args: argparse.Namespace) -> int:
    check(args)
    from mergestudy.studies.dial_confirmatory import RESULT_BLOCKS, write

    paths = write(args.root)
    print(paths["md"].read_text(), end="")
    if args.readme is not None:
        from mergestudy.reports.markdown_blocks import fill_files, report_body

        fill_files(args.readme, RESULT_BLOCKS, {RESULT_BLOCKS[0]: report_body(paths["md"].read_text(encoding="utf-8")),
                                                RESULT_BLOCKS[1]: paths["summary"].read_text(encoding="utf-8")})
    return 0
