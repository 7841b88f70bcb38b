"""Seed sweeps, their evaluation and the paper's table layout (paper §VI; SPEC §6–8).

A sweep trains every (method, seed) of a grid as its own process with one
torch thread, in ``OUT/<method>/seed<k>/``:

* **Processes, not threads.** Each run is ``python -P -m mergelab.run.worker SPEC``
  (:mod:`mergelab.run.worker`), which builds the run's
  :class:`~mergelab.run.config.TrainConfig` from the spec and calls
  :func:`mergelab.run.train.train` (or ``resume``), so a run that crashes,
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

:func:`evaluate_runs` then evaluates every run's ``policy.pt`` at each density
(``mergelab.run.evaluate``, cached as ``eval_<density>.json`` in the run directory),
:func:`results_table` averages the paper's four metrics over seeds and sets the
paper's numbers (:mod:`mergelab.run.paper_results`) beside them, and
:func:`training_curves` averages the training logs over seeds with a Student-t
95 % interval of the mean.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from mergelab.run import paper_results as paper
from mergelab.run.checkpoint import atomic_write_json, atomic_write_text, git_commit

BACKENDS = ("local", "ray")
STATUS_FILE = "sweep.json"
"""The sweep's record of every run, in the sweep's output directory."""
MARKER = "done.json"
"""Written in a run directory after ``mergelab train`` exited cleanly there."""
STDERR_LINES = 20
"""Lines of a failed run's stderr kept in ``sweep.json``."""
OWN_FIELDS = ("algo", "seed", "steps", "density", "threads")
"""TrainConfig fields the sweep sets itself; ``train`` overrides may not name them."""
METHOD_ORDER = ("dueling-dqn", "sacd", "ppo", "sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple",
                "lattice")
"""Row order of tables and legends (the paper's); other methods follow alphabetically."""
CURVE_COLUMNS = ("return", "cost", "crash")
"""``log.csv`` columns of the paper's training-curve figure: average reward, average cost, crash ratio."""

_RUNNING: set = set()
_RUNNING_LOCK = threading.Lock()


# ---------------------------------------------------------------- parsing
def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,2,7"`` and mixtures such as ``"0-2,9"`` too.

    Raises
    ------
    ValueError
        If ``text`` is empty, a part is not ``k`` or ``a-b`` with ``0 <= a <= b``, or a seed repeats.
    """
    seeds: list[int] = []
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise ValueError(f"seeds={text!r}; expected integers >= 0 and ranges a-b with a <= b, "
                             "separated by commas (e.g. 0-4 or 0,2,7)")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        seeds += range(lo, hi + 1)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds={text!r} repeats a seed")
    return seeds


def parse_list(text: str, name: str = "algos") -> list[str]:
    """``"sacd,sacd-lag-tm"`` -> ``["sacd", "sacd-lag-tm"]``.

    Raises
    ------
    ValueError
        If the list is empty or repeats an entry.
    """
    items = [s.strip() for s in str(text).split(",") if s.strip()]
    if not items:
        raise ValueError(f"{name}={text!r}; expected a comma-separated list")
    if len(set(items)) != len(items):
        raise ValueError(f"{name}={text!r} repeats an entry")
    return items


def method_sort_key(method: str) -> tuple:
    """Sort methods as the paper's tables do (:data:`METHOD_ORDER`), unknown ones after, alphabetically."""
    return (METHOD_ORDER.index(method), "") if method in METHOD_ORDER else (len(METHOD_ORDER), method)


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
        Further :class:`~mergelab.run.config.TrainConfig` fields of a fresh run (e.g. ``{"agent":
        {"batch_size": 64}}``).
    command : str
        The sweep's command, recorded in the run's files.
    """

    algo: str
    seed: int
    steps: int
    density: str
    out: str
    train: dict = field(default_factory=dict)
    command: str = ""

    def config(self) -> dict:
        """The run's TrainConfig fields (plain data)."""
        return {**self.train, "algo": self.algo, "seed": self.seed, "steps": self.steps, "density": self.density,
                "threads": 1}

    @property
    def name(self) -> str:
        return f"{self.algo}/seed{self.seed}"


