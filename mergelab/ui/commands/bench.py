"""``mergelab bench TARGET``: benchmarks that print ratios against a baseline measured in the same run."""

from __future__ import annotations

import argparse
import functools
import importlib
import pkgutil

from mergelab import bench
from mergelab.ui import arguments as C

COUNTS = {"decisions": C.MAX_COUNT, "rounds": 1000, "updates": C.MAX_COUNT, "problems": C.MAX_COUNT,
          "episodes": C.MAX_EPISODES, "batch_size": 65_536, "threads": 256}
"""Upper bounds of the targets' count arguments (each at least 1), by argument name."""
MAX_LAYERS = 16


TARGET_SUFFIX = "_speed"
"""A module ``mergelab/bench/<target>_speed.py`` is the benchmark ``mergelab bench <target>``."""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="run a benchmark (ratios against a baseline measured in the same run)",
        description="Benchmarks. Each target measures its baseline in the same run and prints ratios.",
    )
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for info in sorted(pkgutil.iter_modules(bench.__path__), key=lambda m: m.name):
        if info.name.endswith(TARGET_SUFFIX):  # mergelab/bench/<target>_speed.py is `mergelab bench <target>`
            importlib.import_module(f"mergelab.bench.{info.name}").register(targets)
    for target in targets.choices.values():  # every target's arguments are checked before it runs
        target.set_defaults(func=_checked(target.get_default("func")))


def check(args: argparse.Namespace) -> None:
    """The arguments every target shares by name: counts, seeds, densities, layer widths."""
    for name, value in vars(args).items():
        flag = "--" + name.replace("_", "-")
        if value is None:
            continue
        if name in COUNTS:
            C.integer(flag, value, 1, COUNTS[name])
        elif name == "seed":
            C.seed(flag, value)
        elif name == "density":
            for d in value if isinstance(value, list) else [value]:
                C.density(flag, d)
        elif name == "hidden":
            widths = str(value).split(",")
            if not 1 <= len(widths) <= MAX_LAYERS or not all(w.strip().isdigit() and 1 <= int(w) <= 65_536
                                                             for w in widths):
                raise ValueError(f"{flag} {value!r}: expected 1..{MAX_LAYERS} comma-separated layer widths in "
                                 "1..65536, such as 256,256")


def _checked(func):
    @functools.wraps(func)
    def run(args: argparse.Namespace) -> int:
        check(args)
        return func(args)

    return run
