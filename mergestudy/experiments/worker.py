"""One run of a sweep in its own process: ``python -P -m mergestudy.experiments.worker RUN_JSON``.

The sweep (:mod:`mergestudy.experiments.sweep`) starts each (method, seed) here rather than
through the command line: ``RUN_JSON`` is ``{"config": {...}, "out": DIR, "resume": bool}``,
where ``config`` holds :class:`~mergelab.training.config.TrainConfig` fields already validated by
the sweep. ``-P`` keeps the working directory off ``sys.path``, so a module lying in the
directory a sweep is started from is never imported in its place.

``{"out": DIR, "evaluate": {...}}`` instead evaluates the trained policy in ``DIR`` (a run's
final evaluations, as a campaign asks for them, :mod:`mergestudy.experiments.campaign`): ``evaluate``
holds ``densities``, ``episodes``, ``seed_base`` and ``risk`` (None, or the user's risk
preference a risk-conditioned policy is evaluated at), and each density's report is
written to ``DIR/eval_<density>.json``, the content of ``mergelab evaluate --json``;
``extra_risks`` (optional) lists further risk preferences, each evaluated at every density
into ``DIR/eval_r<risk>_<density>.json`` (the risk dial of a risk-conditioned policy). An
evaluation already there is kept when it matches (:func:`missing_evaluations`); a longer
one with the same seeds counts (its first episodes are the shorter one's scenes).

SIGINT and SIGTERM both end the run after the current step with a checkpoint (exit code
130), so a stopped sweep resumes where its runs stopped. Exit code 1: the run diverged;
2: the spec or the checkpoint was refused (the reason on stderr).
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import sys
from pathlib import Path

from mergelab.training.run_files import POLICY_FILE, eval_file_name

EVALUATION_KEYS = ("densities", "episodes", "seed_base", "risk", "extra_risks")
"""The fields of a run's ``evaluation`` (see the module docstring; ``extra_risks`` may be absent)."""


def evaluation_targets(evaluation: dict) -> list[tuple[str, str, float | None]]:
    """``(name, density, risk)`` of every report ``evaluation`` asks for: ``name`` is the density for the
    main risk and ``r<risk>_<density>`` for each of ``extra_risks`` (the file is ``eval_<name>.json``)."""
    main = [(d, d, evaluation.get("risk")) for d in evaluation["densities"]]
    extra = [(f"r{float(r):g}_{d}", d, float(r)) for r in evaluation.get("extra_risks") or ()
             for d in evaluation["densities"]]
    return main + extra


def eval_file(out: str | os.PathLike, density: str) -> Path:
    """Where a run's final evaluation at ``density`` lies (where ``mergelab table`` reads it)."""
    return Path(out) / eval_file_name(density)


def missing_evaluations(out: str | os.PathLike, evaluation: dict) -> list[str]:
    """The reports of ``evaluation`` (names of :func:`evaluation_targets`: the densities, then
    ``r<risk>_<density>``) whose file in ``out`` is missing, older than ``policy.pt``, shorter than
    ``episodes``, of other seeds, or at another risk preference."""
    from mergestudy.tables.results_table import Run, cached_evaluation

    targets = evaluation_targets(evaluation)
    if not (Path(out) / POLICY_FILE).exists():
        return [name for name, _, _ in targets]
    run = Run("?", 0, Path(out), "")
    missing = []
    for name, _, risk in targets:
        rep = cached_evaluation(run, name, int(evaluation["episodes"]), int(evaluation["seed_base"]))
        if rep is None or rep.get("risk") != risk:
            missing.append(name)
    return missing


def evaluate_command(out: str | os.PathLike, evaluation: dict, command: str = "", python: str | None = None
                     ) -> list[str]:
    """The command that evaluates the policy in ``out`` as ``evaluation`` says, in its own process."""
    doc = {"out": str(out), "evaluate": {k: evaluation.get(k) for k in EVALUATION_KEYS if k in evaluation},
           "command": command}
    return [python or sys.executable, "-P", "-m", "mergestudy.experiments.worker", json.dumps(doc, sort_keys=True)]


def evaluate_run(out: str | os.PathLike, evaluation: dict) -> list[str]:
    """Evaluate ``out/policy.pt`` at every density of ``evaluation`` still missing; returns those evaluated."""
    import torch

    from mergelab.training.checkpoint import atomic_write_json
    from mergelab.training.evaluation import evaluate

    torch.set_num_threads(1)
    todo = missing_evaluations(out, evaluation)
    for name, density, risk in evaluation_targets(evaluation):
        if name not in todo:
            continue
        rep = evaluate(policy=Path(out) / POLICY_FILE, density=density, episodes=int(evaluation["episodes"]),
                       seed_base=int(evaluation["seed_base"]), risk=risk)
        atomic_write_json(eval_file(out, name), rep)
        print(f"{eval_file_name(name)}: {rep['episodes']} episodes, {rep['wall_time_s']:.1f} s", flush=True)
    return todo


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        spec = json.loads(argv[0]) if len(argv) == 1 else None
        if not isinstance(spec, dict) or not ({"config", "out", "resume"} <= set(spec)
                                              or {"out", "evaluate"} <= set(spec)):
            raise ValueError("expected one argument, a JSON object with config, out and resume (or out and "
                             "evaluate)")
    except ValueError as err:
        print(f"mergestudy.experiments.worker: error: {err}", file=sys.stderr)
        return 2
    from mergelab.training.provenance import record_invocation

    signal.signal(signal.SIGTERM, lambda *_: os.kill(os.getpid(), signal.SIGINT))
    # the result files name the sweep command that started this run
    record_invocation(shlex.split(spec.get("command") or "mergelab sweep")[1:])
    if "evaluate" in spec:
        try:
            evaluate_run(spec["out"], spec["evaluate"])
        except KeyboardInterrupt:
            return 130
        except (ValueError, FileNotFoundError, KeyError, TypeError) as err:
            print(f"mergestudy.experiments.worker: error: {err}", file=sys.stderr)
            return 2
        return 0
    from mergelab.training.trainer import TrainConfig, TrainingDiverged, TrainingInterrupted, resume, train

    cfg = dict(spec["config"])
    try:
        if spec["resume"]:
            result = resume(spec["out"], steps=cfg["steps"], quiet=True)
        else:
            result = train(TrainConfig(**cfg), spec["out"], quiet=True)
    except TrainingDiverged as err:
        print(f"mergestudy.experiments.worker: {err}", file=sys.stderr)
        return 1
    except TrainingInterrupted as err:
        print(f"mergestudy.experiments.worker: {err}", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError) as err:
        print(f"mergestudy.experiments.worker: error: {err}", file=sys.stderr)
        return 2
    print(f"{result.env_steps} env steps, {result.episodes} episodes, {result.wall_time:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
