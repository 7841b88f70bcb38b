"""Training every learning method of the comparison in the merge scenario (paper Algorithm 2; SPEC §6).

The methods (:data:`METHODS`, ``mergelab train --algo NAME``) share this harness:
the environment, the shield, the per-episode cost limit, the episode seeds,
the CSV log, the checkpoint layout and the policy file:

* the SACD presets (:mod:`mergelab.agents.presets`) and Dueling DQN
  (:mod:`mergelab.agents.dqn`, reward − cost, no shield) run in :class:`Trainer`;
* PPO is Stable-Baselines3's, driven by :class:`mergelab.run.baselines_ppo.PPOTrainer`
  on reward − cost, logging the same columns into the same files.

One :class:`Trainer` wires the environment, the shield (when the method has
one), the agent, its replay buffer and the cost limit eta together, and runs
the loop of Algorithm 2 one decision at a time:

1. choose ``a_raw``: uniformly at random for the first ``learning_starts`` steps,
   then sampled from ``pi(.|s)`` (Dueling DQN: epsilon-greedy on its Q values);
2. step the (shielded) environment; the shield executes ``a_exec`` (= ``a_raw``
   when it does not intervene);
3. store ``(s, a_exec, r, c, s', terminated, truncated)`` (Algorithm 2, line 9:
   the *executed* action);
4. every ``update_every`` steps, ``gradient_steps`` updates of every network,
   the temperature and the multiplier on minibatches from the buffer;
5. at an episode end, reset with the next episode's seed.

**Cost limit.** ``--cost-limit ETA`` fixes eta. ``--risk R`` (default 50, a
neutral user) makes eta the fuzzy module's ``cost_limit(rho, R)`` of each
episode's own density ``rho`` (``env.unwrapped.rho``, drawn at reset), so eta
varies per episode. The multiplier loss is linear in eta,
``J_lambda = -lambda mean_i (Q_c(s_i) - eta_i)``, so per-transition limits
enter it only through the batch mean of ``eta_i``. The trainer records each
stored transition's ``eta`` beside the buffer (same slots, same overwrite
order) and sets the agent's scalar eta to the mean over the transitions in
the buffer before each update: the expectation of the batch mean, the exact
per-transition constraint in expectation, without changing the agent.

**Logs.** Every ``epoch_steps`` environment steps one CSV row (:data:`LOG_COLUMNS`).
Episode columns are means over the episodes that ended in the epoch (``nan``
if none); loss columns are means over the epoch's updates (``nan`` before
learning starts); ``lambda``, ``alpha`` and ``eta`` are the values at the row.
A column a method does not have (``lambda`` of Dueling DQN, ``alpha`` of PPO) is ``nan``.

**Checkpoints and resuming.** Every ``checkpoint_every`` steps, and at the end,
``checkpoint.pt`` is written atomically: agent (networks and optimisers), replay
buffer, every RNG state, counters, the epoch accumulators and the log so far;
``policy.pt`` (the policy alone, see :mod:`mergelab.run.checkpoint`) beside it.
The environment cannot be pickled (its MPC holds an OSQP solver), so episode
``k`` is reset with the seed :func:`episode_seed` ``(seed, k)``, and resuming
re-creates the running episode by resetting with its seed and replaying the raw
actions taken so far (the environment and the shield are deterministic given
both); the observation reached is compared with the stored one. A resumed run
then produces the same log and weights as an uninterrupted one (``wall_time``
aside). Runs are deterministic on the CPU for a given seed and thread count
(``torch.use_deterministic_algorithms``, ``torch.set_num_threads``).

**Divergence.** A NaN or infinite loss (:class:`~mergelab.agents.NonFiniteLossError`)
stops training with :class:`TrainingDiverged`; the last good checkpoint is kept.
"""

from __future__ import annotations

import ast
import csv
import io
import json
import math
import os
import platform
import random
import sys
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch

from mergelab.run import checkpoint as ckpt
from mergelab.core import fuzzy
from mergelab.agents import PRESETS, SACD, NonFiniteLossError, SACDConfig, preset_names
from mergelab.agents.dqn import DQNConfig, DuelingDQN
from mergelab.agents.ppo import PPOConfig

