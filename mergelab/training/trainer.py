"""Training every learning method of the comparison in the merge scenario (paper Algorithm 2).

The public entry points::

    from mergelab.training.trainer import TrainConfig, train, resume

    result = train(TrainConfig(algo="sacd-lag-tm", steps=60_000, risk=50), out="runs/tm")
    result = resume("runs/tm", steps=100_000)

**Your own losses.** ``train(config, out, losses=fn)`` trains a SACD method with ``fn(agent, batch)`` in
place of :func:`~mergelab.agents.sacd.sacd_losses` (the same keys, scalar loss tensors); ``config.json``
records which function trained the run (``"losses"``: ``"mergelab"`` or ``fn``'s qualified name, per
segment too). Only the learner calls it, in this process, so it works with either collection: the
actor of ``collect="async"`` only acts. ``on_check=fn`` (an ``until_pass`` run) is called with
``pass.json``'s content at every verdict of the pass mark, e.g. to redraw a plot in a notebook.

Every method (:data:`~mergelab.training.methods.METHODS`) runs in the one harness of
:mod:`mergelab.training.harness` (episodes, cost limits, logs, evaluation during
training, checkpoints, resuming, Ctrl-C), with the learner and the loop its registry
entry names: :class:`~mergelab.training.offpolicy.OffPolicyTrainer` for the SACD variants
and Dueling DQN, :class:`~mergelab.training.sb3_ppo.PPOTrainer` for PPO.

**Cost limit.** ``cost_limit=ETA`` fixes eta. ``risk=R`` (default 50, a neutral
user) makes eta the fuzzy module's ``cost_limit(rho, R)`` of each episode's own
density rho, so eta varies per episode; every stored transition carries the eta
of its episode and a constrained learner compares its cost estimate with the
etas of the transitions it samples. ``risk_conditioned=True`` trains one policy
for every user (:mod:`mergelab.agents.risk`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from typing import Callable

from mergelab.agents.sacd import check_losses, check_losses_fn
from mergelab.training import checkpoint as ckpt
from mergelab.training.config import TrainConfig, parse_overrides
from mergelab.training.harness import (EVAL_COLUMNS, LOG_COLUMNS, Harness, TrainingDiverged, TrainingInterrupted,
                                       TrainResult, episode_seed)
from mergelab.training.methods import METHODS, get_method, method_names
from mergelab.training.seeds import EVAL_SEED_BASE
from mergelab.training.run_files import CHECKPOINT_FILE, RUN_FILES


def trainer_class(method: str, collect: str = "sync") -> type[Harness]:
    """The trainer of a method and a collection mode (``collect="async"``: the two-core collection)."""
    if collect == "async":
        from mergelab.training.async_offpolicy import AsyncOffPolicyTrainer

        return AsyncOffPolicyTrainer
    return get_method(method).trainer_cls


def make_trainer(config: TrainConfig, out: str | os.PathLike | None = None) -> Harness:
    """The trainer of ``config.algo`` (a fresh run): the loop its method names, or the two-core loop."""
    return trainer_class(config.algo, config.collect)(config, out)


def resume_trainer(out: str | os.PathLike, **changes) -> Harness:
    """The trainer continuing the run in ``out`` (any method); see :meth:`Harness.resume`."""
    state = ckpt.load(Path(out) / CHECKPOINT_FILE, ckpt.CHECKPOINT_KIND)
    try:
        collect = json.loads(state["train_config"]).get("collect", "sync")
    except (KeyError, TypeError, ValueError, AttributeError):
        collect = "sync"  # Harness.resume names what is wrong with the configuration
    return trainer_class(state.get("method"), collect).resume(out, **changes)


def check_fresh_out(out: str | os.PathLike, force: bool = False) -> None:
    """Refuse to start a fresh run in a directory that already holds a run's files (unless ``force``).

    Raises
    ------
    ValueError
        If ``out`` is a file, or holds any of :data:`~mergelab.training.run_files.RUN_FILES` and ``force`` is False.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} is a file; expected a directory (new, or empty)")
    present = [name for name in RUN_FILES if (out / name).exists()]
    if present and not force:
        hint = f"resume it (--resume {out})" if CHECKPOINT_FILE in present else "choose another --out"
        raise ValueError(f"{out} already holds {', '.join(present)}; {hint}, or pass --force to overwrite")


def hook(trainer: Harness, losses: Callable | None = None,
         on_check: Callable[[dict], None] | None = None) -> Harness:
    """``trainer`` with a losses function for its learner and a callback for the pass mark's verdicts.

    Raises
    ------
    ValueError
        If ``losses`` is not a losses function for this learner (see :func:`~mergelab.agents.sacd.check_losses`),
        or ``on_check`` is given to a run without ``until_pass`` or is not callable.
    """
    if on_check is not None:
        if not callable(on_check):
            raise ValueError(f"on_check={on_check!r}; expected a function of pass.json's content, or None")
        if trainer.stopper is None:
            raise ValueError("on_check is called at the pass mark's verdicts; this run has until_pass=False")
        trainer.stopper.on_check = on_check
    if losses is not None:
        trainer.learner.losses = check_losses(losses, trainer.learner)
    return trainer


def train(config: TrainConfig, out: str | os.PathLike | None = None, quiet: bool = False,
          force: bool = False, losses: Callable | None = None,
          on_check: Callable[[dict], None] | None = None) -> TrainResult:
    """Train from scratch into ``out`` (None: write nothing), with a progress bar unless ``quiet``;
    ``losses`` and ``on_check`` as in :func:`hook` (and the module docstring).

    Raises
    ------
    ValueError
        If ``out`` already holds a run's files and ``force`` is False, or ``losses`` or ``on_check`` is
        not what :func:`hook` takes (before anything is written).
    TrainingDiverged
        On a non-finite loss.
    TrainingInterrupted
        On Ctrl-C (a checkpoint is written first).
    """
    check_losses_fn(losses)
    if out is not None:
        check_fresh_out(out, force)
    return hook(make_trainer(config, out), losses, on_check).run(quiet=quiet)


def resume(out: str | os.PathLike, steps: int | None = None, quiet: bool = False,
           checkpoint_every: int | None = None, losses: Callable | None = None,
           on_check: Callable[[dict], None] | None = None) -> TrainResult:
    """Continue the run in ``out`` from its last checkpoint up to ``steps`` (default: its configured steps);
    ``losses`` and ``on_check`` as in :func:`train` (a run resumed without ``losses`` goes on with the library's,
    and its new segment in ``config.json`` says so)."""
    check_losses_fn(losses)
    trainer = resume_trainer(out, steps=steps, checkpoint_every=checkpoint_every)
    return hook(trainer, losses, on_check).run(quiet=quiet)


__all__ = ["EVAL_COLUMNS", "EVAL_SEED_BASE", "LOG_COLUMNS", "METHODS", "TrainConfig", "TrainResult",
           "TrainingDiverged", "TrainingInterrupted", "check_fresh_out", "episode_seed", "get_method",
           "hook", "make_trainer", "method_names", "parse_overrides", "resume", "resume_trainer", "train", "trainer_class"]
