"""What to train and how: :class:`TrainConfig`, the options of ``mergelab train``.

Validated when made, so a bad value is refused (with its name, its value and what was
expected) before any file is written or any environment is built.
"""

from __future__ import annotations

import ast
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from mergelab.core.checks import check_integer
from mergelab.core.eta import CostLimitRule
from mergelab.training.methods import METHODS, SACD, Method, get_method, sacd_methods
from mergelab.sim.density import parse_density
from mergelab.sim.shield_names import SHIELDS
from mergelab.training.seeds import SEED_BOUND

MAX_STEPS = 10**9
"""Largest training budget accepted (a billion decisions: years on one core)."""
RISK_RANGE = (0.0, 100.0)
"""Risk preferences [%] a risk-conditioned policy is trained over (drawn uniformly per episode)."""
SHIELD_CHOICES = ("auto", "none", *SHIELDS)
"""``TrainConfig.shield``: the method's own (``auto``), none, or a shield by name."""
COLLECT_MODES = ("sync", "async")
"""``TrainConfig.collect``: the paper's loop (``sync``) or an actor process beside the learner (``async``)."""


@dataclass
class TrainConfig:
    """What to train and how.

    Attributes
    ----------
    algo : str
        Method (:func:`~mergelab.training.methods.method_names`), default the paper's ``sacd-lag-tm``.
    density : str or float
        ``"low"``, ``"medium"``, ``"high"`` (see :func:`~mergelab.sim.density.parse_density`) or a rho.
    steps : int
        Environment steps (decisions) to train for, in total.
    seed : int
        Seeds the agent, the buffer, the warm-up actions and the episode seeds (>= 0).
    cost_limit : float, optional
        A fixed eta; excludes ``risk``.
    risk : float, optional
        Risk preference [%] for the fuzzy cost limit of each episode's density; a neutral user (50 %)
        when neither is given.
    epoch_steps : int
        Environment steps per CSV row.
    checkpoint_every : int
        Environment steps between checkpoints (one is always written at the end).
    threads : int
        ``torch.set_num_threads``; part of what makes a run reproducible.
    agent : dict
        Overrides of the method's hyperparameters (its ``config_cls`` fields), except those the
        method fixes (``Method.controlled``). A ``"shield"`` entry is moved to ``shield``.
    env : dict
        Overrides of the environment's config (e.g. ``{"controller": "highway"}``).
    shield : str
        ``"auto"`` (the method's own); a shielded SACD method may swap its shield for another one (e.g.
        SACD-λ-TM with the horizon shield); the constraint-free baselines take ``"none"`` or any shield.
    risk_conditioned : bool
        One policy for every user: eta is part of the input, risk drawn per episode (constrained SACD only).
    eval_every : int
        Greedy evaluation every this many environment steps (0: never), into ``eval_log.csv``.
    eval_episodes : int
        Episodes per evaluation during training.
    collect : str
        ``"sync"`` (default, the paper's loop: act, step, store, update, one after the other) or
        ``"async"`` (SACD methods: an actor process collects each block of ``block_steps`` steps with
        the weights the learner had one block earlier, while the learner updates on the blocks before;
        :mod:`mergelab.training.async_offpolicy`). Same updates per step; not the paper's loop.
    block_steps : int
        Environment steps per block of the ``async`` collection *(ours: 100; see
        docs/modelling.md#two-core-collection)*.
    until_pass : bool
        Stop at the first confirmed pass of the pass mark (:mod:`mergelab.training.passmark`), with
        ``steps`` as the cap.
    pass_every : int
        Environment steps between checks of the pass mark.
    pass_episodes : int
        Fresh scenes of one check (the pass mark's 100).
    pass_confirm_episodes : int
        Further fresh scenes that confirm a check that passed (the pass mark's 400).
    pass_verdict_lag : int
        ``async`` only: environment steps after a check at which the learner reads its verdict (waiting
        for it if it is not in yet); the evaluations run in their own processes meanwhile. A ``sync``
        run evaluates at once, in the loop.
    pass_stop_early : bool
        Stop a check (or a confirmation) at the first chunk of scenes after which it can no longer pass:
        its failures or collisions so far exceed what the pass mark allows of all its scenes
        (:meth:`~mergelab.training.passmark.PassMark.ruled_out`). The verdict is the one every scene would
        give, so the run stops at the same step; only the failed checks cost less. False evaluates every
        scene of every check.
    pass_chunk_episodes : int
        Scenes per evaluation chunk of a check: the unit an evaluation process takes, each chunk in a fresh
        environment, and the unit after which ``pass_stop_early`` looks. Smaller chunks stop a failed check
        sooner; they cannot change a verdict, only what a failed check costs.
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
    risk_conditioned: bool = False
    eval_every: int = 0
    eval_episodes: int = 20
    collect: str = "sync"
    block_steps: int = 100
    until_pass: bool = False
    pass_every: int = 2_500
    pass_episodes: int = 100
    pass_confirm_episodes: int = 400
    pass_verdict_lag: int = 1_000
    pass_stop_early: bool = True
    pass_chunk_episodes: int = 50

    def __post_init__(self) -> None:
        method = get_method(self.algo)  # raises ValueError listing the names
        self.density = parse_density(self.density)
        self._check_counts()
        self._check_collect(method)
        self._check_cost_limit(method)
        self._check_shield(method)
        self._check_agent(method)

    def _check_counts(self) -> None:
        for name in ("steps", "epoch_steps", "checkpoint_every", "eval_episodes"):
            setattr(self, name, check_integer(name, getattr(self, name), 1, MAX_STEPS,
                                              expected=f"an integer >= 1 and <= {MAX_STEPS}"))
        self.threads = check_integer("threads", self.threads, 1, 1024, expected="an integer >= 1 and <= 1024")
        self.seed = check_integer("seed", self.seed, 0, SEED_BOUND - 1, expected="an integer in [0, 2**32)")
        self.eval_every = check_integer("eval_every", self.eval_every, 0, MAX_STEPS,
                                        expected="an integer >= 0 (0: no evaluation)")
        if not isinstance(self.risk_conditioned, (bool, np.bool_)):
            raise ValueError(f"risk_conditioned={self.risk_conditioned!r}; expected True or False")
        self.risk_conditioned = bool(self.risk_conditioned)

    def _check_collect(self, method: Method) -> None:
        if self.collect not in COLLECT_MODES:
            raise ValueError(f"collect={self.collect!r}; expected one of {list(COLLECT_MODES)}")
        if self.collect == "async" and method.learner != SACD:
            raise ValueError(f"collect='async' needs a SACD method ({', '.join(sacd_methods())}); {self.algo!r} "
                             "collects synchronously only")
        for name in ("block_steps", "pass_every", "pass_episodes", "pass_confirm_episodes", "pass_verdict_lag",
                     "pass_chunk_episodes"):
            setattr(self, name, check_integer(name, getattr(self, name), 1, MAX_STEPS,
                                              expected=f"an integer >= 1 and <= {MAX_STEPS}"))
        for name in ("until_pass", "pass_stop_early"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name}={getattr(self, name)!r}; expected True or False")
            setattr(self, name, bool(getattr(self, name)))

    def _check_cost_limit(self, method: Method) -> None:
        if self.risk_conditioned:
            if not method.constrained:
                raise ValueError(f"risk_conditioned needs a constrained SACD method; {self.algo!r} is not "
                                 f"(use one of {[m for m, v in METHODS.items() if v.constrained]})")
            if self.cost_limit is not None or self.risk is not None:
                raise ValueError("risk_conditioned draws the risk preference per episode: give neither "
                                 f"cost_limit ({self.cost_limit!r}) nor risk ({self.risk!r})")
            return
        rule = CostLimitRule(self.cost_limit, self.risk)  # validates both
        self.cost_limit, self.risk = rule.cost_limit, rule.risk

    def _check_shield(self, method: Method) -> None:
        self.agent, self.env = dict(self.agent), dict(self.env)
        if "shield" in self.agent:
            given = self.agent.pop("shield")
            given = "none" if given is None else given
            if self.shield != "auto" and given != self.shield:
                raise ValueError(f"shield={self.shield!r} and --config shield={given!r}: give one")
            self.shield = given
        if self.shield not in SHIELD_CHOICES:
            raise ValueError(f"shield={self.shield!r}; expected one of {list(SHIELD_CHOICES)}")
        swap = method.shield is not None and self.shield in SHIELDS  # a shielded method with another shield
        if self.shield != "auto" and not method.shield_optional and not swap:
            raise ValueError(f"shield={self.shield!r}: method {self.algo!r} fixes its shield "
                             f"({method.shield or 'none'}); a shielded SACD method may swap it for another "
                             f"({', '.join(SHIELDS)}), and only {[m for m, v in METHODS.items() if v.shield_optional]} "
                             "take any shield option")

    def _check_agent(self, method: Method) -> None:
        known = {f.name for f in fields(method.config_cls)} - set(method.controlled)
        bad = sorted(set(self.agent) - known)
        if bad:
            raise ValueError(f"unknown or method-controlled {method.label} option(s) {bad}; "
                             f"allowed: {sorted(known)}")
        try:
            self.agent_config()
        except TypeError as err:  # a value of the wrong type deep inside a dataclass
            raise ValueError(f"{method.label} options {self.agent}: {err}") from None
        from mergelab.sim.env import OnRampMergeEnv

        OnRampMergeEnv(config={"density": self.density, **self.env}).close()  # validates every env key

    @property
    def method(self) -> Method:
        return get_method(self.algo)

    @property
    def shield_name(self) -> str | None:
        """The shield actually used: the method's own for ``"auto"``, else the chosen one (None: none)."""
        if self.shield == "auto":
            return self.method.shield
        return None if self.shield == "none" else self.shield

    def agent_config(self):
        """The agent's hyperparameters: the method's, with the overrides."""
        return self.method.agent_config(**self.agent)

    def cost_limit_rule(self) -> CostLimitRule | None:
        """The rule of each episode's eta (None for a risk-conditioned run: the observation carries it)."""
        return None if self.risk_conditioned else CostLimitRule(self.cost_limit, self.risk)

    def eta_rule(self) -> dict:
        """How eta is chosen, for ``config.json`` and the policy's metadata."""
        if self.risk_conditioned:
            return {"rule": "risk-conditioned", "risk": f"U{list(RISK_RANGE)} per episode",
                    "density": "each episode's rho", "function": "mergelab.core.fuzzy.cost_limit(rho, risk)",
                    "input": "eta / 0.1 appended to the observation (mergelab.sim.eta_observation.EtaObservation)"}
        return self.cost_limit_rule().describe()

    def collection(self) -> str:
        """How the run collects its data, for ``config.json``."""
        if self.collect == "sync":
            return "sync: act, step, store and update one after the other in one process (the paper's loop)"
        return (f"async: an actor process collects block k (steps [{self.block_steps}k, {self.block_steps}(k+1))) "
                "with the policy the learner had when it began block k-1, while the learner stores and updates "
                "on block k-1; the same updates per step as sync, the data lagging one block")

    def conditioning(self) -> dict | None:
        """Arguments of the eta observation wrapper (None: the policy does not see eta)."""
        return {"risk_range": RISK_RANGE} if self.risk_conditioned else None


