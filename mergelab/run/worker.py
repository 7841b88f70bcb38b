"""One run of a sweep in its own process: ``python -P -m mergelab.run.worker RUN_JSON``.

The sweep (:mod:`mergelab.run.sweep`) starts each (method, seed) here rather than
through the command line: ``RUN_JSON`` is ``{"config": {...}, "out": DIR, "resume": bool}``,
where ``config`` holds :class:`~mergelab.run.config.TrainConfig` fields already validated by
the sweep. ``-P`` keeps the working directory off ``sys.path``, so a module lying in the
directory a sweep is started from is never imported in its place.

``{"out": DIR, "evaluate": {...}}`` instead evaluates the trained policy in ``DIR`` (a run's
final evaluations, as a campaign asks for them, :mod:`mergelab.run.campaign`): ``evaluate``
holds ``densities``, ``episodes``, ``seed_base`` and ``risk`` (None, or the user's risk
preference a risk-conditioned policy is evaluated at), and each density's report is
written to ``DIR/eval_<density>.json``, the content of ``mergelab evaluate --json``. An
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

EVALUATION_KEYS = ("densities", "episodes", "seed_base", "risk")
"""The fields of a run's ``evaluation`` (see the module docstring)."""


def eval_file(out: str | os.PathLike, density: str) -> Path:
    """Where a run's final evaluation at ``density`` lies (where ``mergelab table`` reads it)."""
    return Path(out) / f"eval_{density}.json"


def missing_evaluations(out: str | os.PathLike, evaluation: dict) -> list[str]:
    """The densities of ``evaluation`` whose report in ``out`` is missing, older than ``policy.pt``, shorter
    than ``episodes``, of other seeds, or at another risk preference."""
    from mergelab.run.results import Run, cached_evaluation

    if not (Path(out) / "policy.pt").exists():
        return list(evaluation["densities"])
    run = Run("?", 0, Path(out), "")
    reports = {d: cached_evaluation(run, d, int(evaluation["episodes"]), int(evaluation["seed_base"]))
               for d in evaluation["densities"]}
    return [d for d, rep in reports.items() if rep is None or rep.get("risk") != evaluation.get("risk")]


def evaluate_command(out: str | os.PathLike, evaluation: dict, command: str = "", python: str | None = None
                     ) -> list[str]:
    """The command that evaluates the policy in ``out`` as ``evaluation`` says, in its own process."""
    doc = {"out": str(out), "evaluate": {k: evaluation.get(k) for k in EVALUATION_KEYS}, "command": command}
    return [python or sys.executable, "-P", "-m", "mergelab.run.worker", json.dumps(doc, sort_keys=True)]


def evaluate_run(out: str | os.PathLike, evaluation: dict) -> list[str]:
    """Evaluate ``out/policy.pt`` at every density of ``evaluation`` still missing; returns those evaluated."""
    import torch

    from mergelab.run.checkpoint import atomic_write_json
    from mergelab.run.evaluate import evaluate

    torch.set_num_threads(1)
    todo = missing_evaluations(out, evaluation)
    for d in todo:
        rep = evaluate(policy=Path(out) / "policy.pt", density=d, episodes=int(evaluation["episodes"]),
                       seed_base=int(evaluation["seed_base"]), risk=evaluation.get("risk"))
        atomic_write_json(eval_file(out, d), rep)
        print(f"eval_{d}.json: {rep['episodes']} episodes, {rep['wall_time_s']:.1f} s", flush=True)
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
        print(f"mergelab.run.worker: error: {err}", file=sys.stderr)
        return 2
    from mergelab.run.provenance import record_invocation

    signal.signal(signal.SIGTERM, lambda *_: os.kill(os.getpid(), signal.SIGINT))
    # the result files name the sweep command that started this run
    record_invocation(shlex.split(spec.get("command") or "mergelab sweep")[1:])
    if "evaluate" in spec:
        try:
            evaluate_run(spec["out"], spec["evaluate"])
        except KeyboardInterrupt:
            return 130
        except (ValueError, FileNotFoundError, KeyError, TypeError) as err:
            print(f"mergelab.run.worker: error: {err}", file=sys.stderr)
            return 2
        return 0
    from mergelab.run.train import TrainConfig, TrainingDiverged, TrainingInterrupted, resume, train

    cfg = dict(spec["config"])
    try:
        if spec["resume"]:
            result = resume(spec["out"], steps=cfg["steps"])
        else:
            result = train(TrainConfig(**cfg), spec["out"])
    except TrainingDiverged as err:
        print(f"mergelab.run.worker: {err}", file=sys.stderr)
        return 1
    except TrainingInterrupted as err:
        print(f"mergelab.run.worker: {err}", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError) as err:
        print(f"mergelab.run.worker: error: {err}", file=sys.stderr)
        return 2
    print(f"{result.env_steps} env steps, {result.episodes} episodes, {result.wall_time:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
