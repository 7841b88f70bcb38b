"""The pass mark: when a policy is good enough for a learner to stop training it (``until_pass``).

A policy **passes** when, driving greedily behind its method's own shield on fresh medium-density
scenes, it succeeds in at least 95 % of the episodes, collides in at most 1 %, and its mean episode cost
is at most eta, the mean of those episodes' own cost limits (the run's rule at each scene's density, or
a risk-conditioned policy's limit at :data:`~mergelab.training.harness.EVAL_RISK`). The numbers are
:data:`PASS_MARK`'s, ours: the paper's Table II row for SACD-λ-TM, rounded down to what a learner's own
run should reach.

**Checks.** Every ``pass_every`` environment steps the policy of that step is *checked* on
``pass_episodes`` (100) scenes; one that passes is *confirmed* on ``pass_confirm_episodes`` (400)
further scenes, and the run stops at the first confirmed pass, or at its ``steps`` (the cap). With
``pass_stop_early`` (the default) a check or a confirmation stops after the first chunk of scenes whose
failures or collisions rule a pass out (:meth:`PassMark.ruled_out`): the verdict is the one all its
scenes would give, so only the time a failed check takes changes.

**Scenes.** Every check has scenes of its own (:func:`check_seed_bases`): check ``j`` (the policy of
step ``(j + 1) * pass_every``) drives episodes with the seeds ``PASS_SEED_BASE + j (n + m) + i``,
``i < n``, and its confirmation the next ``m`` seeds (``n = pass_episodes``, ``m =
pass_confirm_episodes``). :data:`PASS_SEED_BASE` = 2**33 is above every training episode seed (below
2**32, :func:`~mergelab.training.harness.episode_seed`), every seed of the evaluation during training
(2**32 + i, :data:`~mergelab.training.harness.EVAL_SEED_BASE`, i below a billion) and every report
scene (:data:`~mergelab.training.harness.REPORT_SEEDS`: 100000 + i, 105000 + i and the other bands
below 2**32), so a pass is measured on scenes neither training nor any report has seen, and a check
that passed by luck on its scenes still has to pass on 400 others.

**Where the evaluations run.** A ``sync`` run evaluates in its loop, at the check's step, as the
evaluation during training does. An ``async`` run hands each check to two evaluation processes
(:class:`EvaluationPool`; one at a time while the learner trains, so that the actor keeps its core)
and goes on training; a check that passes is confirmed at once, and the learner reads the verdict
``pass_verdict_lag`` steps after the check, waiting there if it is not in yet. Either way the verdict on
a policy depends on its weights and its scenes only (episodes run in fixed chunks of
``pass_chunk_episodes``, each in a fresh environment, one torch thread), and the step at which a run stops
is fixed by the schedule, never by how fast the evaluations were: a run is reproducible. A verdict
still pending when the run reaches its cap is read at the cap.

**Files.** ``pass.json`` (written at every verdict): the pass mark, every check with its metrics, and,
once a check is confirmed, the steps and the wall time (training and evaluation, since the run's
start) to the pass; ``pass_policy.pt`` (a ``policy.pt`` file, for ``mergelab evaluate``): the policy
that passed.
"""

from __future__ import annotations

import json
import random
import time
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import wait as wait_for
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from mergelab.training import checkpoint as ckpt
from mergelab.training.config import TrainConfig
from mergelab.training.evaluation import METHOD_ENV_KEYS, metrics, rebuild_policy, run_episodes
from mergelab.training.run_files import PASS_FILE
from mergelab.training.seeds import PASS_SEED_BASE
from mergelab.training.workers import POLL_INTERVAL, STOP, Worker, to_numpy, to_torch

EVAL_WORKERS = 2
"""Evaluation processes of an ``async`` run: one works while the learner trains, both while it waits."""


