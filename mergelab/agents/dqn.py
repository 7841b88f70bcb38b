"""Dueling DQN (Wang et al. 2016), the paper's value-based baseline, trained on reward − cost.

The network splits into a state value ``V(s)`` and action advantages ``A(s, a)``,
recombined as ``Q(s, a) = V(s) + A(s, a) - mean_a' A(s, a')`` (the mean makes the
split identifiable). Targets use a target network, updated by Polyak averaging,
and (by default) the double-DQN rule of Wang et al.: the online network picks
the next action, the target network values it,

``y = (R - C) + discount (1 - done) Q_targ(s', argmax_a Q(s', a))``,

with ``(R, C, discount, done)`` the n-step sums of :class:`~mergelab.agents.replay.NStepReplayBuffer`
(n = 1 by default). Exploration is epsilon-greedy with a linear schedule over the
agent's own count of exploratory ``act`` calls (one per environment step), so a
resumed run continues the schedule exactly.

The agent is a :class:`~mergelab.agents.learner.OffPolicyLearner`, as
:class:`~mergelab.agents.sacd.SACD` is (``act``, ``update``, ``end_episode``, ``stats``,
``make_buffer``, ``state_dict``, ``policy_state``), so the same training loop, checkpoints and
evaluation serve both. It reports only the log columns it has (one Q network's loss, the update
count): it has no temperature and no multiplier.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, fields
from typing import Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from mergelab.agents.networks import DEFAULT_HIDDEN, mlp, space_dims
from mergelab.agents.replay import Batch, NStepReplayBuffer
from mergelab.agents.sacd import NonFiniteLossError
from mergelab.agents.sacd_config import STORED_ACTIONS
from mergelab.core.checks import check_integer, check_number

DQN_STATE_FORMAT = "mergelab.dueling-dqn/v1"
DQN_POLICY_FORMAT = "mergelab.dueling-q-policy/v1"


@dataclass
class DQNConfig:
    """Hyperparameters of Dueling DQN (shared values from docs/modelling.md#methods where they exist)."""

    hidden_sizes: tuple[int, ...] = DEFAULT_HIDDEN
    """Hidden layers of the shared trunk (2 x 256 ReLU, like every network in the paper)."""
    lr: float = 1e-4
    """Adam learning rate (docs/modelling.md#methods's value for every network)."""
    gamma: float = 0.99
    """Discount factor."""
    n_step: int = 1
    """n of the n-step targets (the paper's DQN baseline uses 1)."""
    buffer_size: int = 100_000
    """Replay buffer capacity."""
    batch_size: int = 256
    """Batch size of one gradient step."""
    tau: float = 0.005
    """Polyak factor of the target-network update after every gradient step."""
    double: bool = True
    """Double-DQN targets (online argmax, target value), as in Wang et al. 2016."""
    epsilon_start: float = 1.0
    """Exploration rate at the first step."""
    epsilon_end: float = 0.05
    """Exploration rate after ``epsilon_decay_steps``."""
    epsilon_decay_steps: int = 20_000
    """Environment steps over which epsilon falls linearly."""
    learning_starts: int = 1000
    """Environment steps collected before the first update."""
    update_every: int = 1
    """Environment steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    max_grad_norm: float | None = 10.0
    """Gradient clipping (None: off)."""
    stored_action: str = "executed"
    """Which action of a shielded step the replay buffer stores: the shield's ``"executed"`` one
    (default) or the ``"proposed"`` one (see :attr:`mergelab.agents.sacd_config.SACDConfig.stored_action`)."""
    device: str = "cpu"
    """Torch device."""

    def __post_init__(self) -> None:
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        checks = [("lr", self.lr, 0, 1), ("gamma", self.gamma, 0, 0.999999), ("tau", self.tau, 0, 1),
                  ("epsilon_start", self.epsilon_start, 0, 1), ("epsilon_end", self.epsilon_end, 0, 1)]
        for name, v, lo, hi in checks:
            check_number(name, v, lo, hi, expected=f"a number in [{lo}, {hi}]")
        for name in ("n_step", "buffer_size", "batch_size", "epsilon_decay_steps", "update_every",
                     "gradient_steps"):
            setattr(self, name, check_integer(name, getattr(self, name), 1))
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"hidden_sizes={self.hidden_sizes!r} must be positive layer widths")
        if self.stored_action not in STORED_ACTIONS:
            raise ValueError(f"stored_action={self.stored_action!r}; expected one of {STORED_ACTIONS}")


class DuelingQNetwork(nn.Module):
    """``Q(s, a) = V(s) + A(s, a) - mean_a' A(s, a')`` over a shared ReLU trunk."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = DEFAULT_HIDDEN):
        super().__init__()
        hidden = tuple(hidden)
        self.trunk = mlp(obs_dim, hidden[-1], hidden[:-1]) if len(hidden) > 1 else nn.Linear(obs_dim, hidden[0])
        self.value = nn.Linear(hidden[-1], 1)
        self.advantage = nn.Linear(hidden[-1], n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = F.relu(self.trunk(obs))
        adv = self.advantage(h)
        return self.value(h) + adv - adv.mean(dim=-1, keepdim=True)

    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        return self(obs).argmax(dim=-1)


class DuelingDQN:
    """Dueling (double) DQN on reward − cost, with SACD's training interface."""

    def __init__(self, obs_dim: int, n_actions: int, config: DQNConfig | None = None, seed: int = 0):
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.config = config if config is not None else DQNConfig()
        self.seed = int(seed)
        self.device = torch.device(self.config.device)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.q = DuelingQNetwork(self.obs_dim, self.n_actions, self.config.hidden_sizes).to(self.device)
        self.q_target = DuelingQNetwork(self.obs_dim, self.n_actions, self.config.hidden_sizes).to(self.device)
        self.q_target.load_state_dict(self.q.state_dict())
        for p in self.q_target.parameters():
            p.requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=self.config.lr)
        self.updates = 0
        self.explore_steps = 0
        self._rng = np.random.default_rng(self.seed)

    @classmethod
    def from_spaces(cls, observation_space, action_space, config: DQNConfig | None = None,
                    seed: int = 0) -> "DuelingDQN":
        return cls(*space_dims(observation_space, action_space), config, seed)

    def make_buffer(self, seed: int | None = None) -> NStepReplayBuffer:
        cfg = self.config
        return NStepReplayBuffer(cfg.buffer_size, self.obs_dim, cfg.n_step, cfg.gamma,
                                 self.seed if seed is None else seed)

    @property
    def epsilon(self) -> float:
        """Current exploration rate (linear schedule over exploratory act calls)."""
        cfg = self.config
        frac = min(1.0, self.explore_steps / cfg.epsilon_decay_steps)
        return cfg.epsilon_start + frac * (cfg.epsilon_end - cfg.epsilon_start)

    @torch.inference_mode()
    def act(self, obs: np.ndarray, greedy: bool = False) -> int:
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        if x.shape != (self.obs_dim,):
            raise ValueError(f"obs has shape {tuple(x.shape)}; expected ({self.obs_dim},)")
        if not greedy:
            eps = self.epsilon
            self.explore_steps += 1
            if self._rng.random() < eps:
                return int(self._rng.integers(self.n_actions))
        return int(self.q.greedy(x[None])[0])

    def targets(self, batch: Batch) -> torch.Tensor:
        """``y = (R - C) + discount (1 - done) Q_targ(s', a*)``, ``a*`` by the online net (double) or the target."""
        with torch.no_grad():
            q_next_target = self.q_target(batch.next_obs)
            if self.config.double:
                a_star = self.q(batch.next_obs).argmax(dim=-1, keepdim=True)
            else:
                a_star = q_next_target.argmax(dim=-1, keepdim=True)
            v_next = q_next_target.gather(1, a_star).squeeze(1)
            return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * v_next

    def update(self, batch: Batch) -> dict[str, float]:
        y = self.targets(batch)
        q = self.q(batch.obs).gather(1, batch.actions.long().view(-1, 1)).squeeze(1)
        loss = F.smooth_l1_loss(q, y)
        if not torch.isfinite(loss):
            raise NonFiniteLossError("q_loss", loss.detach().item(), self.updates)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.max_grad_norm is not None:
            nn.utils.clip_grad_norm_(self.q.parameters(), self.config.max_grad_norm)
        self.optimizer.step()
        with torch.no_grad():
            for pt, p in zip(self.q_target.parameters(), self.q.parameters()):
                pt.lerp_(p, self.config.tau)
        self.updates += 1
        # the loss keeps the key that checkpoints' epoch sums hold for it (SACD's first critic's)
        return {"q1_loss": loss.item(), "epsilon": self.epsilon, "q_mean": q.mean().item()}

    def end_episode(self, cost: float, eta: float) -> None:
        """A training episode ended (nothing to remember: the cost is in the reward)."""

    def stats(self, mean) -> dict[str, float]:
        """The log columns of an epoch (one Q network: its loss is ``q_loss``); ``mean(key)`` is the
        epoch's mean of an :meth:`update` statistic."""
        return {"q_loss": mean("q1_loss"), "updates": self.updates}

    def state_dict(self) -> dict:
        return {"format": DQN_STATE_FORMAT, "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "seed": self.seed, "config": asdict(self.config), "q": self.q.state_dict(),
                "q_target": self.q_target.state_dict(), "optimizer": self.optimizer.state_dict(),
                "updates": self.updates, "explore_steps": self.explore_steps,
                "rng": self._rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        if not isinstance(state, dict) or state.get("format") != DQN_STATE_FORMAT:
            found = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"state format={found!r}; expected {DQN_STATE_FORMAT!r}")
        cfg = DQNConfig(**{f.name: state["config"][f.name] for f in fields(DQNConfig) if f.name in state["config"]})
        if (state["obs_dim"], state["n_actions"], cfg.hidden_sizes) != (self.obs_dim, self.n_actions,
                                                                       self.config.hidden_sizes):
            raise ValueError("checkpoint shapes (obs_dim, n_actions, hidden_sizes) differ from this agent's")
        self.config = cfg
        self.q.load_state_dict(state["q"])
        self.q_target.load_state_dict(state["q_target"])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))  # torch would share its tensors
        self.updates = int(state["updates"])
        self.explore_steps = int(state["explore_steps"])
        self._rng.bit_generator.state = state["rng"]

    def policy_state(self) -> dict:
        """The greedy policy (the Q network) alone, small, for ``data/``; see :func:`load_q_policy`."""
        return {"format": DQN_POLICY_FORMAT, "obs_dim": self.obs_dim, "n_actions": self.n_actions,
                "hidden_sizes": tuple(self.config.hidden_sizes),
                "state_dict": {k: v.detach().cpu().clone() for k, v in self.q.state_dict().items()}}


def load_q_policy(state: dict) -> DuelingQNetwork:
    """Rebuild the greedy Q network of :meth:`DuelingDQN.policy_state` (eval mode; act with ``.greedy``)."""
    if not isinstance(state, dict) or state.get("format") != DQN_POLICY_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"policy format={found!r}; expected {DQN_POLICY_FORMAT!r}")
    net = DuelingQNetwork(int(state["obs_dim"]), int(state["n_actions"]), tuple(state["hidden_sizes"]))
    try:
        net.load_state_dict(state["state_dict"])
    except RuntimeError as err:
        raise ValueError(f"policy weights do not match its declared shapes: {err}") from None
    return net.eval()
