"""Seed sweeps: every (method, seed) of a grid trained in its own process, locally or on Ray (paper §VI).

A sweep trains every (method, seed) of a grid as its own process with one
torch thread, in ``OUT/<method>/seed<k>/``:

* **Processes, not threads.** Each run is ``python -P -m mergestudy.experiments.worker RUN``
  (:mod:`mergestudy.experiments.worker`), which builds the run's
  :class:`~mergelab.training.config.TrainConfig` from the spec and calls
  :func:`mergelab.training.trainer.train` (or ``resume``), so a run that crashes,
  diverges or is killed takes nothing else with it, and each run is exactly the
  run ``mergelab train`` would make (same files, same determinism). ``-P`` keeps
  the working directory off the import path. Its stdout and stderr go to
  ``train.out`` and ``train.err`` beside its files. Every run's configuration is
  validated before the first process starts.
* **Concurrency.** The local backend keeps ``jobs`` processes running
  (default ``os.cpu_count()``: one torch thread per core) with the standard
  library only (:mod:`subprocess`, :mod:`concurrent.futures`). The Ray backend
  submits the same run function, :func:`execute_run`, as Ray tasks of one CPU
  each to a cluster (``address``) or to a local Ray instance, which listens on the
  loopback address only; every node must have mergelab installed and see ``OUT``
  at the same path (a shared file system).
* **Failures.** A run that exits non-zero is recorded with its exit code and the
  last lines of its stderr; the others continue. ``OUT/sweep.json`` holds every
  run's status and is rewritten atomically whenever a run ends.
* **Resuming.** A run is *finished* when ``policy.pt`` and the sweep's marker
  ``done.json`` (written after a clean exit, with the steps reached) exist and
  the marker's steps reach the requested ``steps``; finished runs are skipped. A
  run with a ``checkpoint.pt`` but no such marker (interrupted, or asked for more
  steps now) continues with ``mergelab train --resume``; anything else starts
  fresh. So an interrupted sweep is finished by running the same command again,
  and a sweep is extended to a larger budget by raising ``--steps``.

What a sweep leaves is read by :mod:`mergestudy.tables.results_table` (evaluations and the
paper's table layout) and :mod:`mergestudy.tables.curves` (training curves over seeds).
"""

from __future__ import annotations

import csv
import io
import json
import os
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable


from mergelab.core.checks import check_integer, is_integer
from mergelab.training.checkpoint import atomic_write_json, git_commit, read_json
from mergestudy.experiments.seed_lists import parse_list, parse_seeds  # noqa: F401  (also this module's API)
from mergelab.training.run_files import CHECKPOINT_FILE, CONFIG_FILE, LOG_FILE, POLICY_FILE, seed_dir_name

BACKENDS = ("local", "ray")
SWEEP_STATUS_FILE = "sweep.json"
"""The sweep's record of every run, in the sweep's output directory."""
MARKER = "done.json"
"""Written in a run directory after ``mergelab train`` exited cleanly there."""
STDERR_LINES = 20
"""Lines of a failed run's stderr kept in ``sweep.json``."""
OWN_FIELDS = ("algo", "seed", "steps", "density", "threads")
"""TrainConfig fields the sweep sets itself; ``train`` overrides may not name them."""
_RUNNING: set = set()
_RUNNING_LOCK = threading.Lock()


# ---------------------------------------------------------------- one run
@dataclass(frozen=True)
class RunSpec:
    """One (method, seed) of a sweep.

    Attributes
    ----------
    algo, seed, steps, density : the run's method, seed, budget and training density.
    out : str
        The run directory (absolute), ``<sweep out>/<algo>/seed<seed>``.
    train : dict
        Further :class:`~mergelab.training.config.TrainConfig` fields of a fresh run (e.g. ``{"agent":
        {"batch_size": 64}}``).
    command : str
        The sweep's command, recorded in the run's files.
    evaluation : dict, optional
        Final evaluations that are part of the run (``densities, episodes, seed_base, risk``; see
        :mod:`mergestudy.experiments.worker`): run after training, into ``eval_<density>.json`` beside the policy.
    key : str
        The run's name in the status file (default ``<algo>/seed<seed>``).
    """

    algo: str
    seed: int
    steps: int
    density: str
    out: str
    train: dict = field(default_factory=dict)
    command: str = ""
    evaluation: dict | None = None
    key: str = ""

    def config(self) -> dict:
        """The run's TrainConfig fields (plain data)."""
        return {**self.train, "algo": self.algo, "seed": self.seed, "steps": self.steps, "density": self.density,
                "threads": 1}

    @property
    def name(self) -> str:
        return self.key or f"{self.algo}/seed{self.seed}"