def parse_overrides(items: list[str] | None) -> tuple[dict, dict]:
    """``["hidden_sizes=32,32", "env.controller=highway"]`` -> ``(agent overrides, env overrides)``.

    Values are read as Python literals when they parse (``32,32`` is a tuple, ``1e-3`` a float,
    ``None``), else kept as strings. Keys are checked by :class:`TrainConfig`.

    Raises
    ------
    ValueError
        If an item is not ``key=value``.
    """
    agent, env = {}, {}
    for item in items or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--config {item!r}; expected key=value (e.g. batch_size=64 or env.controller=highway)")
        try:
            value = ast.literal_eval(text.strip())
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            value = text.strip()
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"--config {item!r}; expected a finite number")
        (env if key.startswith("env.") else agent)[key[4:] if key.startswith("env.") else key] = value
    return agent, env


RETIRED_AGENT_OPTIONS = ("fused_update",)
"""Agent options that older runs may have set and that no longer exist; a resumed run drops them
(``fused_update`` chose between two forms of the same SACD update, which now has one)."""


def stored_config(state: dict, path: Path, **changes) -> TrainConfig:
    """The :class:`TrainConfig` of a checkpoint, with ``changes`` (``steps``, ``checkpoint_every``) applied.

    Raises
    ------
    ValueError
        If the stored configuration is missing, not JSON, or has keys this version does not know.
    """
    try:
        stored = json.loads(state["train_config"])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{path} holds no readable training configuration (train_config)") from None
    if not isinstance(stored, dict):
        raise ValueError(f"{path}: train_config is {type(stored).__name__}; expected a JSON object")
    unknown = sorted(set(stored) - {f.name for f in fields(TrainConfig)})
    if unknown:
        raise ValueError(f"{path}: unknown training configuration key(s) {unknown}; it was written by another "
                         "version of mergelab")
    stored.update({k: v for k, v in changes.items() if v is not None})
    stored["agent"] = {k: tuple(v) if isinstance(v, list) else v for k, v in dict(stored.get("agent", {})).items()
                       if k not in RETIRED_AGENT_OPTIONS}
    return TrainConfig(**stored)
