"""The Lagrange multiplier of a constrained learner: lambda >= 0, its optimiser and its loss (paper §V-A).

The constrained problem ``max J_R s.t. J_C <= eta`` becomes the saddle point
``max_pi min_{lambda >= 0} J_R - lambda (J_C - eta)``. The policy pays ``lambda`` per unit of
estimated cost; the multiplier follows gradient descent on the paper's loss

``J(lambda) = -lambda (C_hat - eta)``,  ``dJ/dlambda = -(C_hat - eta)``,

so a step *raises* lambda while the cost estimate ``C_hat`` exceeds the limit ``eta`` and lowers
it otherwise, and after every step lambda is projected back onto ``lambda >= 0``
(``lambda <- max(0, lambda)``, the projected dual ascent of the paper's Lemma 1 and Theorem 2).
A :class:`Lagrange` owns the multiplier, its Adam optimiser and that loss; the cost limit comes
with the data it is compared with (each transition, or each episode, carries its own ``eta``),
never from a setting of the multiplier.

Two shapes of multiplier:

* **one** ``lambda`` (``bins=None``): ``J = -lambda (mean_i C_hat_i - mean_i eta_i)`` over the
  transitions of a batch;
* **a table over eta bins** (``bins`` maps each eta to a bin, e.g.
  :class:`mergelab.agents.risk.RiskConditioning`): ``lambda_k`` for the limits in bin ``k``, each
  its own constraint, ``J = -sum_k lambda_k mean_{i in bin k} (C_hat_i - eta_i)``; a bin without
  samples does not move.

**The episode-cost estimate.** :meth:`Lagrange.record_episode` keeps the undiscounted cost and the
limit of the last training episodes (``window`` of them, per bin for a table), and
:meth:`Lagrange.episode_loss` compares *those* with their limits instead of a critic's estimate
(as OmniSafe's Lagrangian methods compare the mean episode cost with the limit). Before the first
episode ends the loss is zero: lambda stays where it is.
"""

from __future__ import annotations

import copy
from typing import Protocol

import numpy as np
import torch


class Bins(Protocol):
    """How a table of multipliers is indexed: ``n_bins`` entries, ``bin_of(eta)`` the entry of each limit."""

    n_bins: int

    def bin_of(self, eta: torch.Tensor) -> torch.Tensor: ...


class Lagrange:
    """A Lagrange multiplier ``lambda >= 0`` (one, or one per eta bin), its Adam optimiser and its loss.

    Parameters
    ----------
    init : float
        ``lambda_0`` (every entry of a table starts there).
    lr : float
        Adam learning rate of lambda.
    bins : Bins, optional
        One multiplier per bin of eta (None: a single multiplier).
    window : int
        Episodes the episode-cost estimate remembers (per bin for a table).
    device : str or torch.device
    """

    def __init__(self, init: float, lr: float, bins: Bins | None = None, window: int = 50,
                 device: str | torch.device = "cpu"):
        if not init >= 0:
            raise ValueError(f"init={init!r}; expected a multiplier >= 0")
        self.bins = bins
        shape = () if bins is None else (bins.n_bins,)
        self.lam = torch.full(shape, float(init), device=device, requires_grad=True)
        """The multiplier (a 0-d tensor, or one entry per bin); read :attr:`value` for logs."""
        self.optimizer = torch.optim.Adam([self.lam], lr=lr)
        self.capacity = int(window) * (1 if bins is None else bins.n_bins)
        """How many episodes :meth:`record_episode` keeps."""
        self.episodes: list[tuple[float, float]] = []
        """``(cost, eta)`` of the last training episodes, oldest first."""

    # ------------------------------------------------------------------ values
    @property
    def value(self) -> float:
        """lambda (the mean of the table for a table of multipliers)."""
        return self.lam.detach().mean().item() if self.bins is not None else self.lam.detach().item()

    @property
    def values(self) -> np.ndarray:
        """Every multiplier, as an array (one entry for a single multiplier)."""
        return self.lam.detach().cpu().numpy().reshape(-1).copy()

    def multiplier(self, eta: torch.Tensor) -> torch.Tensor:
        """The multiplier charged to each sample of limit ``eta`` (``(B,)``, no gradient)."""
        if self.bins is None:
            return self.lam.detach().expand(eta.shape[0])
        return self.lam.detach()[self.bins.bin_of(eta)]

    def for_eta(self, eta: float) -> float:
        """The multiplier that applies to one cost limit ``eta``."""
        return float(self.multiplier(torch.tensor([float(eta)], device=self.lam.device))[0])

    # -------------------------------------------------------------------- loss
    def loss(self, cost_estimate: torch.Tensor, eta: torch.Tensor) -> torch.Tensor:
        """``J(lambda) = -lambda (C_hat - eta)``, with ``C_hat`` and ``eta`` given per sample (``(B,)`` each):
        one multiplier against the means over the samples, a table each bin against its own samples."""
        if self.bins is None:
            return -self.lam * (cost_estimate.mean() - eta.mean())
        own = self.bins.bin_of(eta)
        n = self.bins.n_bins
        counts = torch.bincount(own, minlength=n).to(cost_estimate.dtype)
        violation = torch.zeros(n, dtype=cost_estimate.dtype).index_add_(0, own, cost_estimate - eta)
        return -(self.lam * (violation / counts.clamp(min=1.0))).sum()

    def record_episode(self, cost: float, eta: float) -> None:
        """Remember a finished training episode's undiscounted cost and its limit (the last
        :attr:`capacity` are kept)."""
        self.episodes.append((float(cost), float(eta)))
        del self.episodes[:-self.capacity]

    def episode_loss(self) -> torch.Tensor:
        """:meth:`loss` with the remembered episodes' costs as the estimate: each episode is compared
        with its own limit, ``-lambda mean_k (cost_k - eta_k)`` (zero before the first episode ends)."""
        ep = torch.tensor(self.episodes, dtype=self.lam.dtype, device=self.lam.device).reshape(-1, 2)
        if self.bins is not None:
            return self.loss(ep[:, 0], ep[:, 1])
        gap = (ep[:, 0] - ep[:, 1]).mean() if len(ep) else torch.zeros((), dtype=self.lam.dtype)
        return -self.lam * gap

    @torch.no_grad()
    def project(self) -> None:
        """``lambda <- max(0, lambda)``, after every optimiser step."""
        self.lam.clamp_(min=0.0)

    # -------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict:
        """The multiplier, its optimiser's state and the remembered episodes (tensors and plain data)."""
        return {"lambda": self.lam.detach().clone(), "optimizer": self.optimizer.state_dict(),
                "episodes": torch.tensor(self.episodes, dtype=torch.float64).reshape(-1, 2)}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` (``episodes`` may be absent: none remembered)."""
        with torch.no_grad():
            self.lam.copy_(state["lambda"])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))  # torch would share the moment tensors
        episodes = state.get("episodes")
        self.episodes = [] if episodes is None else [tuple(map(float, r)) for r in episodes.tolist()]


__all__ = ["Bins", "Lagrange"]
