"""The files of a run directory, by name: what ``mergelab train`` and ``mergelab evaluate`` write there,
and what the study reads back.

=======================  ===================================  ===================================================
file                     constant                             what it holds
=======================  ===================================  ===================================================
``config.json``          :data:`CONFIG_FILE`                  the run's options, commands, commit and wall times
``log.csv``              :data:`LOG_FILE`                     one row per epoch of training
``eval_log.csv``         :data:`EVAL_LOG_FILE`                one row per evaluation during training
``checkpoint.pt``        :data:`CHECKPOINT_FILE`              everything a resumed run needs
``policy.pt``            :data:`POLICY_FILE`                  the policy alone (what is evaluated and committed)
``pass.json``            :data:`PASS_FILE`                    the pass mark's checks (a run trained until it passes)
``pass_policy.pt``       :data:`PASS_POLICY_FILE`             the policy that passed
``eval_<name>.json``     :func:`eval_file_name`               a final evaluation (``mergelab evaluate --json``)
=======================  ===================================  ===================================================

A study's runs lie in ``<group>/seed<k>/`` directories (:func:`seed_dir_name`). Nothing is imported here.
"""

from __future__ import annotations

CONFIG_FILE = "config.json"
"""The run's configuration and provenance (commands, commit, date, wall times, cores)."""
LOG_FILE = "log.csv"
"""The training log, one row of :data:`mergelab.training.harness.LOG_COLUMNS` per epoch."""
EVAL_LOG_FILE = "eval_log.csv"
"""The log of evaluation during training, one row of :data:`mergelab.training.harness.EVAL_COLUMNS` each."""
CHECKPOINT_FILE = "checkpoint.pt"
"""Everything a run is resumed from (weights, optimisers, buffer, counters; tensors and plain data only)."""
POLICY_FILE = "policy.pt"
"""The trained policy alone: what ``mergelab evaluate --policy`` reads and ``data/`` commits."""
PASS_FILE = "pass.json"
"""The pass mark's checks and verdicts of a run trained ``until_pass`` (:mod:`mergelab.training.passmark`)."""
PASS_POLICY_FILE = "pass_policy.pt"
"""The policy that passed the pass mark (a ``policy.pt`` file, for ``mergelab evaluate``)."""
RUN_FILES = (CHECKPOINT_FILE, POLICY_FILE, LOG_FILE, EVAL_LOG_FILE, CONFIG_FILE, PASS_FILE, PASS_POLICY_FILE)
"""What a run directory holds; a fresh run refuses a directory with any of them (unless forced)."""
SEED_DIR_PREFIX = "seed"
"""A run of training seed ``k`` lies in ``<group>/seed<k>/``."""


def eval_file_name(name: str) -> str:
    """The file of a final evaluation: ``eval_<name>.json``, ``name`` a density or ``r<risk>_<density>``."""
    return f"eval_{name}.json"


def seed_dir_name(seed: int) -> str:
    """The directory of the run of training seed ``seed`` in its group (``seed3``)."""
    return f"{SEED_DIR_PREFIX}{seed}"


__all__ = ["CHECKPOINT_FILE", "CONFIG_FILE", "EVAL_LOG_FILE", "LOG_FILE", "PASS_FILE", "PASS_POLICY_FILE", "POLICY_FILE",
           "RUN_FILES",
           "SEED_DIR_PREFIX", "eval_file_name", "seed_dir_name"]
