"""PPO's hyperparameters and its policy network as a plain torch module (the paper's on-policy baseline).

PPO itself is Stable-Baselines3's (:mod:`mergelab.training.sb3_ppo` drives it);
this module holds the two pieces that do not need SB3:

* :class:`PPOConfig`: the hyperparameters, SB3's defaults (the paper gives none);
* :class:`PPOActor`: the actor half of SB3's ``MlpPolicy`` (``mlp_extractor.policy_net``
  followed by ``action_net``: Tanh MLP -> logits), rebuilt from its weights, so a
  trained PPO policy file is evaluated without SB3 installed.

For a ``Box`` observation SB3 only flattens and casts to float (no scaling), so
``PPOActor(obs)`` gives the same logits as ``policy.get_distribution(obs)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from mergelab.core.checks import check_integer, check_number

PPO_POLICY_FORMAT = "mergelab.ppo-policy/v1"
SB3_PREFIXES = ("mlp_extractor.policy_net.", "action_net.")


@dataclass
class PPOConfig:
    """PPO hyperparameters: Stable-Baselines3 2.x defaults, except where noted.

    SB3 argument names; ``hidden_sizes`` sets ``policy_kwargs=dict(net_arch=...)``
    for both the actor and the critic (SB3's default ``[64, 64]``, Tanh).
    """

    n_steps: int = 2048
    """Environment steps per rollout (one PPO update phase per rollout)."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Passes over each rollout."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    gamma: float = 0.99
    """Discount factor (docs/modelling.md#methods's gamma; SB3's default too)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """Clipping of the probability ratio."""
    ent_coef: float = 0.0
    """Entropy bonus coefficient."""
    vf_coef: float = 0.5
    """Value loss coefficient."""
    max_grad_norm: float = 0.5
    """Gradient clipping."""
    hidden_sizes: tuple[int, ...] = (64, 64)
    """Hidden layers of the actor and of the critic (SB3's ``MlpPolicy`` default)."""
    device: str = "cpu"
    """Torch device (CPU: PPO's small MLP gains nothing from a GPU)."""

    def __post_init__(self) -> None:
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        for name in ("n_steps", "batch_size", "n_epochs"):
            check_integer(name, getattr(self, name), 1)
        if self.n_steps < 2:
            raise ValueError(f"n_steps={self.n_steps!r} must be >= 2 (SB3 normalises advantages over a rollout)")
        for name, lo, hi in (("learning_rate", 0, 1), ("gamma", 0, 1), ("gae_lambda", 0, 1),
                             ("clip_range", 0, 10), ("max_grad_norm", 0, math.inf)):
            check_number(name, getattr(self, name), lo, hi, open_low=True, finite=False,
                         expected=f"a number in ({lo}, {hi}]")
        for name in ("ent_coef", "vf_coef"):
            check_number(name, getattr(self, name), 0, 10, expected="a number in [0, 10]")
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"hidden_sizes={self.hidden_sizes!r} must be positive layer widths")

    def sb3_kwargs(self) -> dict:
        """Keyword arguments for ``stable_baselines3.PPO``."""
        kw = {k: getattr(self, k) for k in ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma",
                                           "gae_lambda", "clip_range", "ent_coef", "vf_coef", "max_grad_norm",
                                           "device")}
        kw["policy_kwargs"] = {"net_arch": list(self.hidden_sizes)}
        return kw


class PPOActor(nn.Module):
    """SB3 ``MlpPolicy``'s actor: ``Linear -> Tanh`` per hidden layer, then ``action_net`` (logits)."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: tuple[int, ...] = (64, 64)):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = int(obs_dim), int(n_actions), tuple(hidden)
        layers: list[nn.Module] = []
        last = self.obs_dim
        for h in self.hidden:
            layers += [nn.Linear(last, h), nn.Tanh()]
            last = h
        self.policy_net = nn.Sequential(*layers)
        self.action_net = nn.Linear(last, self.n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The logits ``(B, n_actions)``."""
        return self.action_net(self.policy_net(obs))

    @torch.no_grad()
    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        """The most probable action per row (SB3's ``deterministic=True``)."""
        return self(obs).argmax(dim=-1)

    @torch.no_grad()
    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """One action per row drawn from the categorical distribution."""
        return torch.multinomial(torch.softmax(self(obs), dim=-1), 1, generator=generator).squeeze(-1)


def policy_state_from_sb3(sb3_policy, obs_dim: int, n_actions: int, hidden_sizes) -> dict:
    """The actor's weights of an SB3 ``ActorCriticPolicy`` in mergelab's policy format (see :func:`load_ppo_policy`)."""
    sd = sb3_policy.state_dict()
    keep = {}
    for k, v in sd.items():
        if k.startswith("mlp_extractor.policy_net."):
            keep["policy_net." + k[len("mlp_extractor.policy_net."):]] = v.detach().cpu().clone()
        elif k.startswith("action_net."):
            keep[k] = v.detach().cpu().clone()
    return {"format": PPO_POLICY_FORMAT, "obs_dim": int(obs_dim), "n_actions": int(n_actions),
            "hidden_sizes": tuple(int(h) for h in hidden_sizes), "activation": "tanh", "state_dict": keep}


def load_ppo_policy(state: dict) -> PPOActor:
    """Rebuild the actor of :func:`policy_state_from_sb3` (eval mode).

    Raises
    ------
    ValueError
        If ``state`` is not a PPO policy state, or its weights do not fit its shapes.
    """
    if not isinstance(state, dict) or state.get("format") != PPO_POLICY_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"policy format={found!r}; expected {PPO_POLICY_FORMAT!r}")
    actor = PPOActor(int(state["obs_dim"]), int(state["n_actions"]), tuple(state["hidden_sizes"]))
    try:
        actor.load_state_dict(state["state_dict"])
    except RuntimeError as err:
        raise ValueError(f"policy weights do not match its declared shapes: {err}") from None
    return actor.eval()
