"""Golden runs: fixed-seed short trainings must give the same log and the same weights, bit for bit.

The reference, ``tests/golden/training.json``, is made by ``tests/golden/make.py``; a change that
alters training on purpose regenerates it and says why in its commit.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import make  # noqa: E402

GOLDEN = json.loads((Path(__file__).resolve().parent / "golden" / "training.json").read_text())
SAME_MACHINE = GOLDEN["machine"] == make.machine()
"""Bit for bit only on the kind of machine the golden runs were made on (tests/golden/make.py says why)."""
EPISODE_COLUMNS = ("env_steps", "episodes", "return", "cost", "success", "crash", "interventions", "eta",
                   "updates", "crashes_total")
"""Log columns that the episodes decide: equal on any machine, as long as no sampled action flips."""
RTOL = 1e-5
"""Tolerance of the loss statistics and weights on another machine (seen: differences of 4e-7)."""


def _same(a: str, b: str, exact: bool) -> bool:
    if exact or a == b:
        return a == b
    try:
        return math.isclose(float(a), float(b), rel_tol=RTOL, abs_tol=1e-9)
    except ValueError:
        return False


@pytest.mark.parametrize("case", sorted(make.CASES))
def test_training_is_bit_identical_to_the_golden_run(case, tmp_path):
    got = make.run_case(case, tmp_path / case)
    want = GOLDEN["cases"][case]
    for k, (row, ref) in enumerate(zip(got["log"], want["log"])):
        diff = {c: (row.get(c), ref[c]) for c in ref
                if row.get(c) is None or not _same(row[c], ref[c], SAME_MACHINE or c in EPISODE_COLUMNS)}
        assert not diff, f"{case}: log row {k} differs from the golden run (got, golden): {diff}"
    assert len(got["log"]) == len(want["log"])
    if SAME_MACHINE:
        assert got["policy_sha256"] == want["policy_sha256"], f"{case}: final weights differ from the golden run"
    else:
        bad = {k: (v, want["weights_sums"][k]) for k, v in got["weights_sums"].items()
               if not math.isclose(v, want["weights_sums"][k], rel_tol=RTOL, abs_tol=1e-6)}
        assert set(got["weights_sums"]) == set(want["weights_sums"]) and not bad, \
            f"{case}: final weights differ from the golden run beyond {RTOL} (got, golden): {bad}"


def test_a_log_differing_in_an_episode_column_fails_on_any_machine():
    assert not _same("17.5", "17.500001", exact=True)  # return, cost, ...: exact everywhere
    assert _same("0.46593876779", "0.46593876640", exact=False)  # a loss, on another machine
    assert not _same("0.4659", "0.4669", exact=False)


EVALUATIONS = ("data/results/sacd-lag-tm/seed0/eval_medium.json", "data/risk/risk-conditioned/eval_r90_high.json",
               "data/results/gap/eval_low.json")


@pytest.mark.parametrize("name", EVALUATIONS)
def test_committed_evaluations_reproduce_episode_by_episode(name):
    """The committed results stay valid: their first episodes replay exactly with today's code."""
    import evaluations

    old, new = evaluations.reevaluate(evaluations.ROOT / name, episodes=3)
    assert evaluations.differences(old, new) == []
