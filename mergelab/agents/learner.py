"""What the training harness asks of a learner: act, learn, report, save and load.

:class:`~mergelab.agents.sacd.SACD` (and its risk-conditioned variant),
:class:`~mergelab.agents.dqn.DuelingDQN` and the adapter around Stable-Baselines3's PPO
(:class:`mergelab.training.sb3_ppo.SB3PPO`) all have this interface, so the harness trains,
logs, checkpoints and evaluates each the same way and never asks a learner what it is. A
learner reports only the log columns it has (DuelingDQN has no temperature and no
multiplier); the method registry (:mod:`mergelab.training.methods`) names the columns a
method lacks.

An off-policy learner (SACD, Dueling DQN) also makes its replay buffer and names its torch
device (:class:`OffPolicyLearner`); its config holds the loop's settings (``learning_starts``,
``update_every``, ``gradient_steps``, ``batch_size``, ``stored_action``).
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Learner(Protocol):
    """The learner of one training run.

    Attributes
    ----------
    config : dataclass
        Its hyperparameters (written to ``config.json``).
    obs_dim, n_actions : int
        The sizes of its input and of its discrete action set.
    """

    config: Any
    obs_dim: int
    n_actions: int

    def act(self, obs: np.ndarray, greedy: bool = False) -> int:
        """The action for one observation: exploring while training, the greedy one when ``greedy``."""

    def update(self, batch: Any) -> dict[str, float]:
        """Learn from ``batch`` (a replay minibatch; PPO: its collected rollout); the statistics of the step.

        Raises :class:`~mergelab.agents.sacd.NonFiniteLossError` on a NaN or infinite loss."""

    def end_episode(self, cost: float, eta: float) -> None:
        """A training episode ended with undiscounted ``cost`` under the cost limit ``eta``."""

    def stats(self, mean: Callable[[str], float]) -> dict[str, float]:
        """Its log columns for an epoch; ``mean(key)`` is the epoch's mean of an :meth:`update` statistic."""

    def state_dict(self) -> dict:
        """Everything needed to continue exactly (tensors and plain data only)."""

    def load_state_dict(self, state: dict) -> None:
        """Continue from :meth:`state_dict`."""

    def policy_state(self) -> dict:
        """The policy alone, for ``policy.pt``: ``obs_dim``, ``n_actions``, ``hidden_sizes`` and the weights."""


@runtime_checkable
class OffPolicyLearner(Learner, Protocol):
    """A learner that learns from a replay buffer of its own making."""

    device: Any

    def make_buffer(self, seed: int | None = None) -> Any:
        """Its replay buffer (:class:`~mergelab.agents.replay.NStepReplayBuffer`)."""


__all__ = ["Learner", "OffPolicyLearner"]