ENV_ID = "mergelab/OnRampMerge-v0"
DEFAULT_RISK = 50.0
RISK_RANGE = (0.0, 100.0)
"""Risk preferences [%] a risk-conditioned policy is trained over (drawn uniformly per episode)."""
"""Risk preference [%] used when neither ``cost_limit`` nor ``risk`` is given (a neutral user)."""
LOG_COLUMNS = (
    "env_steps", "episodes", "return", "cost", "success", "crash", "lambda", "alpha", "q_loss",
    "cost_loss", "policy_loss", "alpha_loss", "entropy", "interventions", "eta", "wall_time",
    "qc", "updates",
)
"""CSV columns. ``q_loss`` is the mean of the twin critics' losses; ``qc`` the cost estimate
the multiplier compares with ``eta``; ``interventions`` shield interventions per episode."""
CONTROLLED = ("constrained", "n_step")
"""SACDConfig fields set by the preset and the cost-limit rule, not by ``--config``."""
SHIELD_CHOICES = ("auto", "none", "mpc", "simple")
"""``TrainConfig.shield``: the method's own (``auto``), none, or the shield with that predictor."""
RECENT = 100
"""Episodes in the progress bar's running means."""


class TrainingDiverged(RuntimeError):
    """A loss became NaN or infinite; training stopped and the last good checkpoint was kept."""


@dataclass(frozen=True)
class Method:
    """One method of the comparison, as the harness sees it.

    Attributes
    ----------
    name, label : str
        Command-line name and the paper's name (tables, plots).
    backend : str
        ``"trainer"`` (:class:`Trainer`: SACD presets, Dueling DQN) or ``"sb3"`` (PPO).
    config_cls : type
        The agent's hyperparameter dataclass (``--config KEY=VALUE`` sets its fields).
    shield : str or None
        The method's own shield predictor (None: no shield).
    controlled : tuple of str
        Fields of ``config_cls`` fixed by the method (not settable by ``--config``).
    shield_optional : bool
        Whether ``--config shield=...`` may add a shield (the constraint-free baselines only;
        a SACD preset *is* its shield choice).
    absent : tuple of str
        Log columns the method has no value for (written as ``nan``).
    description : str
        One line for ``--help`` and lessons.
    """

    name: str
    label: str
    backend: str
    config_cls: type
    shield: str | None
    controlled: tuple[str, ...]
    description: str
    shield_optional: bool = False
    absent: tuple[str, ...] = ()

    @property
    def constrained(self) -> bool:
        return self.name in PRESETS and PRESETS[self.name].constrained

    def agent_config(self, **overrides):
        """The agent's hyperparameters: the method's fixed fields, then ``overrides``."""
        if self.name in PRESETS:
            return PRESETS[self.name].sacd_config(**overrides)
        if self.config_cls is DQNConfig:
            return DQNConfig(n_step=1, **overrides)
        return self.config_cls(**overrides)

    def make_agent(self, observation_space, action_space, config, seed: int, risk_conditioned: bool = False):
        """A fresh agent with the SACD interface (``act``, ``update``, ``make_buffer``, ...)."""
        if self.backend != "trainer":
            raise ValueError(f"method {self.name!r} is trained by its {self.backend!r} backend, not by Trainer")
        if risk_conditioned:
            from mergelab.agents.risk import RiskConditionedSACD

            return RiskConditionedSACD.from_spaces(observation_space, action_space, config, seed=seed)
        cls = SACD if self.config_cls is SACDConfig else DuelingDQN
        return cls.from_spaces(observation_space, action_space, config, seed=seed)


_NOT_SACD = ("lambda", "alpha", "cost_loss", "alpha_loss", "qc")
METHODS: dict[str, Method] = {
    **{p.name: Method(p.name, p.label, "trainer", SACDConfig, p.shield, CONTROLLED, p.description)
       for p in PRESETS.values()},
    "dueling-dqn": Method("dueling-dqn", "Dueling DQN", "trainer", DQNConfig, None, ("n_step",),
                          "Dueling double DQN on reward - cost, epsilon-greedy, no shield (paper baseline)",
                          shield_optional=True, absent=(*_NOT_SACD, "policy_loss", "entropy")),
    "ppo": Method("ppo", "PPO", "sb3", PPOConfig, None, (),
                  "Stable-Baselines3 PPO on reward - cost, no shield (paper baseline)",
                  shield_optional=True, absent=_NOT_SACD),
}
"""Every trainable method: the SACD presets, then the constraint-free baselines."""


def method_names() -> list[str]:
    """The trainable methods' names (SACD presets first, in the paper's order)."""
    return list(METHODS)


def get_method(name: str) -> Method:
    """The method called ``name``.

    Raises
    ------
    ValueError
        If ``name`` is unknown; the message lists the known names.
    """
    try:
        return METHODS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(METHODS)}") from None


