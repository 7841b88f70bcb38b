"""``mergelab bench TARGET``: benchmarks that print ratios against a baseline measured in the same run."""

from __future__ import annotations

import importlib
import pkgutil

from mergelab.run import bench


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="run a benchmark (ratios against a baseline measured in the same run)",
        description="Benchmarks. Each target measures its baseline in the same run and prints ratios.",
    )
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for info in sorted(pkgutil.iter_modules(bench.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"mergelab.run.bench.{info.name}").register(targets)