def run_state(run_dir: str | os.PathLike, steps: int) -> str:
    """``"finished"``, ``"resume"`` or ``"new"`` for a run directory asked to reach ``steps`` (module docstring)."""
    d = Path(run_dir)
    marker = read_json(d / MARKER)
    if (d / POLICY_FILE).exists() and marker is not None and int(marker.get("env_steps", -1)) >= steps:
        return "finished"
    return "resume" if (d / CHECKPOINT_FILE).exists() else "new"


def spec_state(spec: RunSpec) -> str:
    """:func:`run_state`, or ``"evaluate"`` for a finished training whose final evaluations are missing."""
    state = run_state(spec.out, spec.steps)
    if state == "finished" and spec.evaluation:
        from mergestudy.experiments.worker import missing_evaluations

        if missing_evaluations(spec.out, spec.evaluation):
            return "evaluate"
    return state


def train_command(spec: RunSpec, resume: bool, python: str | None = None) -> list[str]:
    """The command that trains ``spec`` in its own process (fresh, or resuming its directory: a resumed
    run keeps its stored configuration, only the budget may change)."""
    doc = {"config": spec.config(), "out": spec.out, "resume": bool(resume), "command": spec.command}
    return [python or sys.executable, "-P", "-m", "mergestudy.experiments.worker", json.dumps(doc, sort_keys=True)]


def execute_run(spec: dict) -> dict:
    """Train one run to completion in its own process; the function both backends call.

    Parameters
    ----------
    spec : dict
        A :class:`RunSpec` as a dict (plain data, so that it travels to a Ray worker).

    Returns
    -------
    dict
        The run's record: ``name, algo, seed, dir, status`` (``"finished"`` or ``"failed"``),
        ``action`` (``"skipped"``, ``"fresh"`` or ``"resumed"``), ``returncode``, ``stderr_tail``,
        ``wall_time_s``, ``host``, ``command``, ``ended``; with ``evaluation``, also ``evaluated``
        (densities evaluated now) and ``eval_wall_time_s``.
    """
    s = RunSpec(**spec)
    d = Path(s.out)
    record = {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": str(d), "returncode": None,
              "stderr_tail": "", "wall_time_s": 0.0, "host": socket.gethostname(), "command": None}
    state = run_state(d, s.steps)
    if state == "finished":
        record = {**record, "status": "finished", "action": "skipped", "ended": _now()}
        return _evaluated(s, record) if s.evaluation else record
    if state == "resume":
        problem = _mismatch(d, s)
        if problem:
            return {**record, "status": "failed", "action": "resumed", "stderr_tail": problem, "ended": _now()}
    d.mkdir(parents=True, exist_ok=True)
    (d / MARKER).unlink(missing_ok=True)  # a run asked to go further is unfinished until it exits cleanly
    cmd = train_command(s, resume=state == "resume")
    rc, tail, wall = _launch(cmd, d, "train")
    record.update(command=cmd, returncode=rc, stderr_tail=tail, wall_time_s=wall,
                  action="resumed" if state == "resume" else "fresh", ended=_now())
    if rc == 0 and not (d / POLICY_FILE).exists():
        rc, record["stderr_tail"] = None, tail + f"\nexit code 0 but no {d / 'policy.pt'} was written"
    if rc == 130:
        return {**record, "status": "interrupted"}
    if rc != 0:
        return {**record, "status": "failed"}
    atomic_write_json(d / MARKER, {"algo": s.algo, "seed": s.seed, "env_steps": last_env_steps(d) or s.steps,
                                   "steps": s.steps, "command": cmd, "wall_time_s": wall, "ended": record["ended"]})
    return _evaluated(s, {**record, "status": "finished"}) if s.evaluation else {**record, "status": "finished"}


