"""Golden runs: fixed-seed short trainings must give the same log and the same weights, bit for bit.

The reference, ``tests/golden/training.json``, is made by ``tests/golden/make.py``; a change that
alters training on purpose regenerates it and says why in its commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import make  # noqa: E402

GOLDEN = json.loads((Path(__file__).resolve().parent / "golden" / "training.json").read_text())


@pytest.mark.parametrize("case", sorted(make.CASES))
def test_training_is_bit_identical_to_the_golden_run(case, tmp_path):
    got = make.run_case(case, tmp_path / case)
    want = GOLDEN[case]
    for k, (row, ref) in enumerate(zip(got["log"], want["log"])):
        diff = {c: (row[c], ref[c]) for c in ref if row.get(c) != ref[c]}
        assert not diff, f"{case}: log row {k} differs from the golden run (got, golden): {diff}"
    assert len(got["log"]) == len(want["log"])
    assert got["policy_sha256"] == want["policy_sha256"], f"{case}: final weights differ from the golden run"


EVALUATIONS = ("data/results/sacd-lag-tm/seed0/eval_medium.json", "data/risk/risk-conditioned/eval_r90_high.json",
               "data/results/gap/eval_low.json")


@pytest.mark.parametrize("name", EVALUATIONS)
def test_committed_evaluations_reproduce_episode_by_episode(name):
    """The committed results stay valid: their first episodes replay exactly with today's code."""
    import evaluations

    old, new = evaluations.reevaluate(evaluations.ROOT / name, episodes=3)
    assert evaluations.differences(old, new) == []