@dataclass
class TrainConfig:
    """What to train and how (the ``mergelab train`` options).

    Attributes
    ----------
    algo : str
        Method (:func:`method_names`), default the paper's ``sacd-lag-tm``.
    density : str or float
        ``"low"``, ``"medium"``, ``"high"`` (SPEC §1 presets) or a fixed rho in [0.5, 1].
    steps : int
        Environment steps (decisions) to train for, in total.
    seed : int
        Seeds the agent, the buffer, the warm-up actions and the episode seeds (>= 0).
    cost_limit : float, optional
        A fixed eta; excludes ``risk``.
    risk : float, optional
        Risk preference [%] for the fuzzy cost limit; default :data:`DEFAULT_RISK` when
        ``cost_limit`` is not given.
    epoch_steps : int
        Environment steps per CSV row.
    checkpoint_every : int
        Environment steps between checkpoints (one is always written at the end).
    threads : int
        ``torch.set_num_threads``; part of what makes a run reproducible.
    agent : dict
        Overrides of the method's hyperparameters (:class:`~mergelab.agents.SACDConfig`,
        :class:`~mergelab.agents.dqn.DQNConfig` or :class:`~mergelab.agents.ppo.PPOConfig` fields,
        e.g. ``hidden_sizes``, ``batch_size``), except those the method fixes (``Method.controlled``).
        A ``"shield"`` entry is moved to ``shield``.
    env : dict
        Overrides of the environment's config (e.g. ``{"controller": "highway"}``).
    shield : str
        ``"auto"`` (the method's own, default), or for the constraint-free baselines ``"none"``,
        ``"mpc"`` or ``"simple"`` (e.g. PPO with the shield the authors' PPO ignored).
    sacd : dict, optional
        Older name of ``agent`` (accepted, moved into ``agent``).
    """

    algo: str = "sacd-lag-tm"
    density: str | float = "medium"
    steps: int = 100_000
    seed: int = 0
    cost_limit: float | None = None
    risk: float | None = None
    epoch_steps: int = 1_000
    checkpoint_every: int = 10_000
    threads: int = 1
    agent: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    shield: str = "auto"
    sacd: dict | None = None
    risk_conditioned: bool = False

    def __post_init__(self) -> None:
        method = get_method(self.algo)  # raises ValueError listing the names
        if self.sacd is not None:
            if self.agent and dict(self.sacd) != dict(self.agent):
                raise ValueError("give agent overrides as agent=..., not both agent and sacd")
            self.agent, self.sacd = dict(self.sacd), None
        from mergelab.sim.env import DENSITY_PRESETS, validate_rho

        if isinstance(self.density, str):
            try:
                self.density = float(self.density)
            except ValueError:
                if self.density not in DENSITY_PRESETS:
                    raise ValueError(f"density={self.density!r}; expected one of {sorted(DENSITY_PRESETS)} "
                                     "or a number in [0.5, 1]") from None
        if not isinstance(self.density, str):
            self.density = validate_rho(self.density)
        for name in ("steps", "epoch_steps", "checkpoint_every", "threads"):
            _positive_int(name, getattr(self, name))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r}; expected an integer >= 0")
        if self.risk_conditioned:
            if not method.constrained:
                raise ValueError(f"risk_conditioned needs a constrained SACD method; {self.algo!r} is not "
                                 f"(use one of {[m for m, v in METHODS.items() if v.constrained]})")
            if self.cost_limit is not None or self.risk is not None:
                raise ValueError("risk_conditioned draws the risk preference per episode: give neither "
                                 f"cost_limit ({self.cost_limit!r}) nor risk ({self.risk!r})")
        if self.cost_limit is not None and self.risk is not None:
            raise ValueError(f"cost_limit={self.cost_limit!r} and risk={self.risk!r}: give one of them, not both")
        if self.cost_limit is not None:
            if not (isinstance(self.cost_limit, (int, float)) and math.isfinite(self.cost_limit)
                    and self.cost_limit >= 0):
                raise ValueError(f"cost_limit={self.cost_limit!r}; expected a finite number >= 0")
            self.cost_limit = float(self.cost_limit)
        else:
            self.risk = DEFAULT_RISK if self.risk is None else self.risk
            try:
                fuzzy.cost_limit(0.75, self.risk)
            except ValueError as err:
                raise ValueError(f"risk={self.risk!r}: {err}") from None
            self.risk = float(self.risk)
        self.agent, self.env = dict(self.agent), dict(self.env)
        if "shield" in self.agent:
            given = self.agent.pop("shield")
            if self.shield != "auto" and given != self.shield:
                raise ValueError(f"shield={self.shield!r} and --config shield={given!r}: give one")
            self.shield = "none" if given is None else given
        if self.shield not in SHIELD_CHOICES:
            raise ValueError(f"shield={self.shield!r}; expected one of {list(SHIELD_CHOICES)}")
        if self.shield != "auto" and not method.shield_optional:
            raise ValueError(f"shield={self.shield!r}: method {self.algo!r} fixes its shield "
                             f"({method.shield or 'none'}); only {[m for m, v in METHODS.items() if v.shield_optional]} "
                             "take a shield option")
        known = {f.name for f in fields(method.config_cls)} - set(method.controlled)
        bad = sorted(set(self.agent) - known)
        if bad:
            kind = "SACD" if method.config_cls is SACDConfig else method.label
            raise ValueError(f"unknown or preset-controlled {kind} option(s) {bad}; allowed: {sorted(known)}")
        self.agent_config()  # validates the values

    @property
    def method(self) -> Method:
        return get_method(self.algo)

    @property
    def preset(self) -> Method:
        """The method (older name)."""
        return self.method

    @property
    def shield_predictor(self) -> str | None:
        """The shield actually used: the method's own for ``"auto"``, else the chosen one (None: none)."""
        if self.shield == "auto":
            return self.method.shield
        return None if self.shield == "none" else self.shield

    def agent_config(self):
        """The agent's hyperparameters: the method's, the overrides, eta = the fixed limit (or a placeholder
        the trainer replaces before every update)."""
        return self.method.agent_config(**self.agent)

    sacd_config = agent_config

    def eta_rule(self) -> dict:
        """How eta is chosen, for ``config.json`` and the policy's metadata."""
        if self.risk_conditioned:
            return {"rule": "risk-conditioned", "risk": f"U{list(RISK_RANGE)} per episode",
                    "density": "each episode's rho (env.unwrapped.rho)",
                    "function": "mergelab.core.fuzzy.cost_limit(rho, risk)",
                    "input": "eta / 0.1 appended to the observation (mergelab.sim.conditioning.EtaObservation)"}
        if self.cost_limit is not None:
            return {"rule": "fixed", "eta": self.cost_limit}
        return {"rule": "fuzzy", "risk": self.risk, "density": "each episode's rho (env.unwrapped.rho)",
                "function": "mergelab.core.fuzzy.cost_limit(rho, risk)"}

    def conditioning(self) -> dict | None:
        """Arguments of the eta observation wrapper (None: the policy does not see eta)."""
        return {"risk_range": RISK_RANGE} if self.risk_conditioned else None

    def eta_for(self, rho: float) -> float:
        """eta of an episode of density ``rho``."""
        return self.cost_limit if self.cost_limit is not None else float(fuzzy.cost_limit(rho, self.risk))


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name}={value!r}; expected an integer >= 1")
    return int(value)