def run_state(run_dir: str | os.PathLike, steps: int) -> str:
    """``"finished"``, ``"resume"`` or ``"new"`` for a run directory asked to reach ``steps`` (module docstring)."""
    d = Path(run_dir)
    marker = _read_json(d / MARKER)
    if (d / "policy.pt").exists() and marker is not None and int(marker.get("env_steps", -1)) >= steps:
        return "finished"
    return "resume" if (d / "checkpoint.pt").exists() else "new"


def train_command(spec: RunSpec, resume: bool, python: str | None = None) -> list[str]:
    """The command that trains ``spec`` in its own process (fresh, or resuming its directory: a resumed
    run keeps its stored configuration, only the budget may change)."""
    doc = {"config": spec.config(), "out": spec.out, "resume": bool(resume), "command": spec.command}
    return [python or sys.executable, "-P", "-m", "mergelab.run.worker", json.dumps(doc, sort_keys=True)]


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
        ``wall_time_s``, ``host``, ``command``, ``ended``.
    """
    s = RunSpec(**spec)
    d = Path(s.out)
    record = {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": str(d), "returncode": None,
              "stderr_tail": "", "wall_time_s": 0.0, "host": socket.gethostname(), "command": None}
    state = run_state(d, s.steps)
    if state == "finished":
        return {**record, "status": "finished", "action": "skipped", "ended": _now()}
    if state == "resume":
        problem = _mismatch(d, s)
        if problem:
            return {**record, "status": "failed", "action": "resumed", "stderr_tail": problem, "ended": _now()}
    d.mkdir(parents=True, exist_ok=True)
    (d / MARKER).unlink(missing_ok=True)  # a run asked to go further is unfinished until it exits cleanly
    cmd = train_command(s, resume=state == "resume")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    with open(d / "train.out", "w", encoding="utf-8") as out, open(d / "train.err", "w+", encoding="utf-8") as err:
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
    wall = time.perf_counter() - t0
    record.update(command=cmd, returncode=rc, stderr_tail=tail, wall_time_s=wall,
                  action="resumed" if state == "resume" else "fresh", ended=_now())
    if rc == 0 and not (d / "policy.pt").exists():
        rc, record["stderr_tail"] = None, tail + f"\nexit code 0 but no {d / 'policy.pt'} was written"
    if rc == 130:
        return {**record, "status": "interrupted"}
    if rc != 0:
        return {**record, "status": "failed"}
    atomic_write_json(d / MARKER, {"algo": s.algo, "seed": s.seed, "env_steps": _last_env_steps(d) or s.steps,
                                   "steps": s.steps, "command": cmd, "wall_time_s": wall, "ended": record["ended"]})
    return {**record, "status": "finished"}


def _mismatch(d: Path, s: RunSpec) -> str:
    """Why the checkpoint in ``d`` is not the run ``s`` asks for ('' if it is)."""
    cfg = _read_json(d / "config.json")
    if cfg is None:
        return f"{d / 'checkpoint.pt'} exists but {d / 'config.json'} is missing or unreadable"
    train = cfg.get("train", {})
    stored = (str(cfg.get("method", train.get("algo"))), int(train.get("seed", -1)), str(train.get("density")))
    wanted = (s.algo, s.seed, str(s.density))
    if stored != wanted:
        return (f"{d} holds the run (algo, seed, density) = {stored}, not {wanted}; move it away or choose "
                "another --out")
    return ""


def _last_env_steps(d: Path) -> int | None:
    try:
        rows = list(csv.DictReader(io.StringIO((d / "log.csv").read_text())))
        return int(float(rows[-1]["env_steps"])) if rows else None
    except (OSError, KeyError, ValueError):
        return None


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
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
        :class:`~mergelab.run.config.TrainConfig` fields for every fresh run (not those in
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
        if not self.seeds or any(isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0
                                 for k in self.seeds) or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds={self.seeds!r}; expected distinct integers >= 0")
        self.seeds = [int(k) for k in self.seeds]
        for name in ("steps",) + (("jobs",) if self.jobs is not None else ()):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}={v!r}; expected an integer >= 1")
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
        self.out = Path(self.out).resolve()
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"out={str(self.out)!r} is a file; expected a sweep directory")
        from mergelab.sim.factory import parse_density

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
        return [RunSpec(a, k, int(self.steps), self.density, str(self.out / a / f"seed{k}"), self.fields_for(a),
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
        from mergelab.run.config import TrainConfig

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
    from mergelab.run.methods import METHODS

    bad = [a for a in config.algos if a not in METHODS]
    if bad:
        raise ValueError(f"unknown method(s) {bad}; expected names from {list(METHODS)}")
    config.validate()
    config.out.mkdir(parents=True, exist_ok=True)
    status_path = config.out / STATUS_FILE
    previous = (_read_json(status_path) or {}).get("runs", {})
    specs = config.runs()
    records: dict[str, dict] = {}
    for s in specs:
        old = previous.get(s.name, {})
        records[s.name] = {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": s.out, "status": "pending",
                           "launches": int(old.get("launches", 0))}
    todo = []
    for s in specs:
        if run_state(s.out, s.steps) == "finished":
            old = previous.get(s.name, {})
            records[s.name].update({k: v for k, v in old.items() if k not in ("status", "action", "launches")})
            records[s.name].update(status="finished", action="skipped")
        else:
            todo.append(s)
    lock = threading.Lock()
    doc = {"config": {**asdict(config), "out": str(config.out)}, "started": _now(), "commit": git_commit(),
           "cores": os.cpu_count(), "backend": config.backend}

    def save() -> None:
        counts = {st: sum(r["status"] == st for r in records.values()) for st in ("finished", "failed", "pending",
                                                                                    "running")}
        atomic_write_json(status_path, {**doc, "updated": _now(), "summary": counts, "runs": records})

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
            backend = _run_local if config.backend == "local" else _run_ray
            backend(todo, config, started, done)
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


def _indent(text: str) -> str:
    return "\n".join("    " + line for line in text.rstrip().splitlines())


def _run_local(todo: list[RunSpec], config: SweepConfig, started: Callable, done: Callable) -> None:
    """``jobs`` runs at once in threads, each waiting on its own process."""
    jobs = config.jobs or os.cpu_count() or 1

    def one(s: RunSpec) -> dict:
        started(s)
        try:
            return execute_run(asdict(s))
        except Exception as err:  # the run function itself broke (disk full, ...): record, go on
            return {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": s.out, "status": "failed",
                    "action": "fresh", "returncode": None, "stderr_tail": f"{type(err).__name__}: {err}",
                    "ended": _now()}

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


def _run_ray(todo: list[RunSpec], config: SweepConfig, started: Callable, done: Callable) -> None:
    """The same run function as Ray tasks of one CPU each; at most ``jobs`` in flight if given."""
    try:
        import ray
    except ImportError:
        raise ValueError("backend='ray' needs Ray, which is not installed: pip install 'mergelab[ray]' "
                         "(or pip install 'ray>=2.9'); the local backend needs nothing extra") from None
    started_here = not ray.is_initialized()
    if started_here:
        local = {"_node_ip_address": "127.0.0.1"} if config.address is None else {}  # a local instance: loopback only
        ray.init(address=config.address, include_dashboard=False, log_to_driver=False, **local)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(execute_run)
        limit = config.jobs or len(todo)
        queue, flight = list(todo), {}
        while queue or flight:
            while queue and len(flight) < limit:
                s = queue.pop(0)
                started(s)
                flight[remote.remote(asdict(s))] = s
            ready, _ = ray.wait(list(flight), num_returns=1, timeout=1.0)
            for ref in ready:
                s = flight.pop(ref)
                try:
                    rec = ray.get(ref)
                except Exception as err:  # the task or its worker died
                    rec = {"name": s.name, "algo": s.algo, "seed": s.seed, "dir": s.out, "status": "failed",
                           "action": "fresh", "returncode": None, "stderr_tail": f"{type(err).__name__}: {err}"[-2000:],
                           "ended": _now()}
                done(rec)
    except KeyboardInterrupt:
        for ref in list(flight):
            ray.cancel(ref, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()


# ---------------------------------------------------------------- runs on disk
@dataclass(frozen=True)
class Run:
    """A trained run (``policy.pt`` in ``path``), or a hand-written agent (``seed`` None) evaluated into ``path``."""

    method: str
    seed: int | None
    path: Path
    label: str

    @property
    def agent(self) -> bool:
        return self.seed is None


def discover_runs(out: str | os.PathLike) -> list[Run]:
    """Every ``<method>/seed<k>/policy.pt`` under the sweep directory ``out``, in table order, and every
    hand-written agent evaluated into ``<agent>/eval_<density>.json`` (``seed`` None).

    Raises
    ------
    FileNotFoundError
        If ``out`` is not a directory.
    """
    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(f"sweep directory {out} does not exist")
    runs = []
    for mdir in out.iterdir():
        if not mdir.is_dir():
            continue
        if any(_read_json(f) is not None and "agent" in _read_json(f) for f in mdir.glob("eval_*.json")):
            runs.append(Run(mdir.name, None, mdir, mdir.name))  # a hand-written agent evaluated by `table --agents`
        for sdir in mdir.iterdir():
            m = re.fullmatch(r"seed(\d+)", sdir.name)
            if m and (sdir / "policy.pt").exists():
                cfg = _read_json(sdir / "config.json") or {}
                runs.append(Run(mdir.name, int(m.group(1)), sdir, str(cfg.get("label") or mdir.name)))
    return sorted(runs, key=lambda r: (method_sort_key(r.method), r.seed))


def eval_path(run: Run, density: str) -> Path:
    """Where the evaluation of ``run`` at ``density`` is cached."""
    return run.path / f"eval_{density}.json"


def cached_evaluation(run: Run, density: str, episodes: int, seed_base: int) -> dict | None:
    """The cached evaluation report if it matches (seed base, at least ``episodes`` episodes) and is newer
    than ``policy.pt``; a longer one is cut to its first ``episodes`` episodes (the same scenes, seeds
    ``seed_base + i``, as a shorter evaluation would run), its metrics recomputed."""
    from mergelab.run.evaluate import metrics

    path = eval_path(run, density)
    rep = _read_json(path)
    if not isinstance(rep, dict) or rep.get("seed_base") != seed_base or not isinstance(rep.get("episodes"), int):
        return None
    if rep["episodes"] < episodes or rep["episodes"] != len(rep.get("per_episode") or ()):
        return None
    if not run.agent and path.stat().st_mtime < (run.path / "policy.pt").stat().st_mtime:
        return None
    if rep["episodes"] > episodes:
        rows = rep["per_episode"][:episodes]
        if [isinstance(r, dict) and r.get("seed") for r in rows] != list(range(seed_base, seed_base + episodes)):
            return None
        try:
            summary = metrics(rows)
        except (KeyError, TypeError, ValueError):  # rows of another layout
            return None
        rep = {**rep, "episodes": episodes, "per_episode": rows, "metrics": summary,
               "first_episodes_of": {"path": str(path), "episodes": len(rep["per_episode"])}}
    return rep


def _evaluate_task(task: tuple) -> tuple:
    """Evaluate one (run, density) in this process and cache the report (a process-pool task)."""
    import torch

    from mergelab.run.evaluate import evaluate

    run, density, episodes, seed_base = task
    torch.set_num_threads(1)
    if run.agent:
        rep = evaluate(agent=run.method, density=density, episodes=episodes, seed_base=seed_base)
    else:
        rep = evaluate(policy=run.path / "policy.pt", density=density, episodes=episodes, seed_base=seed_base)
    run.path.mkdir(parents=True, exist_ok=True)
    atomic_write_json(eval_path(run, density), rep)
    return run, density, rep


def evaluate_runs(runs: list[Run], densities: Iterable[str] = paper.DENSITIES, episodes: int = 400,
                  seed_base: int | None = None, jobs: int | None = None, progress: bool = True,
                  reuse: bool = True) -> dict[tuple[str, int | None, str], dict]:
    """Evaluate every run at every density (SPEC §7), reusing cached reports.

    Parameters
    ----------
    runs : from :func:`discover_runs` (plus hand-written agents as ``Run(name, None, dir, label)``).
    densities : "high", "medium", "low" (or floats).
    episodes, seed_base : as :func:`mergelab.run.evaluate.evaluate` (the same scenes for every run).
    jobs : evaluations at once, in worker processes of one torch thread; default ``os.cpu_count()``;
        1 evaluates in this process.
    reuse : read a matching ``eval_<density>.json`` instead of evaluating again.

    Returns
    -------
    dict
        ``(method, seed, density) -> report`` (the ``mergelab evaluate --json`` content).
    """
    from mergelab.run.evaluate import DEFAULT_SEED_BASE

    seed_base = DEFAULT_SEED_BASE if seed_base is None else seed_base
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r}; expected an integer >= 1")
    densities = list(densities)
    reports, tasks = {}, []
    for run in runs:
        for d in densities:
            rep = cached_evaluation(run, d, episodes, seed_base) if reuse else None
            if rep is not None:
                reports[(run.method, run.seed, d)] = rep
            else:
                tasks.append((run, d, int(episodes), int(seed_base)))
    for run, d, *_ in tasks:  # before any evaluation: a cache is never replaced by a shorter evaluation
        old = _read_json(eval_path(run, d))
        longer = old.get("episodes") if isinstance(old, dict) else None
        if isinstance(longer, int) and longer > episodes:
            raise ValueError(f"{eval_path(run, d)} holds a {longer}-episode evaluation that {episodes} episode(s) "
                             f"would replace; evaluate at least {longer} episodes (or move the file)")
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), unit="eval", desc="evaluate", disable=not progress or not tasks)
    jobs = min(jobs or os.cpu_count() or 1, max(len(tasks), 1))
    try:
        if jobs == 1:
            for t in tasks:
                run, d, rep = _evaluate_task(t)
                reports[(run.method, run.seed, d)] = rep
                bar.update(1)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            # spawn, not fork: a forked copy of a process that already ran torch threads can hang
            with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
                for run, d, rep in pool.map(_evaluate_task, tasks):
                    reports[(run.method, run.seed, d)] = rep
                    bar.update(1)
    finally:
        bar.close()
    return reports


# ---------------------------------------------------------------- the table
def _mean_std(values: list[float]) -> tuple[float | None, float | None]:
    vals = [float(v) for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if not vals:
        return None, None
    return float(np.mean(vals)), (float(np.std(vals, ddof=1)) if len(vals) > 1 else None)


def results_table(runs: list[Run], reports: dict, densities: Iterable[str] = paper.DENSITIES) -> dict:
    """The paper's table: each method's four metrics at each density, mean and sample std over seeds.

    Returns
    -------
    dict
        ``{"densities": [...], "metrics": [...], "methods": [{"method", "label", "seeds", "episodes",
        "cells": {metric: {density: {"mean", "std", "n", "values", "paper"}}}, "paper_table"}]}``.
        ``average_time`` averages only the seeds with a successful episode; ``paper`` is the
        paper's number (:func:`mergelab.run.paper_results.paper_value`) or ``None``.
    """
    densities = list(densities)
    methods = []
    for method in sorted({r.method for r in runs}, key=method_sort_key):
        mruns = [r for r in runs if r.method == method]
        prow = paper.paper_row(method)
        cells = {}
        for metric in paper.METRICS:
            cells[metric] = {}
            for d in densities:
                vals = [reports[(r.method, r.seed, d)]["metrics"][metric] for r in mruns
                        if (r.method, r.seed, d) in reports]
                mean, std = _mean_std(vals)
                ref = prow.value(metric, d) if (prow is not None and d in paper.DENSITIES) else None
                cells[metric][d] = {"mean": mean, "std": std, "n": sum(v is not None for v in vals),
                                    "values": vals, "paper": ref}
        eps = sorted({reports[k]["episodes"] for k in reports if k[0] == method})
        methods.append({"method": method, "label": mruns[0].label, "seeds": [r.seed for r in mruns],
                        "episodes": eps, "cells": cells,
                        "paper_table": None if prow is None else
                        f"Table {paper.PAPER_TABLES[prow.table].number} ({prow.table})"})
    return {"densities": densities, "metrics": list(paper.METRICS), "methods": methods}


_DIGITS = {"success_rate": 1, "collision_rate": 3, "average_cost": 2, "average_time": 2}


def _fmt(value: float | None, metric: str) -> str:
    return "—" if value is None else f"{value:.{_DIGITS[metric]}f}"


def table_markdown(table: dict) -> str:
    """The table as Markdown: per method a row of ours (mean ± std over seeds) and a row of the paper's."""
    ds = table["densities"]
    short = {"success_rate": "success %", "collision_rate": "collision", "average_cost": "cost",
             "average_time": "time s"}
    head = ["method", "source"] + [f"{short[m]} {d}" for m in table["metrics"] for d in ds]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table["methods"]:
        n = len(row["seeds"]) if row["seeds"] != [None] else 0
        ours = [row["label"], f"ours ({n} seed{'s' if n != 1 else ''})" if n else "ours"]
        ref = [row["label"], f"paper, {row['paper_table'].split(' (')[0]}" if row["paper_table"] else "paper"]
        for m in table["metrics"]:
            for d in ds:
                c = row["cells"][m][d]
                txt = _fmt(c["mean"], m)
                if c["std"] is not None:
                    txt += f" ± {_fmt(c['std'], m)}"
                ours.append(txt)
                ref.append(_fmt(c["paper"], m))
        lines.append("| " + " | ".join(ours) + " |")
        lines.append("| " + " | ".join(ref) + " |")
    eps = sorted({e for r in table["methods"] for e in r["episodes"]})
    lines.append("")
    lines.append(f"Ours: mean ± sample std over seeds, {'/'.join(map(str, eps))} evaluation episodes per density "
                 "and seed, greedy policy, the method's own shield. Paper: 400 episodes, five seeds, 0.5 M steps; "
                 "— where the paper has no number. Average time: successful episodes, start to goal.")
    return "\n".join(lines) + "\n"