def _launch(cmd: list[str], d: Path, stem: str) -> tuple[int | None, str, float]:
    """Run ``cmd`` with stdout / stderr in ``d/<stem>.out`` / ``.err``; ``(exit code, stderr tail, wall s)``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    with open(d / f"{stem}.out", "w", encoding="utf-8") as out, open(d / f"{stem}.err", "w+", encoding="utf-8") as err:
        # a session of its own: a Ctrl-C at the terminal reaches the sweep, which stops its runs in order
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)
        with _RUNNING_LOCK:
            _RUNNING.add(proc)
        try:
            rc = proc.wait()
        finally:
            with _RUNNING_LOCK:
                _RUNNING.discard(proc)
        err.seek(0)
        tail = "".join(err.read().splitlines(keepends=True)[-STDERR_LINES:])
    return rc, tail, time.perf_counter() - t0


def _evaluated(s: RunSpec, record: dict) -> dict:
    """``record`` after the run's missing final evaluations, in a process of their own (``evaluate.out/err``)."""
    from mergestudy.experiments.worker import evaluate_command, missing_evaluations

    todo = missing_evaluations(s.out, s.evaluation)
    record = {**record, "evaluated": todo, "eval_wall_time_s": 0.0}
    if not todo:
        return record
    # the worker makes only what is missing (worker.evaluate_run); ``todo`` names reports, not densities
    rc, tail, wall = _launch(evaluate_command(s.out, s.evaluation, s.command), Path(s.out), "evaluate")
    record.update(eval_wall_time_s=wall, ended=_now(), action=record["action"] if record["action"] != "skipped"
                  else "evaluated")
    if rc == 130:
        return {**record, "status": "interrupted"}
    if rc != 0 or missing_evaluations(s.out, s.evaluation):
        return {**record, "status": "failed", "returncode": rc,
                "stderr_tail": tail or f"the evaluations {todo} did not all reach {s.out}"}
    return record


def _mismatch(d: Path, s: RunSpec) -> str:
    """Why the checkpoint in ``d`` is not the run ``s`` asks for ('' if it is)."""
    cfg = read_json(d / CONFIG_FILE)
    if cfg is None:
        return f"{d / 'checkpoint.pt'} exists but {d / 'config.json'} is missing or unreadable"
    train = cfg.get("train", {})
    stored = (str(cfg.get("method", train.get("algo"))), int(train.get("seed", -1)), str(train.get("density")))
    wanted = (s.algo, s.seed, str(s.density))
    if stored != wanted:
        return (f"{d} holds the run (algo, seed, density) = {stored}, not {wanted}; move it away or choose "
                "another --out")
    return ""


def last_env_steps(d: Path) -> int | None:
    try:
        rows = list(csv.DictReader(io.StringIO((d / LOG_FILE).read_text())))
        return int(float(rows[-1]["env_steps"])) if rows else None
    except (OSError, KeyError, ValueError):
        return None


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