def parse_overrides(items: list[str] | None) -> tuple[dict, dict]:
    """``["hidden_sizes=32,32", "env.controller=highway"]`` -> ``(agent overrides, env overrides)``.

    Values are read as Python literals when they parse (``32,32`` is a tuple,
    ``1e-3`` a float, ``None``), else kept as strings. Keys are checked by
    :class:`TrainConfig`.

    Raises
    ------
    ValueError
        If an item is not ``key=value``.
    """
    sacd, env = {}, {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--config {item!r}; expected key=value (e.g. batch_size=64 or env.controller=highway)")
        try:
            value = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError):
            value = text.strip()
        if key.startswith("env."):
            env[key[4:]] = value
        else:
            sacd[key] = value
    return sacd, env


def episode_seed(seed: int, episode: int) -> int:
    """The environment seed of episode ``episode`` of a run seeded ``seed`` (deterministic, 32 bits)."""
    return int(np.random.SeedSequence([int(seed), int(episode)]).generate_state(1, dtype=np.uint32)[0])


def make_env(density, env_overrides: dict | None = None, shield: str | None = None,
             conditioning: dict | None = None):
    """The merge environment, wrapped in the action shield with predictor ``shield`` unless None,
    and in :class:`~mergelab.sim.conditioning.EtaObservation` with ``conditioning`` unless None.

    Raises
    ------
    ValueError
        If a shield is asked for and :mod:`mergelab.sim.shield` is not available.
    """
    import gymnasium as gym

    import mergelab  # noqa: F401  (registers the environment)

    env = gym.make(ENV_ID, config={"density": density, **(env_overrides or {})})
    if shield is not None:
        try:
            from mergelab.sim.shield import ShieldWrapper
        except ImportError as err:
            raise ValueError(f"shield={shield!r} needs mergelab.sim.shield.ShieldWrapper, which is not available "
                             f"({err})") from None
        env = ShieldWrapper(env, predictor=shield)
    if conditioning is not None:
        from mergelab.sim.conditioning import EtaObservation

        env = EtaObservation(env, **conditioning)
    return env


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


def _nanmean(values) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def _format(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))  # shortest round-trip text: a resumed run writes the same bytes