def table_csv(table: dict) -> str:
    """The table as CSV, one row per (method, source) with columns ``<metric>_<density>`` (and ``_std``)."""
    ds, ms = table["densities"], table["metrics"]
    cols = ["method", "label", "source", "seeds"] + [f"{m}_{d}{s}" for m in ms for d in ds for s in ("", "_std")]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in table["methods"]:
        seeds = " ".join(str(k) for k in row["seeds"] if k is not None)
        ours = [row["method"], row["label"], "ours", seeds]
        ref = [row["method"], row["label"], row["paper_table"] or "paper", ""]
        for m in ms:
            for d in ds:
                c = row["cells"][m][d]
                ours += ["" if c["mean"] is None else repr(c["mean"]), "" if c["std"] is None else repr(c["std"])]
                ref += ["" if c["paper"] is None else repr(c["paper"]), ""]
        w.writerow(ours)
        w.writerow(ref)
    return buf.getvalue()


def write_table(out: str | os.PathLike, table: dict) -> dict[str, Path]:
    """Write ``table.md``, ``table.csv`` and ``table.json`` into ``out`` atomically; returns their paths."""
    out = Path(out)
    paths = {"md": out / "table.md", "csv": out / "table.csv", "json": out / "table.json"}
    atomic_write_text(paths["md"], table_markdown(table))
    atomic_write_text(paths["csv"], table_csv(table))
    atomic_write_json(paths["json"], {**table, "commit": git_commit(), "date": _now(), "cores": os.cpu_count()})
    return paths