# ---------------------------------------------------------------- the sweep
@dataclass
class SweepConfig:
    """A grid of runs (the ``mergelab sweep`` options).

    Attributes
    ----------
    algos : list of str
        Methods (``mergelab train --algo`` names).
    seeds : list of int
        Seeds; every method runs with every seed.
    steps : int
        Environment steps per run (the paper: 500 000).
    out : path-like
        Sweep directory; run ``(m, k)`` lives in ``out/m/seed<k>``.
    density : str
        Training density (the paper trains at ``"medium"``).
    jobs : int, optional
        Runs at once; default ``os.cpu_count()`` (local) or as many as the Ray cluster schedules.
    backend : str
        ``"local"`` (standard library) or ``"ray"``.
    address : str, optional
        Ray cluster address (``ray://host:10001`` or ``host:6379``); default: the Ray instance this
        process already started, else a new local one.
    train : dict
        :class:`~mergelab.training.config.TrainConfig` fields for every fresh run (not those in
        :data:`OWN_FIELDS`), e.g. ``{"epoch_steps": 500, "agent": {"batch_size": 64}}``.
    method_train : dict, optional
        Further fields for one method only, merged over ``train`` (``agent`` and ``env`` key by key;
        methods take different agent options: e.g. ``{"ppo": {"agent": {"n_steps": 256}}}``).
    command : str
        The command that started the sweep (recorded in every run's files).
    """

    algos: list[str]
    seeds: list[int]
    steps: int
    out: str | os.PathLike
    density: str = "medium"
    jobs: int | None = None
    backend: str = "local"
    address: str | None = None
    train: dict = field(default_factory=dict)
    method_train: dict[str, dict] = field(default_factory=dict)
    command: str = ""

    def __post_init__(self) -> None:
        self.algos = parse_list(self.algos) if isinstance(self.algos, str) else list(self.algos)
        self.seeds = parse_seeds(self.seeds) if isinstance(self.seeds, str) else list(self.seeds)
        if not self.algos or len(set(self.algos)) != len(self.algos):
            raise ValueError(f"algos={self.algos!r}; expected a non-empty list without repeats")
        if not self.seeds or any(not is_integer(k) or k < 0 for k in self.seeds) \
                or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds={self.seeds!r}; expected distinct integers >= 0")
        self.seeds = [int(k) for k in self.seeds]
        for name in ("steps",) + (("jobs",) if self.jobs is not None else ()):
            check_integer(name, getattr(self, name), 1)
        if self.backend not in BACKENDS:
            raise ValueError(f"backend={self.backend!r}; expected one of {list(BACKENDS)}")
        if self.address is not None and self.backend != "ray":
            raise ValueError(f"address={self.address!r} is for the Ray backend; give backend='ray' too")
        self.train = dict(self.train)
        self.method_train = {str(k): dict(v) for k, v in dict(self.method_train or {}).items()}
        stray = sorted(set(self.method_train) - set(self.algos))
        if stray:
            raise ValueError(f"method_train names {stray}, which are not among algos={self.algos}")
        for fields_ in [self.train, *self.method_train.values()]:
            own = sorted(set(fields_) & set(OWN_FIELDS))
            if own:
                raise ValueError(f"train options {own} are set by the sweep itself ({', '.join(OWN_FIELDS)})")
        if not str(self.out).strip():
            raise ValueError(f"out={str(self.out)!r}; expected a sweep directory")
        self.out = Path(self.out).resolve()
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"out={str(self.out)!r} is a file; expected a sweep directory")
        from mergelab.sim.density import parse_density

        self.density = str(parse_density(self.density))

    def fields_for(self, algo: str) -> dict:
        """The TrainConfig fields of a fresh run of ``algo``: the common ones, then the method's own."""
        own = self.method_train.get(algo, {})
        merged = {**self.train, **own}
        for key in ("agent", "env"):
            if key in self.train or key in own:
                merged[key] = {**self.train.get(key, {}), **own.get(key, {})}
        return merged

    def runs(self) -> list[RunSpec]:
        """Every (method, seed), method-major."""
        return [RunSpec(a, k, int(self.steps), self.density, str(self.out / a / seed_dir_name(k)), self.fields_for(a),
                        self.command)
                for a in self.algos for k in self.seeds]

    def validate(self) -> None:
        """Build every run's TrainConfig once (no file is written), so a bad option stops the sweep before
        the first process starts.

        Raises
        ------
        ValueError
            Naming the run and what is wrong with its configuration.
        """
        from mergelab.training.config import TrainConfig

        for s in self.runs():
            try:
                TrainConfig(**s.config())
            except (ValueError, TypeError) as err:
                raise ValueError(f"run {s.name}: {err}") from None


@dataclass
class SweepResult:
    """What :func:`run_sweep` returns: the records by run name and where ``sweep.json`` is."""

    records: dict[str, dict]
    path: Path

    @property
    def failed(self) -> list[str]:
        return [n for n, r in self.records.items() if r["status"] == "failed"]

    @property
    def finished(self) -> list[str]:
        return [n for n, r in self.records.items() if r["status"] == "finished"]


def run_sweep(config: SweepConfig, progress: bool = True) -> SweepResult:
    """Run (or resume) the sweep ``config``; returns when every run has finished or failed.

    Parameters
    ----------
    config : SweepConfig
    progress : bool
        A progress bar over runs on stderr.

    Raises
    ------
    ValueError
        For an unknown method, a run whose configuration is refused, or the Ray backend without Ray.
    """
    from mergelab.training.methods import METHODS

    bad = [a for a in config.algos if a not in METHODS]
    if bad:
        raise ValueError(f"unknown method(s) {bad}; expected names from {list(METHODS)}")
    config.validate()
    config.out.mkdir(parents=True, exist_ok=True)
    doc = {"config": {**asdict(config), "out": str(config.out)}}
    return run_specs(config.runs(), config.out / SWEEP_STATUS_FILE, doc, config.backend, config.jobs, config.address,
                     progress)