@dataclass(frozen=True)
class PassMark:
    """What a policy must do on fresh scenes to pass *(ours, see the module docstring)*.

    Attributes
    ----------
    success_rate : float
        Least success rate [%].
    collision_rate : float
        Largest fraction of episodes that end in a collision.
    density : str
        The scenes' traffic density (the paper trains and reports on medium).
    """

    success_rate: float = 95.0
    collision_rate: float = 0.01
    density: str = "medium"

    def judge(self, rows: list[dict], etas: list[float]) -> dict:
        """The verdict on the episodes ``rows`` (:func:`~mergelab.training.evaluation.run_episodes`),
        whose cost limits are ``etas``: the metrics the pass mark reads and ``passed``."""
        m = metrics(rows)
        eta = float(np.mean(etas))
        passed = (m["success_rate"] >= self.success_rate and m["collision_rate"] <= self.collision_rate
                  and m["average_cost"] <= eta)
        return {"episodes": m["episodes"], "success_rate": m["success_rate"], "collision_rate": m["collision_rate"],
                "average_cost": m["average_cost"], "eta": eta, "passed": bool(passed)}

    def ruled_out(self, rows: list[dict], episodes: int) -> bool:
        """True if the first ``rows`` of ``episodes`` planned episodes already rule a pass out: even if every
        episode still to run succeeds without a collision, the success or the collision rate fails. (The
        cost is not used: the cost limit is the mean of the episodes' own limits, not known in advance.)"""
        if len(rows) > episodes:
            raise ValueError(f"{len(rows)} rows of {episodes} planned episodes")
        successes = sum(bool(r["success"]) for r in rows)
        collisions = sum(bool(r["crashed"]) for r in rows)
        best_success = 100.0 * (successes + episodes - len(rows)) / episodes
        return best_success < self.success_rate or collisions / episodes > self.collision_rate

    def describe(self) -> dict:
        return {"success_rate_at_least": self.success_rate, "collision_rate_at_most": self.collision_rate,
                "average_cost_at_most": "eta: the mean of the episodes' own cost limits",
                "density": self.density, "policy": "greedy, behind the method's own shield"}


PASS_MARK = PassMark()
"""The pass mark of ``until_pass`` runs and of ``mergelab bench pass``."""


def check_seed_bases(index: int, episodes: int, confirm: int) -> tuple[int, int]:
    """First seeds of check ``index`` and of its confirmation (see the module docstring)."""
    first = PASS_SEED_BASE + int(index) * (int(episodes) + int(confirm))
    return first, first + int(episodes)


def describe_seeds(every: int, episodes: int, confirm: int) -> str:
    """The pass mark's seeds in words, for ``config.json`` and ``pass.json``."""
    return (f"check j (the policy of step {every} (j + 1)): {PASS_SEED_BASE} + {episodes + confirm} j + i, "
            f"i < {episodes}; its confirmation the next {confirm} seeds")


def chunks(seed_base: int, episodes: int, size: int) -> list[tuple[int, int]]:
    """``(first seed, episodes)`` of the chunks of ``size`` episodes that ``episodes`` are run in."""
    return [(seed_base + i, min(size, episodes - i)) for i in range(0, episodes, size)]


def evaluate_chunk(policy_state: dict, spec: dict, seed_base: int, episodes: int) -> list[dict]:
    """Drive the policy of ``policy_state`` greedily for ``episodes`` episodes from ``seed_base`` (one chunk)."""
    network = rebuild_policy(policy_state)

    def act(obs, env) -> int:
        return int(network.greedy(torch.as_tensor(np.asarray(obs, dtype=np.float32)).reshape(1, -1))[0])

    return run_episodes(act, spec["density"], episodes, seed_base, spec["shield"], spec["env"],
                        conditioning=spec["conditioning"])


def evaluation_main(conn) -> None:
    """An evaluation process: answer ``(key, policy_state, spec, seed_base, episodes)`` with
    ``("rows", key, rows, wall time)`` until told to stop."""
    while True:
        message = conn.recv()
        if message == STOP:
            return
        key, policy_state, spec, seed_base, episodes = message
        t0 = time.perf_counter()
        rows = evaluate_chunk(to_torch(policy_state), spec, seed_base, episodes)
        conn.send(("rows", key, rows, time.perf_counter() - t0))