# ---------------------------------------------------------------- training curves
def read_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A ``log.csv`` as column arrays (empty cells and ``nan`` as NaN)."""
    rows = list(csv.DictReader(io.StringIO(Path(path).read_text())))
    if not rows:
        return {}

    def num(text: str) -> float:
        try:
            return float(text)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r[k]) for r in rows]) for k in rows[0]}


def moving_average(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` non-NaN values up to each point (``window`` 1: unchanged)."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window={window!r}; expected an integer >= 1")
    y = np.asarray(y, dtype=float)
    out = np.full_like(y, np.nan)
    for i in range(len(y)):
        seg = y[max(0, i - window + 1): i + 1]
        seg = seg[~np.isnan(seg)]
        out[i] = seg.mean() if len(seg) else np.nan
    return out


def t_interval(samples: np.ndarray, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean and Student-t interval of the mean over axis 0 (seeds), ignoring NaN.

    ``mean ± t_{(1+c)/2, n-1} s / sqrt(n)`` with ``s`` the sample std of the ``n`` seeds with a
    value; the bounds are NaN where ``n < 2``.

    Returns
    -------
    mean, lower, upper, n : arrays over axis 1.
    """
    from scipy import stats

    if not 0 < confidence < 1:
        raise ValueError(f"confidence={confidence!r}; expected a number in (0, 1)")
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    n = np.sum(~np.isnan(x), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(x, axis=0)
            sd = np.nanstd(x, axis=0, ddof=1)
        half = np.where(n >= 2, stats.t.ppf((1 + confidence) / 2, np.maximum(n - 1, 1)) * sd / np.sqrt(n), np.nan)
    return mean, mean - half, mean + half, n


def training_curves(runs: list[Run], columns: Iterable[str] = CURVE_COLUMNS, smooth: int = 1,
                    confidence: float = 0.95) -> dict:
    """Each method's training curves, mean and t-interval over seeds, against env steps.

    Parameters
    ----------
    runs : from :func:`discover_runs` (hand-written agents are ignored).
    columns : ``log.csv`` columns (default: average reward, average cost, crash ratio).
    smooth : trailing moving average over this many log rows, per seed, before averaging.

    Returns
    -------
    dict
        ``method -> {"label", "env_steps", "seeds", column: {"mean", "lower", "upper", "n"}}`` on
        the union of the seeds' ``env_steps`` (a seed without a row there counts as missing).
    """
    columns = list(columns)
    curves = {}
    for method in sorted({r.method for r in runs if not r.agent}, key=method_sort_key):
        mruns = [r for r in runs if r.method == method and (r.path / "log.csv").exists()]
        logs = [read_log(r.path / "log.csv") for r in mruns]
        logs = [lg for lg in logs if lg]
        if not logs:
            continue
        steps = np.unique(np.concatenate([lg["env_steps"] for lg in logs]))
        entry = {"label": mruns[0].label, "env_steps": steps, "seeds": [r.seed for r in mruns]}
        for col in columns:
            grid = np.full((len(logs), len(steps)), np.nan)
            for i, lg in enumerate(logs):
                if col not in lg:
                    raise ValueError(f"column={col!r} is not in {mruns[i].path / 'log.csv'} "
                                     f"(columns: {sorted(lg)})")
                grid[i, np.searchsorted(steps, lg["env_steps"])] = moving_average(lg[col], smooth)
            mean, lo, hi, n = t_interval(grid, confidence)
            entry[col] = {"mean": mean, "lower": lo, "upper": hi, "n": n}
        curves[method] = entry
    return curves


def episode_costs(runs: list[Run], reports: dict, density: str = "medium") -> dict[str, np.ndarray]:
    """Per-episode costs of each method at ``density``, pooled over seeds, from the evaluation reports."""
    out: dict[str, list] = {}
    for r in runs:
        rep = reports.get((r.method, r.seed, density))
        if rep is not None:
            out.setdefault(r.method, []).extend(float(e["cost"]) for e in rep["per_episode"])
    return {m: np.array(v) for m, v in sorted(out.items(), key=lambda kv: method_sort_key(kv[0]))}


def load_evaluations(runs: list[Run], densities: Iterable[str] = paper.DENSITIES) -> dict:
    """Whatever evaluation reports are cached beside the runs, ``(method, seed, density) -> report``."""
    reports = {}
    for r in runs:
        for d in densities:
            rep = _read_json(eval_path(r, d))
            if rep is not None:
                reports[(r.method, r.seed, d)] = rep
    return reports


__all__ = ["BACKENDS", "CURVE_COLUMNS", "MARKER", "Run", "RunSpec", "STATUS_FILE", "SweepConfig", "SweepResult",
           "discover_runs", "episode_costs", "evaluate_runs", "execute_run", "load_evaluations", "merge_config_options",
           "moving_average",
           "parse_list", "parse_seeds", "read_log", "results_table", "run_state", "run_sweep", "t_interval",
           "table_csv", "table_markdown", "train_command", "training_curves", "write_table"]
