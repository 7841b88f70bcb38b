"""The seed bands: which scenes each use of the environment is reset with, and why no two uses share one.

An episode reset with seed ``s`` is one scene (the traffic's positions and speeds, the episode's rho),
the same scene every time. A policy measured on a scene it trained on would be measured on its
homework, and two studies that draw the same scenes are not independent, so every use of the
environment takes its seeds from its own band:

==============================  =======================  ========================================================
constant                        seeds                    used by
==============================  =======================  ========================================================
:data:`EXAMPLE_SEED_BASE`       0 + i, i < 10 000        lessons, tests, widgets, ``mergelab render --seed``
:data:`FINAL_EVAL_SEED_BASE`    100 000 + i, i < 5 000   evaluations after training: ``mergelab evaluate``'s
                                                         default, every table, claim and campaign evaluation
:data:`CONFIRMATORY_SEED_BASE`  105 000 + i, i < 5 000   a preregistered confirmatory experiment's fresh scenes
:data:`GAP_SEED_BASE`           300 000 + i, i < 10 000  the gaps the traffic offers (``gap_spread`` of
                                                         ``mergestudy.studies.dial_scenes``)
:data:`FRONTIER_SEED_BASE`      500 000 + i, i < 10 000  the scripted gap driver's frontier (``cut_in_frontier``)
training episodes               32-bit hashes            :func:`~mergelab.training.harness.episode_seed`: below
                                                         :data:`SEED_BOUND`, outside :data:`REPORT_SEEDS`
:data:`EVAL_SEED_BASE`          2**32 + i                evaluation during training (``eval_every``)
:data:`PASS_SEED_BASE`          2**33 + i                the pass mark's checks (``until_pass``), each its own
==============================  =======================  ========================================================

The bands are disjoint (``tests/test_seeds.py`` proves it with the largest counts the committed
data used: 2 000 final episodes per density, 1 000 confirmatory scenes, 300 frontier scenes). A band
is wider than any count drawn from it; a study that needs fresh scenes takes a new band here.
"""

from __future__ import annotations

EXAMPLE_SEED_BASE = 0
"""First seed of the lessons', tests' and examples' scenes (``mergelab render --seed`` defaults to it)."""
FINAL_EVAL_SEED_BASE = 100_000
"""First seed of the evaluations after training: episode ``i`` of ``mergelab evaluate`` is reset with
``FINAL_EVAL_SEED_BASE + i`` by default, the same scenes for every policy, table and claim."""
CONFIRMATORY_SEED_BASE = 105_000
"""First seed of the fresh scenes a preregistered confirmatory experiment is evaluated on
(``mergelab evaluate --seed-base 105000``), after the final evaluations' first 5 000."""
GAP_SEED_BASE = 300_000
"""First seed of the scenes whose gaps :func:`mergestudy.studies.dial_scenes.gap_spread` measures."""
FRONTIER_SEED_BASE = 500_000
"""First seed of the scenes :func:`mergestudy.studies.dial_scenes.cut_in_frontier` drives the gap driver on."""
SEED_BOUND = 2**32
"""Every run seed (``TrainConfig.seed``) and every training episode's seed is below this."""
EVAL_SEED_BASE = SEED_BOUND
"""First seed of evaluation during training: above every training seed and every report seed."""
PASS_SEED_BASE = 2 * SEED_BOUND
"""First seed of the pass mark's scenes (:mod:`mergelab.training.passmark`: check ``j`` of a run trained
``until_pass`` takes its own fresh scenes from here), above the evaluation during training."""

SEED_BANDS = {
    "examples": (EXAMPLE_SEED_BASE, EXAMPLE_SEED_BASE + 10_000),
    "final evaluations": (FINAL_EVAL_SEED_BASE, FINAL_EVAL_SEED_BASE + 5_000),
    "confirmatory": (CONFIRMATORY_SEED_BASE, CONFIRMATORY_SEED_BASE + 5_000),
    "gaps": (GAP_SEED_BASE, GAP_SEED_BASE + 10_000),
    "frontier": (FRONTIER_SEED_BASE, FRONTIER_SEED_BASE + 10_000),
    "evaluation during training": (EVAL_SEED_BASE, PASS_SEED_BASE),
    "pass mark": (PASS_SEED_BASE, PASS_SEED_BASE + SEED_BOUND),
}
"""Band name -> half-open ``[first, stop)`` of its seeds (the table above)."""
REPORT_SEEDS = tuple(band for name, band in SEED_BANDS.items() if band[1] <= SEED_BOUND)
"""Half-open bands ``[lo, hi)`` of the seeds reports use, which no training episode takes (every band
of :data:`SEED_BANDS` below :data:`SEED_BOUND`)."""

__all__ = ["CONFIRMATORY_SEED_BASE", "EVAL_SEED_BASE", "EXAMPLE_SEED_BASE", "FINAL_EVAL_SEED_BASE", "PASS_SEED_BASE",
           "FRONTIER_SEED_BASE", "GAP_SEED_BASE", "REPORT_SEEDS", "SEED_BANDS", "SEED_BOUND"]
