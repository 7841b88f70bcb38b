"""The one registry of methods: what ``train``, ``evaluate``, ``sweep``, ``render`` and the CLI can name.

Two kinds of entries:

* :data:`METHODS`, the *trainable* methods of the comparison (paper §VI): the
  SACD presets of :mod:`mergelab.agents.presets` (SACD, SACD-λ, SACD-λ-M,
  SACD-λ-TM, SACD-λ-Simple), Dueling DQN and PPO. Each names the trainer that
  runs it (``"offpolicy"`` for the replay-buffer learners, ``"ppo"`` for
  Stable-Baselines3's PPO), its hyperparameter dataclass, its own shield and
  the fields the method fixes;
* :data:`AGENTS`, the policies that are evaluated without training: the Lattice
  planner (Werling et al.), the gap-aligning driver and two trivial drivers.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from typing import Callable

from mergelab.agents.presets import PRESETS

SACD_CONFIG, DQN_CONFIG, PPO_CONFIG = ("mergelab.agents.sacd_config:SACDConfig", "mergelab.agents.dqn:DQNConfig",
                                       "mergelab.agents.ppo:PPOConfig")

_NOT_SACD = ("lambda", "alpha", "cost_loss", "alpha_loss", "qc")


@dataclass(frozen=True)
class Method:
    """One trainable method of the comparison, as the harness sees it.

    Attributes
    ----------
    name, label : str
        Command-line name and the paper's name (tables, plots).
    trainer : str
        ``"offpolicy"`` (SACD presets, Dueling DQN: :class:`~mergelab.training.offpolicy.OffPolicyTrainer`)
        or ``"ppo"`` (:class:`~mergelab.training.sb3_ppo.PPOTrainer`).
    config : str
        ``"module:Class"`` of the agent's hyperparameter dataclass (``--config KEY=VALUE`` sets its
        fields); imported on first use (:attr:`config_cls`), so that naming the methods (the CLI's
        help) does not load torch.
    shield : str or None
        The method's own shield (None: no shield).
    controlled : tuple of str
        Fields of ``config_cls`` fixed by the method (not settable by ``--config``).
    description : str
        One line for ``--help`` and lessons.
    constrained : bool
        Cost critic and Lagrange multiplier (True), or learning on reward - cost.
    shield_optional : bool
        Whether a shield may be added (the constraint-free baselines only; a SACD preset *is* its
        shield choice).
    absent : tuple of str
        Log columns the method has no value for (written as ``nan``).
    """

    name: str
    label: str
    trainer: str
    config: str
    shield: str | None
    controlled: tuple[str, ...]
    description: str
    constrained: bool = False
    shield_optional: bool = False
    absent: tuple[str, ...] = ()

    @property
    def config_cls(self) -> type:
        """The agent's hyperparameter dataclass."""
        module, _, name = self.config.partition(":")
        return getattr(import_module(module), name)

    def agent_config(self, **overrides):
        """The agent's hyperparameters: the method's fixed fields, then ``overrides``."""
        if self.name in PRESETS:
            return PRESETS[self.name].sacd_config(**overrides)
        if self.config == DQN_CONFIG:
            return self.config_cls(n_step=1, **overrides)
        return self.config_cls(**overrides)


METHODS: dict[str, Method] = {
    **{p.name: Method(p.name, p.label, "offpolicy", SACD_CONFIG, p.shield, ("constrained", "n_step"),
                      p.description, constrained=p.constrained)
       for p in PRESETS.values()},
    "dueling-dqn": Method("dueling-dqn", "Dueling DQN", "offpolicy", DQN_CONFIG, None, ("n_step",),
                          "Dueling double DQN on reward - cost, epsilon-greedy, no shield (paper baseline)",
                          shield_optional=True, absent=(*_NOT_SACD, "policy_loss", "entropy")),
    "ppo": Method("ppo", "PPO", "ppo", PPO_CONFIG, None, (),
                  "Stable-Baselines3 PPO on reward - cost, no shield (paper baseline)",
                  shield_optional=True, absent=_NOT_SACD),
}
"""Every trainable method: the SACD presets in the paper's order, then the constraint-free baselines."""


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


@dataclass(frozen=True)
class Agent:
    """A policy evaluated without training: ``make(seed)`` returns ``policy(unwrapped_env) -> action``."""

    name: str
    label: str
    description: str
    make: Callable


def _lattice(seed: int):
    from mergelab.agents.lattice import lattice_policy

    return lattice_policy()


def _gap(seed: int):
    from mergelab.agents.policies import GapMergePolicy

    return GapMergePolicy()


def _idle(seed: int):
    from mergelab.agents.policies import always
    from mergelab.core import actions as A

    return always(A.IDLE)


def _random(seed: int):
    from mergelab.agents.policies import random_policy

    return random_policy(seed)


AGENTS: dict[str, Agent] = {
    "lattice": Agent("lattice", "Lattice", "Frenet lattice planner tracked by the MPC (paper baseline)", _lattice),
    "gap": Agent("gap", "gap driver", "hand-written driver that aligns with a gap and merges", _gap),
    "idle": Agent("idle", "always IDLE", "keeps lane and speed", _idle),
    "random": Agent("random", "random", "uniformly random actions (seeded)", _random),
}
"""Policies that are evaluated, rendered and tabulated without training."""


def make_agent_policy(name: str, seed: int = 0) -> Callable:
    """The policy of agent ``name`` (:data:`AGENTS`).

    Raises
    ------
    ValueError
        If ``name`` is unknown; the message lists the known names.
    """
    if name not in AGENTS:
        raise ValueError(f"agent={name!r}; expected one of {list(AGENTS)}")
    return AGENTS[name].make(int(seed))
