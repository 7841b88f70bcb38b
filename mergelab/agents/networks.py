"""The networks of discrete SAC (paper §V-A, Fig. "structure of the neural networks").

Both heads map a flat observation to one number per discrete action:

* :class:`QNetwork`: ``q(s) = [Q(s, a^1), ..., Q(s, a^|A|)]`` (soft Q critics and
  the cost critic Q_c share this shape);
* :class:`CategoricalPolicy`: logits over the ``|A|`` actions, from which
  ``pi(.|s)`` and ``log pi(.|s)`` follow by a (log-)softmax.

docs/modelling.md#sacd: two hidden layers of 256 units with ReLU, the defaults here.

Under an autocast (a bfloat16 update, :attr:`~mergelab.agents.sacd_config.SACDConfig.update_precision`)
the hidden layers multiply in bfloat16 and the output layer in float32 (:func:`forward`), so that Q
values and logits keep float32's resolution; without one, a network is its plain ``nn.Sequential``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from mergelab.core.checks import check_integer

DEFAULT_HIDDEN: tuple[int, ...] = (256, 256)


def mlp(in_dim: int, out_dim: int, hidden: Sequence[int] = DEFAULT_HIDDEN) -> nn.Sequential:
    """A multilayer perceptron ``in_dim -> hidden... -> out_dim`` with ReLU between layers.

    Raises
    ------
    ValueError
        If a dimension is not a positive integer.
    """
    names = ["in_dim", *[f"hidden[{i}]" for i in range(len(hidden))], "out_dim"]
    dims = [check_integer(name, d, 1, expected="a positive integer") for name, d in zip(names, [in_dim, *hidden, out_dim])]
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(dims) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def forward(body: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``body(x)``; under an autocast on ``x``'s device, the hidden layers in the autocast's precision and
    the output layer in float32 (bfloat16 would round a Q value between 16 and 32 to a multiple of 0.125)."""
    device = x.device.type
    if not torch.is_autocast_enabled(device):
        return body(x)
    *hidden, out = body
    for layer in hidden:
        x = layer(x)
    with torch.autocast(device, enabled=False):
        return out(x.float())


class QNetwork(nn.Module):
    """``obs (B, obs_dim) -> Q values (B, n_actions)``."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = DEFAULT_HIDDEN):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)
        self.body = mlp(obs_dim, n_actions, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return forward(self.body, obs)


class CategoricalPolicy(nn.Module):
    """A categorical policy ``pi_theta(.|s)`` over ``n_actions`` discrete actions."""

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = DEFAULT_HIDDEN):
        super().__init__()
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)
        self.body = mlp(obs_dim, n_actions, hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The logits ``(B, n_actions)``."""
        return forward(self.body, obs)

    def distribution(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(logits, probs, log_probs)``, each ``(B, n_actions)``.

        ``log_probs`` comes from ``log_softmax`` (exact, finite even where a
        probability underflows to 0), never from ``log(probs)``.
        """
        logits = self(obs)
        log_probs = torch.log_softmax(logits, dim=-1)
        return logits, log_probs.exp(), log_probs

    @torch.inference_mode()
    def greedy(self, obs: torch.Tensor) -> torch.Tensor:
        """The most probable action per row, ``(B,)`` int64."""
        return self(obs).argmax(dim=-1)

    @torch.inference_mode()
    def sample(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """One action per row drawn from ``pi(.|s)``, ``(B,)`` int64."""
        probs = torch.softmax(self(obs), dim=-1)
        return torch.multinomial(probs, 1, generator=generator).squeeze(-1)


def space_dims(observation_space, action_space) -> tuple[int, int]:
    """``(obs_dim, n_actions)`` of a gymnasium ``Box`` observation and ``Discrete(n)`` action space.

    Raises
    ------
    ValueError
        If the spaces are of another kind.
    """
    from gymnasium import spaces

    if not isinstance(observation_space, spaces.Box):
        raise ValueError(f"observation_space={observation_space!r}; expected a gymnasium Box")
    if not isinstance(action_space, spaces.Discrete) or int(action_space.start) != 0:
        raise ValueError(f"action_space={action_space!r}; expected gymnasium Discrete(n) starting at 0")
    return int(np.prod(observation_space.shape)), int(action_space.n)

