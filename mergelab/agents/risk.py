"""A risk-conditioned Lagrangian SACD: one policy for every user (beyond the paper).

The paper trains one policy per risk preference, because the cost limit eta
enters only the multiplier's loss. Here eta is part of the input instead: the
observation carries ``eta / eta_scale`` as its last feature (see
:class:`mergelab.sim.eta_observation.EtaObservation`), so the policy and the critics
see the limit they are to respect, and during training eta is drawn per episode
over the fuzzy module's range.

The multiplier becomes a function of eta: a **table over eta bins**,
``lambda_k`` for ``eta`` in bin ``k``. Each bin is its own CMDP constraint, so
each ``lambda_k`` follows the projected dual ascent of the paper's Lemma 1 on
the transitions whose eta falls in its bin,

``J_lambda = - sum_k lambda_k * mean_{i in bin k} (Q_c(s_i) - eta_i)``,

and the policy loss charges each sample with its own bin's multiplier,
``sum_a pi(a|s_i) [alpha log pi - min Q + lambda_{k(i)} Q_c]``. A table rather
than a small network: the table keeps the projection ``lambda_k >= 0`` and the
per-constraint meaning of each multiplier exactly, needs no extra learning
rate or architecture, and eta takes values in a narrow interval ([0.02, 0.08]
for the default fuzzy sets) where a handful of bins resolve the users the
fuzzy module distinguishes. Between bins the policy interpolates through its
eta input; the multiplier does not need to.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from mergelab.agents.sacd import SACD, SACDConfig
from mergelab.agents.sacd import STATE_FORMAT as SACD_STATE_FORMAT
from mergelab.core.checks import check_integer


@dataclass(frozen=True)
class RiskConditioning:
    """How eta is fed to the agent and how its multiplier table is binned."""

    eta_low: float = 0.02
    """Smallest eta of the fuzzy module's default sets (conservative user, dense traffic)."""
    eta_high: float = 0.08
    """Largest eta (aggressive user, light traffic)."""
    n_bins: int = 6
    """Bins of the multiplier table over [eta_low, eta_high] (0.01 wide by default)."""
    eta_scale: float = 0.1
    """The observation carries eta / eta_scale (the fuzzy output universe is [0, 0.1])."""

    def __post_init__(self) -> None:
        if not 0 <= self.eta_low < self.eta_high:
            raise ValueError(f"eta_low={self.eta_low!r}, eta_high={self.eta_high!r}: expected 0 <= low < high")
        object.__setattr__(self, "n_bins", check_integer("n_bins", self.n_bins, 1))
        if not self.eta_scale > 0:
            raise ValueError(f"eta_scale={self.eta_scale!r} must be > 0")

    def bin_of(self, eta: torch.Tensor) -> torch.Tensor:
        """Bin index of each eta (values outside the range go to the end bins)."""
        width = (self.eta_high - self.eta_low) / self.n_bins
        return ((eta - self.eta_low) / width).floor().clamp(0, self.n_bins - 1).long()

    def bin_centres(self) -> np.ndarray:
        width = (self.eta_high - self.eta_low) / self.n_bins
        return self.eta_low + width * (np.arange(self.n_bins) + 0.5)


class RiskConditionedSACD(SACD):
    """:class:`SACD` whose last observation feature is ``eta / eta_scale``, with a multiplier per eta bin.

    ``obs_dim`` includes the eta feature. Only the constrained mode makes sense here. The multiplier
    table is the agent's :class:`~mergelab.agents.lagrange.Lagrange` with ``bins=conditioning``: each
    sample pays its own bin's multiplier, and each bin's multiplier follows the mean violation of its
    own samples (bins without samples in the batch do not move); with the ``"episode"`` estimate each
    bin follows the remembered episodes whose eta falls in it (``episode_window`` per bin).
    """

    STATE_FORMAT = "mergelab.sacd-risk/1"

    def __init__(self, obs_dim: int, n_actions: int, config: SACDConfig | None = None, seed: int = 0,
                 conditioning: RiskConditioning | None = None):
        config = config if config is not None else SACDConfig()
        if not config.constrained:
            raise ValueError("RiskConditionedSACD needs a constrained config (constrained=True)")
        self.conditioning = conditioning if conditioning is not None else RiskConditioning()
        super().__init__(obs_dim, n_actions, config, seed, multiplier_bins=self.conditioning)

    def eta_of(self, obs: torch.Tensor) -> torch.Tensor:
        """The eta each observation carries."""
        return obs[:, -1] * self.conditioning.eta_scale

    @property
    def lambdas(self) -> np.ndarray:
        """The multiplier table, one entry per eta bin (:attr:`lambda_` is its mean, for logs)."""
        return self.lagrange.values

    def lambda_for(self, eta: float) -> float:
        """The multiplier that applies to a cost limit ``eta``."""
        return self.lagrange.for_eta(eta)

    def state_dict(self) -> dict:
        state = super().state_dict()
        state["format"] = self.STATE_FORMAT
        state["conditioning"] = asdict(self.conditioning)
        return state

    def load_state_dict(self, state: dict) -> None:
        if not isinstance(state, dict) or state.get("format") != self.STATE_FORMAT:
            found = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"state format={found!r}; expected {self.STATE_FORMAT!r}")
        if RiskConditioning(**state["conditioning"]) != self.conditioning:
            raise ValueError(f"checkpoint conditioning {state['conditioning']} differs from "
                             f"this agent's {asdict(self.conditioning)}")
        super().load_state_dict(dict(state, format=SACD_STATE_FORMAT))

    def policy_state(self) -> dict:
        state = super().policy_state()
        state["conditioning"] = asdict(self.conditioning)
        state["lambdas"] = self.lambdas.tolist()
        return state
