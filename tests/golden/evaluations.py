"""Re-run the committed evaluations in ``data/`` and compare them episode by episode.

``python tests/golden/evaluations.py [--episodes N] [FILE ...]`` re-evaluates each
``eval_*.json`` (default: all of them, every episode) with the settings it records
(policy or agent, density, seeds, shield, risk, greedy) and prints, per file, how
many episodes agree exactly in return, cost, success, collision, merge, steps and
time, and the largest metric difference. ``tests/test_golden.py`` runs it on a few
episodes of a few files.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ("return", "cost", "success", "crashed", "merged", "steps", "time")


def reevaluate(path: Path, episodes: int | None = None) -> tuple[list[dict], list[dict]]:
    """(committed rows, fresh rows) of the first ``episodes`` episodes of the evaluation in ``path``."""
    from mergelab.training.evaluation import evaluate

    doc = json.loads(path.read_text())
    n = doc["episodes"] if episodes is None else min(episodes, doc["episodes"])
    who = {"policy": str(ROOT / doc["policy"])} if "policy" in doc else {"agent": doc["agent"]}
    report = evaluate(**who, density=doc["density"], episodes=n, seed_base=doc["seed_base"],
                      stochastic=not doc["greedy"], shield=doc["shield"], risk=doc.get("risk"))
    return doc["per_episode"][:n], report["per_episode"]


def differences(old: list[dict], new: list[dict]) -> list[tuple[int, str, object, object]]:
    """(episode, field, committed, fresh) wherever the two disagree."""
    return [(i, f, a[f], b[f]) for i, (a, b) in enumerate(zip(old, new)) for f in FIELDS if a[f] != b[f]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--episodes", type=int)
    args = ap.parse_args(argv)
    files = args.files or sorted((ROOT / "data").glob("**/eval_*.json"))
    bad = 0
    for f in files:
        old, new = reevaluate(f, args.episodes)
        diff = differences(old, new)
        bad += bool(diff)
        print(f"{f.relative_to(ROOT)}: {len(old) - len({d[0] for d in diff})}/{len(old)} episodes identical"
              + (f"; first difference {diff[0]}" if diff else ""), flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
