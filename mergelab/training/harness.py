"""The training harness every method shares: episodes, logs, evaluation, checkpoints, resuming.

A loop (:class:`~mergelab.training.offpolicy.OffPolicyTrainer` for the SACD variants
and Dueling DQN, :class:`~mergelab.training.sb3_ppo.PPOTrainer` for PPO) subclasses
:class:`Harness`: it makes the method's learner (the class the method registry names),
feeds it experience and says what of the loop goes into a checkpoint. The learner is
used only through its interface (:class:`~mergelab.agents.learner.Learner`: act, update,
stats, state, load), never asked what it is. Everything else is here, once, for every
method:

* **Episodes.** Episode ``k`` of a run seeded ``s`` is reset with
  :func:`episode_seed` ``(s, k)``, a 32-bit hash that never lands in the report
  seeds' bands (:data:`REPORT_SEEDS`); its cost limit eta comes from the run's
  :class:`~mergelab.core.eta.CostLimitRule` at the episode's density (or from the
  observation of a risk-conditioned run).
* **Logs.** Every ``epoch_steps`` environment steps one row of :data:`LOG_COLUMNS`
  goes to ``log.csv``. Episode columns are means over the episodes that ended in
  the epoch (``nan`` if none); loss columns are means over the epoch's updates;
  ``crashes_total`` counts the collisions since step 0 (safety *during* training);
  a column a method does not have is ``nan``.
* **Evaluation during training.** With ``eval_every = N``, every N steps the
  greedy policy drives ``eval_episodes`` episodes with the method's own shield on
  fixed seeds (:data:`EVAL_SEED_BASE` + i, disjoint from the training seeds, which
  are below 2**32, and from the report seeds of :mod:`mergelab.training.evaluation`), and
  one row of :data:`EVAL_COLUMNS` goes to ``eval_log.csv``. Its time is kept apart
  (``eval_wall_time`` in ``config.json``, ``wall_time`` in ``eval_log.csv``), so the
  training log's ``wall_time`` stays comparable with runs that do not evaluate.
* **Checkpoints.** Every ``checkpoint_every`` steps and at the end,
  ``checkpoint.pt`` (tensors and plain data only: it loads with
  ``torch.load(weights_only=True)``, nothing in it is executed) and ``policy.pt``
  are written atomically. A run is resumed with :meth:`Harness.resume`.
* **Stopping.** Ctrl-C (SIGINT) ends the run after the current step: a checkpoint
  is written and :class:`TrainingInterrupted` names the command that resumes it.
  A second Ctrl-C stops at once. Stale temporary files of an earlier crash are
  removed when a run starts. With ``until_pass`` the run stops at its first
  confirmed pass of the pass mark (:mod:`mergelab.training.passmark`: ``pass.json``,
  ``pass_policy.pt``); the time its checks take counts as evaluation time.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import random
import signal
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch

from mergelab.agents.sacd import losses_name
from mergelab.training import checkpoint as ckpt
from mergelab.training.config import TrainConfig, stored_config
from mergelab.training.logs import append_csv, nanmean, provenance, write_csv
from mergelab.training.passmark import PassMarkStop, describe_seeds, pass_policy_file
from mergelab.training.run_files import PASS_POLICY_FILE
from mergelab.training.seeds import EVAL_SEED_BASE, REPORT_SEEDS
from mergelab.sim.factory import make_env

LOG_COLUMNS = (
    "env_steps", "episodes", "return", "cost", "success", "crash", "lambda", "alpha", "q_loss",
    "cost_loss", "policy_loss", "alpha_loss", "entropy", "interventions", "eta", "wall_time",
    "qc", "updates", "crashes_total",
)
"""``log.csv`` columns. ``q_loss`` is the mean of the critics' losses; ``qc`` the cost estimate the
multiplier compares with ``eta``; ``interventions`` shield interventions per episode;
``crashes_total`` collisions since step 0."""
EVAL_COLUMNS = (
    "env_steps", "episodes", "success_rate", "collision_rate", "average_cost", "average_time",
    "average_time_to_merge", "average_reward", "interventions_per_episode", "wall_time",
)
"""``eval_log.csv`` columns: the evaluation metrics of :mod:`mergelab.training.evaluation` after
``env_steps`` training steps; ``wall_time`` is the evaluation's own time [s]."""
RECENT = 100
"""Episodes in the progress bar's running means."""
EVAL_RISK = 50.0
"""Risk preference [%] at which a risk-conditioned policy is evaluated during training (a neutral user)."""


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; training stopped and the last good checkpoint was kept."""


class TrainingInterrupted(RuntimeError):
    """Training was stopped by the user (Ctrl-C); a checkpoint was written when ``out`` is set."""

    def __init__(self, out: Path | None, env_steps: int):
        where = (f"checkpoint written at env step {env_steps}; continue with: mergelab train --resume {out}"
                 if out is not None else f"stopped at env step {env_steps} (no output directory, nothing saved)")
        super().__init__(f"training interrupted; {where}")
        self.out, self.env_steps = out, env_steps


def episode_seed(seed: int, episode: int) -> int:
    """The environment seed of episode ``episode`` of a run seeded ``seed`` (deterministic, 32 bits).

    It hashes ``(seed, episode)``; a hash that lands in a band of :data:`REPORT_SEEDS` (about 1 in 100 000)
    is drawn again from ``(seed, episode, 1)``, ``(seed, episode, 2)``, ..., so training never sees a scene
    a report is measured on. No committed run had such a hash, so their seeds are the plain hashes.
    """
    for redraw in itertools.count():
        words = [int(seed), int(episode)] + ([redraw] if redraw else [])
        s = int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint32)[0])
        if not any(lo <= s < hi for lo, hi in REPORT_SEEDS):
            return s


@contextmanager
def deterministic_torch(threads: int):
    """Deterministic torch kernels and ``threads`` intra-op threads while inside (restored after)."""
    old_det, old_threads = torch.are_deterministic_algorithms_enabled(), torch.get_num_threads()
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(old_det)
        torch.set_num_threads(old_threads)


@dataclass
class TrainResult:
    """What a run returns: where the files are and the log (one dict per CSV row)."""

    out: Path | None
    env_steps: int
    episodes: int
    log: list[dict]
    wall_time: float
    eval_log: list[dict] | None = None
    pass_mark: dict | None = None
    """``until_pass``: what ``pass.json`` holds (the checks, and the steps and wall time to the pass)."""

    @property
    def checkpoint(self) -> Path | None:
        return self.out / "checkpoint.pt" if self.out else None

    @property
    def policy(self) -> Path | None:
        return self.out / "policy.pt" if self.out else None


class Harness:
    """Training state and loop shared by every method; see the module docstring.

    A subclass is one loop: it makes ``self.learner`` (a
    :class:`~mergelab.agents.learner.Learner`, the class the method registry names) and implements
    :meth:`_learn`, :meth:`_epoch_eta`, :meth:`_agent_state` and :meth:`_load_agent_state`; it calls
    :meth:`_record_step` after every environment step and :meth:`_after_step` once the step is
    complete. Acting greedily, the learner's log columns, ``policy.pt`` and ``config.json`` go
    through the learner's own interface.

    Parameters
    ----------
    config : TrainConfig
    out : path-like, optional
        Directory for ``config.json``, ``log.csv``, ``eval_log.csv``, ``checkpoint.pt`` and
        ``policy.pt``; ``None`` writes nothing (benchmarks, lessons).
    """

    STATE_KEYS = ("train_config", "counters", "log", "eval_log", "epoch", "recent")
    """Entries every checkpoint holds (a subclass adds its own)."""

    def __init__(self, config: TrainConfig, out: str | os.PathLike | None = None):
        self.config, self.method = config, config.method
        self.shield = config.shield_name
        self.out = Path(out) if out is not None else None
        self.rule = config.cost_limit_rule()
        self.env_steps = self.episodes = self.crashes_total = 0
        self.wall_time = self.eval_wall_time = 0.0
        self.log: list[dict] = []
        self.eval_log: list[dict] = []
        self.recent: deque[dict] = deque(maxlen=RECENT)
        self._stop_requested = False
        self._bar = None
        self._reset_epoch()
        conditioning = {"risk": EVAL_RISK} if config.risk_conditioned else None
        self.stopper = PassMarkStop(config, self.out, conditioning) if config.until_pass else None

    def make_env(self):
        """The training environment: the method's shield, and the eta observation of a risk-conditioned run."""
        return make_env(self.config.density, self.config.env, self.shield, self.config.conditioning())

    # ------------------------------------------------------------ episodes
    def _new_episode(self, rho: float, eta: float) -> None:
        self.ep = {"raw": [], "return": 0.0, "cost": 0.0, "interventions": 0, "eta": float(eta), "rho": float(rho)}

    def episode_eta(self, rho: float, info: dict) -> float:
        """The cost limit of an episode of density ``rho`` (a risk-conditioned run's comes in ``info``)."""
        return float(info["eta"]) if self.rule is None else self.rule.eta(rho)

    def _record_step(self, raw: int, reward: float, info: dict) -> None:
        ep = self.ep
        ep["raw"].append(int(raw))
        ep["return"] += float(reward)
        ep["cost"] += float(info["cost"])
        shield = info.get("shield")
        ep["interventions"] += int(bool(shield) and shield["situation"] is not None)

    def _end_episode(self, info: dict) -> None:
        ep = self.ep
        summary = {"return": ep["return"], "cost": ep["cost"], "success": bool(info["success"]),
                   "crash": bool(info["crashed"]), "interventions": ep["interventions"], "eta": ep["eta"],
                   "rho": ep["rho"], "length": len(ep["raw"])}
        self.crashes_total += int(summary["crash"])
        self.epoch["episodes"].append(summary)
        self.recent.append(summary)
        self.episodes += 1

    def _reset_epoch(self) -> None:
        self.epoch = {"episodes": [], "updates": 0, "sums": {}}

    def _add_update_stats(self, stats: dict) -> None:
        self.epoch["updates"] += 1
        sums = self.epoch["sums"]
        for k, v in stats.items():
            sums[k] = sums.get(k, 0.0) + float(v)

    def _epoch_mean(self, key: str) -> float:
        n = self.epoch["updates"]
        return self.epoch["sums"].get(key, math.nan) / n if n else math.nan

    # ------------------------------------------------------------ the learner and the loop
    # ``self.learner`` (set by the subclass) has the interface of mergelab.agents.learner.Learner:
    # the harness acts, logs and saves through it without asking what it is.
    def _learn(self, until: int) -> None:  # pragma: no cover - abstract
        """Act and learn until ``env_steps == until`` or :meth:`_after_step` says stop."""
        raise NotImplementedError

    def _epoch_eta(self) -> float:  # pragma: no cover - abstract
        """The ``eta`` column of the epoch that ends."""
        raise NotImplementedError

    def _agent_state(self) -> dict:  # pragma: no cover - abstract
        """The learner's and the loop's part of ``checkpoint.pt`` (tensors and plain data)."""
        raise NotImplementedError

    def _load_agent_state(self, state: dict, path: Path) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _agent_row(self) -> dict:
        """The log columns of the learner (losses, lambda, alpha, qc, updates) and ``eta``, for the epoch."""
        return {**self.learner.stats(self._epoch_mean), "eta": self._epoch_eta()}

    def _policy_state(self) -> dict:
        """The policy network for ``policy.pt``: ``obs_dim``, ``n_actions``, ``hidden_sizes``, weights."""
        return self.learner.policy_state()

    def _greedy_action(self, obs: np.ndarray) -> int:
        return int(self.learner.act(obs, greedy=True))

    def _agent_description(self) -> dict:
        """What ``config.json`` says of the learner: its hyperparameters and sizes."""
        config = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.learner.config).items()}
        return {"agent": config, "obs_dim": self.learner.obs_dim, "n_actions": self.learner.n_actions}

    def losses_name(self) -> str:
        """The loss function that trains the learner: ``"mergelab"`` or a custom one's qualified name."""
        return losses_name(getattr(self.learner, "losses", None))

    # ------------------------------------------------------------ per step
    def _after_step(self) -> bool:
        """Bookkeeping once a step is complete (``env_steps`` counted); False to stop learning."""
        cfg = self.config
        self.wall_time = self._w0 + time.perf_counter() - self._t0 - self._eval_time_this_run
        if self.env_steps % cfg.epoch_steps == 0:
            self._append_row(self._log_row())
        if cfg.eval_every and self.env_steps % cfg.eval_every == 0:
            self._evaluate()
        if self.stopper is not None:
            self._pass_mark("step")
        if self.out is not None and self.env_steps % cfg.checkpoint_every == 0:
            self.save()
            self._saved_at = self.env_steps
        if self._bar is not None:
            self._bar.update(1)
            if self.recent and self.recent[-1] is not self._shown:
                r, self._shown = list(self.recent), self.recent[-1]
                self._bar.set_postfix(success=f"{nanmean([e['success'] for e in r]):.2f}",
                                      cost=f"{nanmean([e['cost'] for e in r]):.3f}", refresh=False)
        return self.env_steps < self._until and not self._stop_requested and not self._passed()

    def _passed(self) -> bool:
        return self.stopper is not None and self.stopper.passed

    def _pass_mark(self, when: str) -> None:
        """The pass mark's work at this point of the run (``"step"``, ``"start"`` or ``"cap"``), its time
        counted as evaluation time; ``pass_policy.pt`` is written when a pass is confirmed."""
        stop, t0 = self.stopper, time.perf_counter()
        was = stop.passed
        now = (self.env_steps, self.wall_time + self.eval_wall_time, lambda: self._stop_requested)
        if when == "step":
            stop.after_step(self.env_steps, self.episodes, self._policy_state, *now[1:])
        elif when == "start":
            stop.read(*now)
        else:
            stop.finish(*now)
        wall = time.perf_counter() - t0
        self._eval_time_this_run += wall
        self.eval_wall_time += wall
        if stop.passed and not was and self.out is not None:
            ckpt.save(pass_policy_file(self.policy_file(), stop), self.out / PASS_POLICY_FILE)

    def _log_row(self) -> dict:
        eps = self.epoch["episodes"]
        row = {"env_steps": self.env_steps, "episodes": self.episodes,
               "return": nanmean([e["return"] for e in eps]), "cost": nanmean([e["cost"] for e in eps]),
               "success": nanmean([e["success"] for e in eps]), "crash": nanmean([e["crash"] for e in eps]),
               "interventions": nanmean([e["interventions"] for e in eps]), "wall_time": self.wall_time,
               "crashes_total": self.crashes_total, **self._agent_row()}
        row.update(dict.fromkeys(self.method.absent, math.nan))
        missing = set(LOG_COLUMNS) - set(row)
        if missing:  # a trainer that forgets a column is a bug, not a user error
            raise RuntimeError(f"log row lacks {sorted(missing)}")
        self.log.append(row)
        self._reset_epoch()
        return row

    def _append_row(self, row: dict) -> None:
        if self.out is not None:
            append_csv(self.out / "log.csv", LOG_COLUMNS, row)

    def _evaluate(self) -> None:
        """Greedy evaluation on the fixed evaluation seeds (global RNG states untouched)."""
        from mergelab.training.evaluation import metrics, run_episodes

        states = (np.random.get_state(), random.getstate(), torch.get_rng_state())
        t0 = time.perf_counter()
        conditioning = {"risk": EVAL_RISK} if self.config.risk_conditioned else None
        rows = run_episodes(lambda obs, env: self._greedy_action(obs), self.config.density,
                            self.config.eval_episodes, EVAL_SEED_BASE, self.shield, self.config.env,
                            conditioning=conditioning)
        wall = time.perf_counter() - t0
        np.random.set_state(states[0]), random.setstate(states[1]), torch.set_rng_state(states[2])
        self._eval_time_this_run += wall
        self.eval_wall_time += wall
        m = metrics(rows)
        row = {"env_steps": self.env_steps, "episodes": m["episodes"], "wall_time": wall,
               **{c: m.get(c) for c in EVAL_COLUMNS if c not in ("env_steps", "episodes", "wall_time")}}
        self.eval_log.append(row)
        if self.out is not None:
            append_csv(self.out / "eval_log.csv", EVAL_COLUMNS, row)

    # ------------------------------------------------------------ the run
    def run(self, until: int | None = None, quiet: bool = True) -> TrainResult:
        """Train until ``until`` environment steps in total (default ``config.steps``).

        Raises
        ------
        TrainingDiverged
            If a loss becomes non-finite; the last good checkpoint stays.
        TrainingInterrupted
            On Ctrl-C, after writing a checkpoint (when there is an output directory).
        """
        from tqdm.auto import tqdm

        until = self.config.steps if until is None else int(until)
        if until < self.env_steps:
            raise ValueError(f"steps={until} is below the {self.env_steps} steps already trained")
        self._until = until
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            ckpt.remove_stale_temp_files(self.out)
            write_csv(self.out / "log.csv", LOG_COLUMNS, self.log)
            if self.config.eval_every:
                write_csv(self.out / "eval_log.csv", EVAL_COLUMNS, self.eval_log)
            self._write_config_json()
        self._bar = tqdm(total=until, initial=self.env_steps, unit="step", dynamic_ncols=True,
                         disable=quiet, desc=self.method.name)
        self._shown, self._saved_at = None, None
        self._t0, self._w0, self._eval_time_this_run = time.perf_counter(), self.wall_time, 0.0
        try:
            with deterministic_torch(self.config.threads), self._sigint_stops_after_step():
                if self.stopper is not None:
                    self.stopper.start(until)
                    self._pass_mark("start")  # a verdict an interrupted wait left pending
                if self.env_steps < until and not self._passed():
                    self._learn(until)
                if self.stopper is not None and not self._stop_requested and not self._passed():
                    self._pass_mark("cap")
                    self._saved_at = None  # the last checkpoint holds the verdicts read at the cap
            if self.out is not None and self._saved_at != self.env_steps:
                self.save()
            if self.out is not None:
                self._write_config_json(closing=True)
        finally:
            self._bar.close()
            self._bar = None
            if self.stopper is not None:
                self.stopper.close()
        if self._stop_requested:
            raise TrainingInterrupted(self.out, self.env_steps)
        return TrainResult(self.out, self.env_steps, self.episodes, list(self.log), self.wall_time,
                           list(self.eval_log), self.stopper.summary() if self.stopper is not None else None)

    @contextmanager
    def _sigint_stops_after_step(self):
        """The first Ctrl-C asks the loop to stop after the current step; a second one stops at once."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            if self._stop_requested:
                raise KeyboardInterrupt
            self._stop_requested = True

        old = signal.signal(signal.SIGINT, handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, old)

    # ------------------------------------------------------------ files
    def _write_config_json(self, closing: bool = False) -> None:
        """``config.json``; at the start of a run with steps left to train a new segment (command, commit,
        date) is appended, at its end the totals are brought up to date."""
        path = self.out / "config.json"
        if closing:
            doc = dict(self._config_doc, wall_time=self.wall_time, eval_wall_time=self.eval_wall_time,
                       env_steps=self.env_steps, episodes=self.episodes)
            ckpt.atomic_write_json(path, doc)
            return
        history = []
        if path.exists():
            try:
                history = json.loads(path.read_text()).get("segments", [])
            except (OSError, ValueError, AttributeError):
                history = []
        if self.env_steps < self._until:  # a run resumed with nothing left to train adds no segment
            history.append({"from_step": self.env_steps, "to_step": self._until, "command": ckpt.invocation(),
                            "losses": self.losses_name(), **provenance(self.config.threads)})
        doc = {"method": self.method.name, "label": self.method.label, "shield": self.shield,
               "train": asdict(self.config), **self._agent_description(), "eta_rule": self.config.eta_rule(),
               "episode_seeds": "numpy SeedSequence([seed, episode]).generate_state(1, uint32), drawn again "
                                "outside the report seeds' bands",
               "eval_seeds": f"{EVAL_SEED_BASE} + i" if self.config.eval_every else None,
               "collection": self.config.collection(), "losses": self.losses_name(),
               "pass_seeds": describe_seeds(self.config.pass_every, self.config.pass_episodes,
                                            self.config.pass_confirm_episodes) if self.config.until_pass else None,
               "eval_wall_time": self.eval_wall_time, "log_columns": list(LOG_COLUMNS),
               **provenance(self.config.threads), "segments": history}
        self._config_doc = doc
        ckpt.atomic_write_json(path, doc)

    def policy_file(self) -> dict:
        """The small ``policy.pt`` content: weights plus what is needed to run and trace them."""
        pol = self._policy_state()
        return {"kind": ckpt.POLICY_KIND, "method": self.method.name, "label": self.method.label,
                "shield": self.shield, "obs_dim": pol["obs_dim"], "n_actions": pol["n_actions"],
                "hidden_sizes": list(pol["hidden_sizes"]), "policy": pol,
                "eta_rule": self.config.eta_rule(), "density": str(self.config.density),
                "risk_conditioned": bool(self.config.risk_conditioned),
                "env": dict(self.config.env), "seed": self.config.seed, "env_steps": self.env_steps,
                "episodes": self.episodes, "wall_time": self.wall_time, "commit": ckpt.git_commit() or "",
                "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}

    def state(self) -> dict:
        """The full ``checkpoint.pt`` content."""
        return {"kind": ckpt.CHECKPOINT_KIND, "method": self.method.name, "shield": self.shield,
                "train_config": json.dumps(asdict(self.config)),
                "counters": {"env_steps": self.env_steps, "episodes": self.episodes, "wall_time": self.wall_time,
                             "eval_wall_time": self.eval_wall_time, "crashes_total": self.crashes_total},
                "log": json.dumps(self.log), "eval_log": json.dumps(self.eval_log),
                "epoch": json.dumps(self.epoch), "recent": json.dumps(list(self.recent)),
                **({"pass_mark": self.stopper.state()} if self.stopper is not None else {}),
                **self._agent_state()}

    def save(self) -> None:
        """Write ``checkpoint.pt`` and ``policy.pt`` atomically."""
        ckpt.save(self.state(), self.out / "checkpoint.pt")
        ckpt.save(self.policy_file(), self.out / "policy.pt")

    @classmethod
    def resume(cls, out: str | os.PathLike, **changes) -> "Harness":
        """A trainer continuing the run in ``out`` from its checkpoint.

        ``changes`` may set ``steps`` and ``checkpoint_every`` (they do not change the result).

        Raises
        ------
        FileNotFoundError, ValueError
            If the checkpoint is missing, unreadable, incomplete, of another kind or method, or a change
            is not allowed.
        """
        allowed = {"steps", "checkpoint_every"}
        bad = sorted(set(changes) - allowed)
        if bad:
            raise ValueError(f"cannot change {bad} when resuming; only {sorted(allowed)}")
        path = Path(out) / "checkpoint.pt"
        state = ckpt.load(path, ckpt.CHECKPOINT_KIND)
        ckpt.require_keys(state, cls.STATE_KEYS, path)
        config = stored_config(state, path, **changes)
        if config.algo != state.get("method"):
            raise ValueError(f"{path} holds method {state.get('method')!r} but its configuration says "
                             f"{config.algo!r}")
        self = cls(config, out, _resuming=True)
        self._load_state(state, path)
        return self

    def _load_state(self, state: dict, path: Path) -> None:
        try:
            c = state["counters"]
            self.env_steps, self.episodes = int(c["env_steps"]), int(c["episodes"])
            self.wall_time, self.eval_wall_time = float(c["wall_time"]), float(c["eval_wall_time"])
            self.crashes_total = int(c["crashes_total"])
            self.log, self.eval_log = json.loads(state["log"]), json.loads(state["eval_log"])
            self.epoch = json.loads(state["epoch"])
            self.recent = deque(json.loads(state["recent"]), maxlen=RECENT)
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(f"{path}: counters or logs are incomplete or malformed ({type(err).__name__}: "
                             f"{err})") from None
        if self.stopper is not None:
            ckpt.require_keys(state, ("pass_mark",), path)
            self.stopper.load(state["pass_mark"], path)
        self._load_agent_state(state, path)
