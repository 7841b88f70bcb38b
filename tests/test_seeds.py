"""The seed bands of :mod:`mergelab.training.seeds` cannot overlap: not with one another, not with the
training episodes, and not at the largest counts the committed data drew from them."""

from __future__ import annotations

import inspect
import itertools
import json
from pathlib import Path

import numpy as np

from mergelab.training import seeds as S
from mergelab.training.harness import episode_seed

DATA = Path(__file__).resolve().parents[1] / "data"


def band_of(first: int, count: int) -> str | None:
    """The band holding all of ``first .. first + count - 1``, or None."""
    return next((name for name, (lo, hi) in S.SEED_BANDS.items() if lo <= first and first + count <= hi), None)


def test_the_bands_are_disjoint():
    for (a, (lo_a, hi_a)), (b, (lo_b, hi_b)) in itertools.combinations(S.SEED_BANDS.items(), 2):
        assert lo_a < hi_a and lo_b < hi_b
        assert hi_a <= lo_b or hi_b <= lo_a, f"{a} [{lo_a}, {hi_a}) overlaps {b} [{lo_b}, {hi_b})"


def test_each_base_opens_its_own_band():
    bases = {name: getattr(S, name) for name in S.__all__ if name.endswith("_SEED_BASE")}
    firsts = [lo for lo, _ in S.SEED_BANDS.values()]
    assert sorted(bases.values()) == sorted(firsts) and len(set(firsts)) == len(firsts), bases


def test_training_seeds_lie_below_every_evaluation_during_training_and_outside_the_report_bands():
    assert S.EVAL_SEED_BASE >= S.SEED_BOUND
    assert all(hi <= S.SEED_BOUND for _, hi in S.REPORT_SEEDS)
    reserved = {name for name, band in S.SEED_BANDS.items() if band in S.REPORT_SEEDS}
    assert reserved == set(S.SEED_BANDS) - {"evaluation during training", "pass mark"}
    for seed, episode in itertools.product((0, 1, 7, 2**32 - 1), range(50)):
        s = episode_seed(seed, episode)
        assert 0 <= s < S.SEED_BOUND and not any(lo <= s < hi for lo, hi in S.REPORT_SEEDS)


def test_the_report_bands_reserve_what_the_committed_runs_were_trained_around():
    """Training runs avoided these seeds when they were made; a band moved here would change their scenes."""
    reserved = ((0, 10_000), (100_000, 110_000), (300_000, 310_000), (500_000, 510_000))
    probe = sorted({x for lo, hi in reserved + S.REPORT_SEEDS for x in (lo - 1, lo, hi - 1, hi)})
    for s in probe:
        assert any(lo <= s < hi for lo, hi in S.REPORT_SEEDS) == any(lo <= s < hi for lo, hi in reserved), s


def test_every_committed_use_fits_inside_one_band():
    """The largest counts used: every committed evaluation (``seed_base + i`` for its episodes), every
    frontier, and every run's evaluation during training lie inside one band each."""
    uses = []
    for path in sorted(DATA.rglob("*.json")):
        if not (path.name.startswith("eval_") or path.name.startswith("frontier")):
            continue
        rep = json.loads(path.read_text())
        if not isinstance(rep, dict) or "seed_base" not in rep:
            continue
        count = rep["episodes"] if "episodes" in rep else max(r["episodes"] for r in rep["rows"])
        uses.append((path, int(rep["seed_base"]), int(count)))
    for path in sorted(DATA.rglob("config.json")):
        cfg = json.loads(path.read_text())
        if cfg.get("eval_seeds"):
            assert cfg["eval_seeds"] == f"{S.EVAL_SEED_BASE} + i", path
            uses.append((path, S.EVAL_SEED_BASE, int(cfg["train"]["eval_episodes"])))
    assert len(uses) > 300
    outside = [(str(p.relative_to(DATA)), first, n) for p, first, n in uses if band_of(first, n) is None]
    assert outside == []
    largest = {}
    for _, first, n in uses:
        largest[band_of(first, n)] = max(largest.get(band_of(first, n), 0), n)
    assert largest["final evaluations"] >= 2000 and largest["confirmatory"] == 1000 and largest["frontier"] == 300


def test_the_campaign_and_studies_draw_from_their_bands():
    from mergestudy.experiments.campaign import PAPER
    from mergestudy.studies import dial_scenes

    most = max([PAPER.eval_episodes] + [g.eval_episodes or 0 for g in PAPER.groups])
    assert band_of(PAPER.seed_base, most) == "final evaluations"
    gap = inspect.signature(dial_scenes.gap_spread).parameters
    assert band_of(gap["seed_base"].default, gap["scenes"].default) == "gaps"
    frontier = inspect.signature(dial_scenes.cut_in_frontier).parameters
    assert band_of(frontier["seed_base"].default, frontier["episodes"].default) == "frontier"
    assert np.all(np.diff([lo for lo, _ in S.SEED_BANDS.values()]) > 0)  # listed in order