class EvaluationPool:
    """Evaluation processes that take chunks in the order they were submitted (started on first use)."""

    def __init__(self, size: int = EVAL_WORKERS):
        self.size = size
        self.workers: list[Worker] = []
        self.busy: dict[int, tuple] = {}  # worker index -> key of its chunk
        self.queue: deque = deque()
        self.results: dict[tuple, tuple[list[dict], float]] = {}
        self.cancelled: set[tuple] = set()  # keys at work whose results are not wanted

    def submit(self, key: tuple, policy_state: dict, spec: dict, seed_base: int, episodes: int) -> None:
        self.queue.append((key, to_numpy(policy_state), spec, seed_base, episodes))

    def poll(self, busy_max: int) -> None:
        """Take in the finished chunks and hand queued ones to idle workers, at most ``busy_max`` at work."""
        for i in [i for i in self.busy if self.workers[i].ready()]:
            self._take(i)
        while self.queue and len(self.busy) < busy_max:
            idle = [i for i in range(len(self.workers)) if i not in self.busy]
            if not idle:
                if len(self.workers) == self.size:
                    break
                self.workers.append(Worker(evaluation_main, name=f"evaluation-{len(self.workers)}"))
                idle = [len(self.workers) - 1]
            job = self.queue.popleft()
            self.workers[idle[0]].send(job)
            self.busy[idle[0]] = job[0]

    def _take(self, i: int) -> None:
        _, key, rows, wall = self.workers[i].recv()
        del self.busy[i]
        if key in self.cancelled:
            self.cancelled.discard(key)
        else:
            self.results[key] = (rows, wall)

    def cancel(self, keys: list[tuple]) -> None:
        """Drop the chunks ``keys``: those queued are never run, the results of those at work are discarded."""
        keys = set(keys)
        self.queue = deque(job for job in self.queue if job[0] not in keys)
        for key in keys:
            self.results.pop(key, None)
        self.cancelled |= keys & set(self.busy.values())

    def wait(self, keys: list[tuple], interrupted: Callable[[], bool]) -> bool:
        """Wait, every worker at work, until the chunks ``keys`` are in; False if ``interrupted()`` first."""
        while True:
            self.poll(self.size)
            if all(k in self.results for k in keys):
                return True
            if interrupted():
                return False
            wait_for([self.workers[i].conn for i in self.busy], timeout=POLL_INTERVAL)

    def close(self) -> None:
        for w in self.workers:
            w.close()
        self.workers, self.busy, self.results, self.cancelled = [], {}, {}, set()
        self.queue.clear()


@dataclass
class Check:
    """One check of a run: the policy of step ``env_steps``, its verdicts once they are known."""

    index: int
    env_steps: int
    episodes: int
    due: int
    policy: dict
    check: dict | None = None
    confirm: dict | None = None
    submitted: set = field(default_factory=set)

    def meta(self) -> dict:
        return {"index": self.index, "env_steps": self.env_steps, "episodes": self.episodes, "due": self.due}