@dataclass
class TrainResult:
    """What :func:`train` returns: where the files are and the log (one dict per CSV row)."""

    out: Path | None
    env_steps: int
    episodes: int
    log: list[dict]
    wall_time: float

    @property
    def checkpoint(self) -> Path | None:
        return self.out / "checkpoint.pt" if self.out else None

    @property
    def policy(self) -> Path | None:
        return self.out / "policy.pt" if self.out else None


class Trainer:
    """Training state and loop; see the module docstring.

    Parameters
    ----------
    config : TrainConfig
    out : path-like, optional
        Directory for ``config.json``, ``log.csv``, ``checkpoint.pt`` and ``policy.pt``;
        ``None`` writes nothing (benchmarks, lessons).
    """

    def __init__(self, config: TrainConfig, out: str | os.PathLike | None = None):
        self.config = config
        self.method = self.preset = config.method
        if self.method.backend != "trainer":
            raise ValueError(f"algo={config.algo!r} is trained by make_trainer (backend {self.method.backend!r}), "
                             "not by Trainer")
        self.shield = config.shield_predictor
        self.out = Path(out) if out is not None else None
        self.env = make_env(config.density, config.env, self.shield, config.conditioning())
        torch.manual_seed(config.seed)
        np.random.seed(config.seed)
        random.seed(config.seed)
        self.agent = self.method.make_agent(self.env.observation_space, self.env.action_space,
                                            config.agent_config(), config.seed,
                                            risk_conditioned=config.risk_conditioned)
        self.buffer = self.agent.make_buffer(seed=config.seed + 1)
        self.rng = np.random.default_rng([config.seed, 7])  # warm-up actions
        self.env_steps = self.episodes = 0
        self.wall_time = 0.0
        self.log: list[dict] = []
        self.recent: deque[dict] = deque(maxlen=RECENT)
        self._reset_epoch()
        self._start_episode()

    # ------------------------------------------------------------ episodes
    def _start_episode(self) -> None:
        self.obs, info = self.env.reset(seed=episode_seed(self.config.seed, self.episodes))
        rho = float(self.env.unwrapped.rho)
        eta = info["eta"] if self.config.risk_conditioned else self.config.eta_for(rho)
        self.ep = {"raw": [], "return": 0.0, "cost": 0.0, "interventions": 0, "eta": eta, "rho": rho}

    def _reset_epoch(self) -> None:
        self.epoch = {"episodes": [], "updates": 0, "sums": dict.fromkeys(
            ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "entropy", "qc_mean"), 0.0)}

    def _buffer_eta(self) -> float:
        """Mean cost limit of the stored transitions (the running episode's before any is stored)."""
        n = len(self.buffer)
        return float(self.buffer.etas[:n].mean()) if n else self.ep["eta"]

    # ---------------------------------------------------------------- step
    def step(self) -> None:
        """One decision of Algorithm 2 (and its updates). Raises NonFiniteLossError on a bad loss."""
        cfg = self.agent.config
        obs = self.obs
        if self.env_steps < cfg.learning_starts:
            raw = int(self.rng.integers(self.agent.n_actions))
        else:
            raw = int(self.agent.act(obs))
        next_obs, reward, terminated, truncated, info = self.env.step(raw)
        shield = info.get("shield")
        executed = int(shield["executed"]) if shield else raw
        ep = self.ep
        ep["raw"].append(raw)
        ep["return"] += float(reward)
        ep["cost"] += float(info["cost"])
        ep["interventions"] += int(bool(shield) and shield["situation"] is not None)
        self.buffer.add(obs, executed, float(reward), float(info["cost"]), next_obs, terminated, truncated,
                        eta=ep["eta"])
        self.env_steps += 1
        if (self.env_steps >= cfg.learning_starts and len(self.buffer) > 0
                and self.env_steps % cfg.update_every == 0):
            for _ in range(cfg.gradient_steps):
                stats = self.agent.update(self.buffer.sample(cfg.batch_size, self.agent.device))
                self.epoch["updates"] += 1
                for k in self.epoch["sums"]:
                    self.epoch["sums"][k] += stats[k]
        if terminated or truncated:
            summary = {"return": ep["return"], "cost": ep["cost"], "success": bool(info["success"]),
                       "crash": bool(info["crashed"]), "interventions": ep["interventions"], "eta": ep["eta"],
                       "rho": ep["rho"], "length": len(ep["raw"])}
            self.epoch["episodes"].append(summary)
            self.recent.append(summary)
            self.episodes += 1
            self._start_episode()
        else:
            self.obs = next_obs

    def _log_row(self) -> dict:
        eps, n, s = self.epoch["episodes"], self.epoch["updates"], self.epoch["sums"]
        per = (lambda k: s[k] / n) if n else (lambda k: math.nan)
        row = {
            "env_steps": self.env_steps, "episodes": self.episodes,
            "return": _nanmean([e["return"] for e in eps]), "cost": _nanmean([e["cost"] for e in eps]),
            "success": _nanmean([e["success"] for e in eps]), "crash": _nanmean([e["crash"] for e in eps]),
            "lambda": self.agent.lambda_, "alpha": self.agent.alpha,
            "q_loss": (per("q1_loss") + per("q2_loss")) / 2, "cost_loss": per("cost_loss"),
            "policy_loss": per("policy_loss"), "alpha_loss": per("alpha_loss"), "entropy": per("entropy"),
            "interventions": _nanmean([e["interventions"] for e in eps]), "eta": self._buffer_eta(),
            "wall_time": self.wall_time, "qc": per("qc_mean"), "updates": self.agent.updates,
        }
        if isinstance(self.agent, DuelingDQN):  # one Q network: its loss is q1_loss
            row["q_loss"] = per("q1_loss")
        row.update(dict.fromkeys(self.method.absent, math.nan))
        self.log.append(row)
        self._reset_epoch()
        return row

    # ---------------------------------------------------------------- loop
    def run(self, until: int | None = None, quiet: bool = True) -> TrainResult:
        """Train until ``until`` environment steps in total (default ``config.steps``).

        Raises
        ------
        TrainingDiverged
            If a loss becomes non-finite; no checkpoint is written then, the last good one stays.
        """
        from tqdm.auto import tqdm

        until = self.config.steps if until is None else int(until)
        if until < self.env_steps:
            raise ValueError(f"steps={until} is below the {self.env_steps} steps already trained")
        cfg = self.config
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._write_csv_header_and_rows()
            self._write_config_json()
        bar = tqdm(total=until, initial=self.env_steps, unit="step", dynamic_ncols=True,
                   disable=quiet or not sys.stderr.isatty(), desc=self.preset.name)
        saved_at = None
        with deterministic_torch(cfg.threads):
            t0, w0 = time.perf_counter(), self.wall_time
            try:
                while self.env_steps < until:
                    episodes_before = self.episodes
                    try:
                        self.step()
                    except NonFiniteLossError as err:
                        where = (f"; the last good checkpoint {self.out / 'checkpoint.pt'} is kept"
                                 if self.out is not None and (self.out / "checkpoint.pt").exists() else "")
                        raise TrainingDiverged(f"training stopped at env step {self.env_steps}: {err}{where}") \
                            from err
                    self.wall_time = w0 + time.perf_counter() - t0
                    if self.env_steps % cfg.epoch_steps == 0:
                        self._append_csv(self._log_row())
                    if self.out is not None and self.env_steps % cfg.checkpoint_every == 0:
                        self.save()
                        saved_at = self.env_steps
                    bar.update(1)
                    if self.episodes != episodes_before:
                        r = list(self.recent)
                        bar.set_postfix(success=f"{_nanmean([e['success'] for e in r]):.2f}",
                                        cost=f"{_nanmean([e['cost'] for e in r]):.3f}",
                                        lam=f"{self.agent.lambda_:.3f}", refresh=False)
                if self.out is not None and saved_at != self.env_steps:
                    self.save()
            finally:
                bar.close()
        return TrainResult(self.out, self.env_steps, self.episodes, list(self.log), self.wall_time)

    # ------------------------------------------------------------ files
    def _write_csv_header_and_rows(self) -> None:
        write_log_csv(self.out, self.log)

    def _append_csv(self, row: dict) -> None:
        if self.out is not None:
            append_log_row(self.out, row)

    def provenance(self) -> dict:
        """Commit, date, machine, threads."""
        return provenance(self.config.threads)

    def _write_config_json(self) -> None:
        path = self.out / "config.json"
        history = config_segments(path, self.env_steps, self.config)
        doc = {"method": self.method.name, "label": self.method.label, "shield": self.shield,
               "train": asdict(self.config), "agent": asdict(self.agent.config), "eta_rule": self.config.eta_rule(),
               "obs_dim": self.agent.obs_dim, "n_actions": self.agent.n_actions,
               "episode_seeds": "numpy SeedSequence([seed, episode]).generate_state(1, uint32)",
               "log_columns": list(LOG_COLUMNS), **self.provenance(), "segments": history}
        if isinstance(self.agent, SACD):
            doc["sacd"] = doc["agent"]  # the key of the SACD-only harness, kept for readers of old runs
        ckpt.atomic_write_json(path, doc)

    def policy_file(self) -> dict:
        """The small ``policy.pt`` content: weights plus what is needed to run and trace them."""
        a = self.agent
        return {"kind": ckpt.POLICY_KIND, "method": self.method.name, "label": self.method.label,
                "shield": self.shield, "obs_dim": a.obs_dim, "n_actions": a.n_actions,
                "hidden_sizes": list(a.config.hidden_sizes), "policy": a.policy_state(),
                "eta_rule": self.config.eta_rule(), "density": str(self.config.density),
                "risk_conditioned": bool(self.config.risk_conditioned),
                "env": dict(self.config.env), "seed": self.config.seed, "env_steps": self.env_steps,
                "episodes": self.episodes, "wall_time": self.wall_time, "commit": ckpt.git_commit() or "",
                "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}

    def state(self) -> dict:
        """The full ``checkpoint.pt`` content."""
        buf = {k: (str(v) if v.dtype.kind in "US" else torch.from_numpy(np.array(v, copy=True)))
               for k, v in self.buffer.state_dict().items()}
        np_state = np.random.get_state()
        py_state = random.getstate()
        return {
            "kind": ckpt.CHECKPOINT_KIND, "method": self.method.name, "shield": self.shield,
            "train_config": json.dumps(asdict(self.config)),
            "agent": self.agent.state_dict(), "policy": self.agent.policy_state(), "buffer": buf,
            "counters": {"env_steps": self.env_steps, "episodes": self.episodes, "wall_time": self.wall_time},
            "episode": json.dumps({k: v for k, v in self.ep.items()}),
            "obs": torch.from_numpy(np.asarray(self.obs, dtype=np.float32).copy()),
            "epoch": json.dumps(self.epoch), "recent": json.dumps(list(self.recent)),
            "log": json.dumps(self.log),
            "rng": {"trainer": json.dumps(self.rng.bit_generator.state),
                    "numpy": json.dumps([np_state[0], np_state[1].tolist(), *np_state[2:]]),
                    "python": json.dumps([py_state[0], list(py_state[1]), py_state[2]]),
                    "torch": torch.get_rng_state()},
        }

    def save(self) -> None:
        """Write ``checkpoint.pt`` and ``policy.pt`` atomically."""
        ckpt.save(self.state(), self.out / "checkpoint.pt")
        ckpt.save(self.policy_file(), self.out / "policy.pt")

    @classmethod
    def resume(cls, out: str | os.PathLike, **changes) -> "Trainer":
        """A trainer continuing the run in ``out`` from its checkpoint.

        ``changes`` may set ``steps``, ``checkpoint_every`` (they do not change the result).

        Raises
        ------
        FileNotFoundError, ValueError
            If the checkpoint is missing, unreadable or of another kind, or a change is not allowed.
        """
        allowed = {"steps", "checkpoint_every"}
        bad = sorted(set(changes) - allowed)
        if bad:
            raise ValueError(f"cannot change {bad} when resuming; only {sorted(allowed)}")
        out = Path(out)
        state = ckpt.load(out / "checkpoint.pt", ckpt.CHECKPOINT_KIND)
        config = stored_config(state, **changes)
        if config.algo != state.get("method"):
            raise ValueError(f"{out / 'checkpoint.pt'} holds method {state.get('method')!r} but its "
                             f"configuration says {config.algo!r}")
        self = cls(config, out)
        self._load_state(state)
        return self

    def _load_state(self, state: dict) -> None:
        if state.get("method") != self.method.name:
            raise ValueError(f"checkpoint holds method {state.get('method')!r}; this trainer runs "
                             f"{self.method.name!r}")
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict({k: (np.array(v) if isinstance(v, str) else v.numpy())
                                     for k, v in state["buffer"].items()})
        c = state["counters"]
        self.env_steps, self.episodes, self.wall_time = int(c["env_steps"]), int(c["episodes"]), float(c["wall_time"])
        self.epoch = json.loads(state["epoch"])
        self.recent = deque(json.loads(state["recent"]), maxlen=RECENT)
        self.log = json.loads(state["log"])
        # re-create the running episode: its seed, then the raw actions taken so far
        ep = json.loads(state["episode"])
        self._start_episode()
        for a in ep["raw"]:
            self.obs, _, terminated, truncated, _ = self.env.step(a)
            if terminated or truncated:
                raise RuntimeError(f"replaying episode {self.episodes} ended early: is the environment deterministic?")
        if not np.array_equal(np.asarray(self.obs, dtype=np.float32), state["obs"].numpy()):
            raise RuntimeError(f"replaying episode {self.episodes} reached another state than the checkpoint's: "
                               "the environment is not deterministic given its seed and actions")
        self.ep = ep
        # RNG states last: the replay must not disturb them
        r = state["rng"]
        self.rng.bit_generator.state = json.loads(r["trainer"])
        name, keys, *rest = json.loads(r["numpy"])
        np.random.set_state((name, np.array(keys, dtype=np.uint32), *rest))
        version, internal, gauss = json.loads(r["python"])
        random.setstate((version, tuple(internal), gauss))
        torch.set_rng_state(r["torch"])


def write_log_csv(out: Path, log: list[dict]) -> None:
    """(Re)write ``out/log.csv`` from the rows in memory: a resumed run drops rows written after its checkpoint."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(LOG_COLUMNS)
    for row in log:
        w.writerow([_format(row[c]) for c in LOG_COLUMNS])
    ckpt.atomic_write_text(Path(out) / "log.csv", buf.getvalue())


def append_log_row(out: Path, row: dict) -> None:
    """Append one :data:`LOG_COLUMNS` row to ``out/log.csv``."""
    with open(Path(out) / "log.csv", "a", encoding="utf-8", newline="") as f:
        csv.writer(f, lineterminator="\n").writerow([_format(row[c]) for c in LOG_COLUMNS])
        f.flush()


def provenance(threads: int) -> dict:
    """Commit, date, machine, threads (for ``config.json`` and reports)."""
    return {"commit": ckpt.git_commit(), "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "cores": os.cpu_count(), "torch_threads": threads, "torch": torch.__version__,
            "python": platform.python_version(), "platform": platform.platform()}


def config_segments(path: Path, from_step: int, config: TrainConfig) -> list[dict]:
    """The ``segments`` of ``config.json`` at ``path`` (one per start or resume), plus the one starting now."""
    history = []
    if path.exists():
        try:
            history = json.loads(path.read_text()).get("segments", [])
        except (OSError, ValueError):
            history = []
    history.append({"from_step": from_step, "to_step": config.steps, "command": ckpt.invocation(),
                    **provenance(config.threads)})
    return history


def stored_config(state: dict, **changes) -> TrainConfig:
    """The :class:`TrainConfig` stored in a checkpoint, with ``changes`` (``steps``, ``checkpoint_every``) applied."""
    stored = json.loads(state["train_config"])
    stored.update({k: v for k, v in changes.items() if v is not None})
    if stored.get("sacd") is not None and "agent" not in stored:  # written before the methods registry
        stored["agent"] = stored["sacd"]
    stored["sacd"] = None
    stored["agent"] = {k: tuple(v) if isinstance(v, list) else v for k, v in stored.get("agent", {}).items()}
    return TrainConfig(**stored)


def make_trainer(config: TrainConfig, out: str | os.PathLike | None = None):
    """The trainer of ``config.algo``'s backend: :class:`Trainer`, or PPO's
    :class:`~mergelab.run.baselines_ppo.PPOTrainer` (needs stable-baselines3)."""
    if config.method.backend == "sb3":
        from mergelab.run.baselines_ppo import PPOTrainer

        return PPOTrainer(config, out)
    return Trainer(config, out)


def resume_trainer(out: str | os.PathLike, **changes):
    """The trainer continuing the run in ``out`` (any method), see :meth:`Trainer.resume`."""
    state = ckpt.load(Path(out) / "checkpoint.pt", ckpt.CHECKPOINT_KIND)
    method = get_method(state.get("method"))
    if method.backend == "sb3":
        from mergelab.run.baselines_ppo import PPOTrainer

        return PPOTrainer.resume(out, **changes)
    return Trainer.resume(out, **changes)


def train(config: TrainConfig, out: str | os.PathLike | None = None, quiet: bool = True) -> TrainResult:
    """Train from scratch; see :class:`Trainer`. Refuses an ``out`` that already holds a checkpoint.

    Raises
    ------
    ValueError
        If ``out`` already holds ``checkpoint.pt`` (use :func:`resume`).
    TrainingDiverged
        On a non-finite loss.
    """
    if out is not None and (Path(out) / "checkpoint.pt").exists():
        raise ValueError(f"{Path(out) / 'checkpoint.pt'} exists; resume it (--resume {out}) or choose another --out")
    return make_trainer(config, out).run(quiet=quiet)


def resume(out: str | os.PathLike, steps: int | None = None, quiet: bool = True,
           checkpoint_every: int | None = None) -> TrainResult:
    """Continue the run in ``out`` from its last checkpoint up to ``steps`` (default: its configured steps)."""
    return resume_trainer(out, steps=steps, checkpoint_every=checkpoint_every).run(quiet=quiet)


__all__ = ["LOG_COLUMNS", "METHODS", "Method", "TrainConfig", "TrainResult", "Trainer", "TrainingDiverged",
           "episode_seed", "get_method", "make_env", "make_trainer", "method_names", "parse_overrides",
           "preset_names", "resume", "resume_trainer", "stored_config", "train"]
