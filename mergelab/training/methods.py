"""The one registry of methods: what ``train``, ``evaluate``, ``sweep``, ``render`` and the CLI can name.

Each trainable method of the comparison (paper §VI) is one :class:`Method`: its learner, the
switches it fixes in the learner's hyperparameters, its default shield, and the loop that trains
it. Every SACD variant is the same learner with three switches: the constraint (cost critic +
Lagrange multiplier, or learning from reward - cost), the shield and its predictor, and the n of
the n-step targets (docs/modelling.md#methods):

===================  ===============  ===========  ======  ===
name                 label            constrained  shield  n
===================  ===============  ===========  ======  ===
``sacd``             SACD             no           none    1
``sacd-lag``         SACD-λ           yes          none    1
``sacd-lag-m``       SACD-λ-M         yes          mpc     1
``sacd-lag-tm``      SACD-λ-TM        yes          mpc     3
``sacd-lag-simple``  SACD-λ-Simple    yes          simple  3
``dueling-dqn``      Dueling DQN      (r - c)      none    1
``ppo``              PPO              (r - c)      none    -
===================  ===============  ===========  ======  ===

SACD-λ-TM is the paper's method. SACD-λ-Simple uses n = 3: the paper sets it beside SACD-λ-TM to
isolate the predictor ("the effects of MPC in the ASM"), so only the predictor differs between the
two. Dueling DQN and Stable-Baselines3's PPO learn from reward - cost, without a shield by default.

Every learner has the interface of :class:`mergelab.agents.learner.Learner`, so the harness
trains each without asking what it is. :data:`AGENTS`, beside the methods, are the policies that
are evaluated without training: the Lattice planner (Werling et al.), the gap-aligning driver and
two trivial drivers.

Names are imported on first use (``"module:Class"``), so that naming the methods (the CLI's
help) does not load torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import import_module
from types import MappingProxyType
from typing import Any, Callable, Mapping

from mergelab.sim.shield_names import PREDICTORS

SACD, RISK_SACD, DUELING_DQN, SB3_PPO = ("mergelab.agents.sacd:SACD", "mergelab.agents.risk:RiskConditionedSACD",
                                         "mergelab.agents.dqn:DuelingDQN", "mergelab.training.sb3_ppo:SB3PPO")
"""The learners."""
SACD_CONFIG, DQN_CONFIG, PPO_CONFIG = ("mergelab.agents.sacd_config:SACDConfig", "mergelab.agents.dqn:DQNConfig",
                                       "mergelab.agents.ppo:PPOConfig")
"""Their hyperparameter dataclasses."""
OFF_POLICY, ON_POLICY = "mergelab.training.offpolicy:OffPolicyTrainer", "mergelab.training.sb3_ppo:PPOTrainer"
"""The two loops of the harness: one decision at a time into a replay buffer, or SB3's rollouts."""

_NOT_SACD = ("lambda", "alpha", "cost_loss", "alpha_loss", "qc")


def imported(path: str) -> Any:
    """The object a ``"module:Name"`` path names."""
    module, _, name = path.partition(":")
    return getattr(import_module(module), name)