class PassMarkStop:
    """The ``until_pass`` bookkeeping of one run: checks, verdicts, ``pass.json``; see the module docstring.

    Parameters
    ----------
    config : TrainConfig
    out : Path or None
        The run directory (None: keep everything in memory).
    conditioning : dict or None
        The eta observation a risk-conditioned policy is evaluated with.
    """

    def __init__(self, config: TrainConfig, out: Path | None, conditioning: dict | None):
        self.config, self.out, self.mark = config, out, PASS_MARK
        self.every, self.n, self.m = config.pass_every, config.pass_episodes, config.pass_confirm_episodes
        self.lag = config.pass_verdict_lag if config.collect == "async" else 0
        self.stop_early, self.chunk = config.pass_stop_early, config.pass_chunk_episodes
        self.rule = config.cost_limit_rule()
        env = {k: v for k, v in config.env.items() if k in METHOD_ENV_KEYS}  # the method's, as evaluate() keeps
        self.spec = {"density": self.mark.density, "shield": config.shield_name, "env": env or None,
                     "conditioning": conditioning}
        self.pool = EvaluationPool() if config.collect == "async" else None
        self.pending: list[Check] = []
        self.checks: list[dict] = []
        self.result: dict | None = None
        self.stopped_at: int | None = None
        self.cap = config.steps
        self.on_check: Callable[[dict], None] | None = None
        """Called with ``pass.json``'s content each time it is written (at every verdict), e.g. to redraw a plot."""

    @property
    def passed(self) -> bool:
        return self.result is not None

    # ------------------------------------------------------------ per step
    def after_step(self, env_steps: int, episodes: int, policy_state: Callable[[], dict], elapsed: float,
                   interrupted: Callable[[], bool]) -> bool:
        """Check the policy at this step if it is a check's step, read the verdicts due; True on a pass.

        ``elapsed`` is the run's wall time so far (training and evaluation, every segment).
        """
        t0 = time.perf_counter()
        if self.pool is not None:
            self._progress()
        if env_steps % self.every == 0:
            check = Check(env_steps // self.every - 1, env_steps, episodes, env_steps + self.lag, policy_state())
            self.pending.append(check)
            self._submit(check, "check")
        return self.read(env_steps, elapsed, interrupted, t0=t0)

    def read(self, env_steps: int, elapsed: float, interrupted: Callable[[], bool], every_pending: bool = False,
             t0: float | None = None) -> bool:
        """Read, in order, the verdicts due by ``env_steps`` (``every_pending``: all of them, as at the cap);
        True on a pass. A wait that ``interrupted()`` cuts short leaves its check pending (the checkpoint
        keeps it, and the resumed run reads it before it trains on)."""
        t0 = time.perf_counter() if t0 is None else t0
        while self.pending and (every_pending or self.pending[0].due <= env_steps):
            check = self.pending[0]
            verdict = self._decide(check, interrupted)
            if verdict is None:
                return False
            self.pending.pop(0)
            wall = sum(v["wall_time"] for v in (check.check, check.confirm) if v is not None)
            self.checks.append({**check.meta(), "check": check.check, "confirm": check.confirm,
                                "passed": verdict, "evaluation_wall_time": wall})
            if verdict:
                self.result = {"env_steps": check.env_steps, "episodes": check.episodes,
                               "wall_time": elapsed + time.perf_counter() - t0, "check": check.check,
                               "confirm": check.confirm}
                self.passed_policy = check.policy
                self.stopped_at = env_steps
            self.write()
            if verdict:
                return True
        return False

    # ------------------------------------------------------------ verdicts
    def _decide(self, check: Check, interrupted) -> bool | None:
        """Passed (True), failed (False), or not known yet (None: interrupted while waiting)."""
        for part in ("check", "confirm"):
            if getattr(check, part) is None:
                verdict = self._verdict(check, part, interrupted)
                if verdict is None:
                    return None
                setattr(check, part, verdict)
            if not getattr(check, part)["passed"]:
                return False
        return True

    def _chunks(self, check: Check, part: str) -> list[tuple[tuple, int, int]]:
        first = check_seed_bases(check.index, self.n, self.m)[part == "confirm"]
        return [((check.index, part, i), base, n)
                for i, (base, n) in enumerate(chunks(first, self.n if part == "check" else self.m, self.chunk))]

    def _judge(self, rows: list[dict], wall: float, planned: int) -> dict:
        etas = [float(r["eta"]) if self.rule is None else self.rule.eta(float(r["rho"])) for r in rows]
        verdict = self.mark.judge(rows, etas)
        if len(rows) < planned:  # stopped early: the rows so far rule a pass out
            verdict["passed"] = False
        return {**verdict, "planned_episodes": planned, "wall_time": wall}

    def _gather(self, check: Check, part: str, results: dict) -> dict | None:
        """The verdict on ``part`` of ``check`` from the chunk ``results`` in hand, taking the chunks in order
        and, with ``stop_early``, stopping at the first after which a pass is ruled out; None if a chunk it
        needs is not in yet. Which chunks a verdict reads depends on the rows only, never on timing."""
        jobs = self._chunks(check, part)
        planned = sum(n for _, _, n in jobs)
        rows, wall, used = [], 0.0, []
        for key, _, _ in jobs:
            if key not in results:
                return None
            chunk_rows, chunk_wall = results[key]
            rows, wall = rows + chunk_rows, wall + chunk_wall
            used.append(key)
            if self.stop_early and len(rows) < planned and self.mark.ruled_out(rows, planned):
                break
        return {"verdict": self._judge(rows, wall, planned), "used": used,
                "unused": [key for key, _, _ in jobs if key not in used]}

    def _verdict(self, check: Check, part: str, interrupted) -> dict | None:
        """The verdict on ``part`` of ``check``: evaluated here (sync) or gathered from the pool (async)."""
        jobs = self._chunks(check, part)
        results = {} if self.pool is None else self.pool.results
        self._submit(check, part)
        while (gathered := self._gather(check, part, results)) is None:
            key, base, n = next(job for job in jobs if job[0] not in results)  # the first chunk still needed
            if self.pool is None:
                if interrupted():
                    return None
                t0 = time.perf_counter()
                results[key] = (self._evaluate_here(check.policy, base, n), time.perf_counter() - t0)
            elif not self.pool.wait([key], interrupted):
                return None
        return gathered["verdict"] if self.pool is None else self._take_verdict(gathered)

    def _take_verdict(self, gathered: dict) -> dict:
        """Take a gathered verdict's chunks out of the pool and cancel those it did not need."""
        for key in gathered["used"]:
            self.pool.results.pop(key)
        self.pool.cancel(gathered["unused"])
        return gathered["verdict"]

    def _evaluate_here(self, policy_state: dict, base: int, n: int) -> list[dict]:
        """One chunk in this process, as an evaluation process runs it (one thread, RNG states untouched)."""
        states = (np.random.get_state(), random.getstate(), torch.get_rng_state())
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return evaluate_chunk(policy_state, self.spec, base, n)
        finally:
            torch.set_num_threads(threads)
            np.random.set_state(states[0]), random.setstate(states[1]), torch.set_rng_state(states[2])

    def _submit(self, check: Check, part: str) -> None:
        if self.pool is None or part in check.submitted:
            return
        check.submitted.add(part)
        for key, base, n in self._chunks(check, part):
            self.pool.submit(key, check.policy, self.spec, base, n)

    def _progress(self) -> None:
        """Take in finished chunks (one evaluation process at work) and confirm a check that passed at once."""
        self.pool.poll(busy_max=1)
        for check in self.pending:
            self._take_in(check, "check")
            if check.check is not None and check.check["passed"]:
                self._take_in(check, "confirm")

    def _take_in(self, check: Check, part: str) -> None:
        """Submit ``part`` of ``check`` (again after a resume) and, if its verdict can be gathered, keep it."""
        if getattr(check, part) is None:
            self._submit(check, part)
            gathered = self._gather(check, part, self.pool.results)
            if gathered is not None:
                setattr(check, part, self._take_verdict(gathered))

    # ------------------------------------------------------------ files and state
    def summary(self) -> dict:
        """What ``pass.json`` holds."""
        cfg = self.config
        return {"pass_mark": {**self.mark.describe(), "check_episodes": self.n, "confirm_episodes": self.m,
                              "every": self.every, "seeds": describe_seeds(self.every, self.n, self.m),
                              "chunk_episodes": self.chunk},
                "collect": cfg.collect, "verdict_lag": self.lag, "cap": self.cap,
                "passed": self.passed,
                "env_steps_to_pass": self.result["env_steps"] if self.result else None,
                "wall_time_to_pass": self.result["wall_time"] if self.result else None,
                "stopped_at": self.stopped_at, "checks": list(self.checks),
                "pending": [c.meta() for c in self.pending]}

    def write(self) -> None:
        if self.out is not None:
            ckpt.atomic_write_json(self.out / PASS_FILE, self.summary())
        if self.on_check is not None:
            self.on_check(self.summary())

    def state(self) -> dict:
        """The checkpoint's part: the finished checks, the result, and the pending checks with their policies."""
        return {"json": json.dumps({"checks": self.checks, "result": self.result, "stopped_at": self.stopped_at,
                                    "pending": [c.meta() for c in self.pending]}),
                "policies": [c.policy for c in self.pending],
                "passed_policy": [self.passed_policy] if self.passed else []}

    def load(self, state: dict, path: Path) -> None:
        try:
            doc = json.loads(state["json"])
            self.checks, self.result, self.stopped_at = list(doc["checks"]), doc["result"], doc["stopped_at"]
            self.pending = [Check(int(m["index"]), int(m["env_steps"]), int(m["episodes"]), int(m["due"]), p)
                            for m, p in zip(doc["pending"], state["policies"], strict=True)]
            if self.result is not None:
                self.passed_policy = state["passed_policy"][0]
        except (KeyError, TypeError, ValueError, IndexError) as err:
            raise ValueError(f"{path}: the pass-mark state is malformed ({type(err).__name__}: {err})") from None

    def start(self, cap: int) -> None:
        """A run (or a resumed segment) begins that trains up to ``cap`` steps."""
        self.cap = int(cap)
        if not self.passed:
            self.stopped_at = None

    def finish(self, env_steps: int, elapsed: float, interrupted: Callable[[], bool]) -> None:
        """At the cap: read every verdict still pending; the run stops at ``env_steps`` (without a pass,
        unless one of them passes)."""
        if not self.passed:
            self.read(env_steps, elapsed, interrupted, every_pending=True)
        if not self.passed and not self.pending:
            self.stopped_at = env_steps
        self.write()

    def close(self) -> None:
        """End the evaluation processes; what they had not finished is submitted again when needed."""
        if self.pool is not None:
            self.pool.close()
        for check in self.pending:
            check.submitted.clear()


def pass_policy_file(policy_file: dict, stop: PassMarkStop) -> dict:
    """``pass_policy.pt``: the run's ``policy.pt`` content with the policy that passed and its step."""
    r = stop.result
    return {**policy_file, "policy": stop.passed_policy, "env_steps": r["env_steps"], "episodes": r["episodes"],
            "wall_time": r["wall_time"], "pass": {k: r[k] for k in ("check", "confirm")}}


__all__ = ["EVAL_WORKERS", "PASS_MARK", "EvaluationPool", "PassMark",
           "PassMarkStop", "check_seed_bases", "describe_seeds", "evaluate_chunk", "pass_policy_file"]

