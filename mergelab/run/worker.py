"""One run of a sweep in its own process: ``python -P -m mergelab.run.worker RUN_JSON``.

The sweep (:mod:`mergelab.run.sweep`) starts each (method, seed) here rather than
through the command line: ``RUN_JSON`` is ``{"config": {...}, "out": DIR, "resume": bool}``,
where ``config`` holds :class:`~mergelab.run.config.TrainConfig` fields already validated by
the sweep. ``-P`` keeps the working directory off ``sys.path``, so a module lying in the
directory a sweep is started from is never imported in its place.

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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        spec = json.loads(argv[0]) if len(argv) == 1 else None
        if not isinstance(spec, dict) or not {"config", "out", "resume"} <= set(spec):
            raise ValueError("expected one argument, a JSON object with config, out and resume")
    except ValueError as err:
        print(f"mergelab.run.worker: error: {err}", file=sys.stderr)
        return 2
    from mergelab.run.provenance import record_invocation
    from mergelab.run.train import TrainConfig, TrainingDiverged, TrainingInterrupted, resume, train

    signal.signal(signal.SIGTERM, lambda *_: os.kill(os.getpid(), signal.SIGINT))
    cfg = dict(spec["config"])
    # the result files name the sweep command that started this run
    record_invocation(shlex.split(spec.get("command") or "mergelab sweep")[1:])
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