@dataclass(frozen=True)
class Method:
    """One trainable method of the comparison.

    Attributes
    ----------
    name, label : str
        Command-line name and the paper's name (tables, plots).
    learner : str
        ``"module:Class"`` of the learner (:class:`~mergelab.agents.learner.Learner`).
    config : str
        ``"module:Class"`` of the learner's hyperparameter dataclass (``--config KEY=VALUE`` sets
        its fields).
    switches : mapping
        The hyperparameters the method fixes (e.g. ``constrained``, ``n_step``): not settable by
        ``--config``.
    shield : str or None
        The method's own shield (None: no shield).
    description : str
        One line for ``--help`` and lessons.
    trainer : str
        ``"module:Class"`` of the harness loop that trains it (:data:`OFF_POLICY` or :data:`ON_POLICY`).
    conditioned_learner : str or None
        The learner of a risk-conditioned run (one policy for every user); None: the method has none.
    shield_optional : bool
        Whether a shield may be added (the constraint-free baselines only; a SACD method *is* its
        shield choice).
    absent : tuple of str
        Log columns the method has no value for (written as ``nan``).
    """

    name: str
    label: str
    learner: str
    config: str
    switches: Mapping[str, Any]
    shield: str | None
    description: str
    trainer: str = OFF_POLICY
    conditioned_learner: str | None = None
    shield_optional: bool = False
    absent: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.shield is not None and self.shield not in PREDICTORS:
            raise ValueError(f"shield={self.shield!r}; expected None or one of {list(PREDICTORS)}")
        object.__setattr__(self, "switches", MappingProxyType(dict(self.switches)))

    @property
    def constrained(self) -> bool:
        """Cost critic and Lagrange multiplier (True), or learning on reward - cost."""
        return bool(self.switches.get("constrained", False))

    @property
    def controlled(self) -> tuple[str, ...]:
        """The hyperparameters the method fixes (its switches' names)."""
        return tuple(self.switches)

    @property
    def config_cls(self) -> type:
        """The learner's hyperparameter dataclass."""
        return imported(self.config)

    def learner_cls(self, risk_conditioned: bool = False) -> type:
        """The learner's class (the risk-conditioned one for ``risk_conditioned``).

        Raises
        ------
        ValueError
            If the method has no risk-conditioned learner.
        """
        if not risk_conditioned:
            return imported(self.learner)
        if self.conditioned_learner is None:
            raise ValueError(f"method {self.name!r} has no risk-conditioned learner")
        return imported(self.conditioned_learner)

    @property
    def trainer_cls(self) -> type:
        """The harness loop that trains the method."""
        return imported(self.trainer)

    def agent_config(self, **overrides):
        """The learner's hyperparameters: the method's switches, then ``overrides``.

        Raises
        ------
        ValueError
            If an override contradicts a switch (e.g. ``n_step=1`` for SACD-λ-TM).
        """
        for key, value in overrides.items():
            if key in self.switches and value != self.switches[key]:
                raise ValueError(f"{key}={value!r} contradicts method {self.name!r} ({key}={self.switches[key]!r})")
        return self.config_cls(**{**overrides, **self.switches})


def _sacd(name: str, label: str, constrained: bool, shield: str | None, n_step: int, description: str) -> Method:
    return Method(name, label, SACD, SACD_CONFIG, {"constrained": constrained, "n_step": n_step}, shield,
                  description, conditioned_learner=RISK_SACD if constrained else None)


METHODS: dict[str, Method] = {m.name: m for m in (
    _sacd("sacd", "SACD", False, None, 1, "SAC-Discrete on reward - cost, no constraint, no shield"),
    _sacd("sacd-lag", "SACD-λ", True, None, 1, "Lagrangian SACD (cost critic + multiplier), no shield"),
    _sacd("sacd-lag-m", "SACD-λ-M", True, "mpc", 1, "Lagrangian SACD with the MPC-predictor shield, n = 1"),
    _sacd("sacd-lag-tm", "SACD-λ-TM", True, "mpc", 3,
          "the paper's method: Lagrangian SACD, MPC-predictor shield, 3-step targets"),
    _sacd("sacd-lag-simple", "SACD-λ-Simple", True, "simple", 3,
          "SACD-λ-TM with the simple (constant-velocity) predictor in the shield"),
    Method("dueling-dqn", "Dueling DQN", DUELING_DQN, DQN_CONFIG, {"n_step": 1}, None,
           "Dueling double DQN on reward - cost, epsilon-greedy, no shield (paper baseline)",
           shield_optional=True, absent=(*_NOT_SACD, "policy_loss", "entropy")),
    Method("ppo", "PPO", SB3_PPO, PPO_CONFIG, {}, None,
           "Stable-Baselines3 PPO on reward - cost, no shield (paper baseline)", trainer=ON_POLICY,
           shield_optional=True, absent=_NOT_SACD),
)}
"""Every trainable method: the SACD variants in the paper's order, then the constraint-free baselines."""


def method_names() -> list[str]:
    """The trainable methods' names (SACD variants first, in the paper's order)."""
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
"""Policies that are evaluated, rendered and tabulated without training (no learner, no switches)."""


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



def sacd_methods() -> list[str]:
    """The methods whose learner is SACD (the two-core collection and the update benchmark take only these)."""
    return [m.name for m in METHODS.values() if m.learner == SACD]

__all__ = ["sacd_methods", "AGENTS", "Agent", "METHODS", "Method", "get_method", "imported", "make_agent_policy", "method_names"]