def run_specs(specs: list[RunSpec], status_path: Path, doc: dict, backend: str = "local", jobs: int | None = None,
              address: str | None = None, progress: bool = True, held: dict[str, dict] | None = None,
              extra: Callable[[dict], dict] | None = None) -> SweepResult:
    """Run (or resume) ``specs`` in their order on ``backend``, recording them in ``status_path``.

    The engine of :func:`run_sweep` and of campaigns (:mod:`mergestudy.experiments.campaign`), whose runs lie in
    several directories. ``doc`` is what the status file says about the runs as a whole; ``held`` are
    records of runs that are listed but not launched (their ``status`` says why); ``extra(records)``
    adds fields to the status file whenever it is written.
    """
    records, todo = _plan(specs, (read_json(status_path) or {}).get("runs", {}))
    records.update(held or {})
    lock = threading.Lock()
    doc = {**doc, "started": _now(), "commit": git_commit(), "cores": os.cpu_count(), "backend": backend}

    def save() -> None:
        counts = {st: sum(r["status"] == st for r in records.values()) for st in ("finished", "failed", "pending",
                                                                                    "running")}
        atomic_write_json(status_path, {**doc, "updated": _now(), "summary": counts, **(extra(records) if extra else {}),
                                        "runs": records})

    from tqdm.auto import tqdm

    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), unit="run", desc="sweep", dynamic_ncols=True,
               disable=not progress)

    def started(s: RunSpec) -> None:
        with lock:
            records[s.name].update(status="running", launches=records[s.name]["launches"] + 1)
            save()

    def done(rec: dict) -> None:
        with lock:
            launches = records[rec["name"]]["launches"]
            records[rec["name"]] = {**rec, "launches": launches}
            save()
            bar.update(1)
            bar.set_postfix(failed=sum(r["status"] == "failed" for r in records.values()), refresh=False)
            if rec["status"] == "failed":
                bar.write(f"sweep: {rec['name']} failed (exit code {rec['returncode']}); see {rec['dir']}/train.err"
                          + (f"\n{_indent(rec['stderr_tail'])}" if rec["stderr_tail"] else ""))

    save()
    try:
        if todo:
            (_run_local if backend == "local" else _run_ray)(todo, jobs, address, started, done)
    except KeyboardInterrupt:
        with lock:
            for r in records.values():
                if r["status"] in ("running", "pending"):
                    r["status"] = "interrupted"
            save()
        raise
    finally:
        bar.close()
    return SweepResult(records, status_path)


def _plan(specs: list[RunSpec], previous: dict) -> tuple[dict[str, dict], list[RunSpec]]:
    """Every run's record (finished ones keep what the last sweep recorded) and the runs still to do."""
    records: dict[str, dict] = {}
    todo = []
    for s in specs:
        old = previous.get(s.name, {})
        records[s.name] = {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": s.out, "status": "pending",
                           "launches": int(old.get("launches", 0))}
        if spec_state(s) == "finished":
            records[s.name].update({k: v for k, v in old.items() if k not in ("status", "action", "launches")})
            records[s.name].update(status="finished", action="skipped")
        else:
            todo.append(s)
    return records, todo


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.rstrip().splitlines())


def _run_local(todo: list[RunSpec], jobs: int | None, address: None, started: Callable, done: Callable) -> None:
    """``jobs`` runs at once in threads, each waiting on its own process."""
    jobs = jobs or os.cpu_count() or 1

    def one(s: RunSpec) -> dict:
        started(s)
        try:
            return execute_run(asdict(s))
        except Exception as err:  # the run function itself broke (disk full, ...): record, go on
            return _failed_record(s, err)

    pool = ThreadPoolExecutor(max_workers=jobs, thread_name_prefix="sweep")
    try:
        pending = {pool.submit(one, s) for s in todo}
        while pending:
            finished, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
            for f in finished:
                done(f.result())
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        with _RUNNING_LOCK:
            procs = list(_RUNNING)
        for p in procs:  # SIGTERM: each run writes a checkpoint at its current step; the next sweep resumes them
            p.terminate()
        for p in procs:
            p.wait()
        raise
    pool.shutdown(wait=True)


def _run_ray(todo: list[RunSpec], jobs: int | None, address: str | None, started: Callable, done: Callable) -> None:
    """The same run function as Ray tasks of one CPU each (:mod:`mergestudy.experiments.ray_backend`)."""
    from mergestudy.experiments.ray_backend import run_ray

    run_ray(todo, address, jobs, started, done, execute_run, _failed_record)


def _failed_record(s: RunSpec, err: Exception) -> dict:
    """The record of a run whose run function itself broke (disk full, a dead Ray worker, ...)."""
    return {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": s.out, "status": "failed", "action": "fresh",
            "returncode": None, "stderr_tail": f"{type(err).__name__}: {err}"[-2000:], "ended": _now()}


__all__ = ["BACKENDS", "MARKER", "RunSpec", "SWEEP_STATUS_FILE", "SweepConfig", "SweepResult", "execute_run",
           "parse_list", "parse_seeds", "run_specs", "run_state", "run_sweep", "spec_state", "train_command"]
