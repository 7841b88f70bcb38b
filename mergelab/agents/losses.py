"""The losses of (Lagrangian) SAC-Discrete that act on the current states: cost critic, policy,
temperature and multiplier (paper Algorithm 2, lines 12-15). One implementation, used by the readable
reference update (:meth:`mergelab.agents.sacd.SACD.losses`) and by the fused one
(:mod:`mergelab.agents.fused`), which differ only in how they run the networks.
"""

from __future__ import annotations

import torch


def actor_losses(agent, batch, out: dict, a: torch.Tensor, probs: torch.Tensor, logp: torch.Tensor,
                 q1_all: torch.Tensor, q2_all: torch.Tensor, qc_all: torch.Tensor | None,
                 y_c: torch.Tensor | None) -> dict:
    """Add ``cost_loss``, ``lambda_loss``, ``qc_mean`` (constrained agents), ``policy_loss``,
    ``alpha_loss`` and ``entropy`` to ``out`` and return it.

    ``probs``/``logp`` are pi(.|s) on the batch, ``q*_all`` the critics' values on it (``qc_all`` None
    for an unconstrained agent), ``a`` the executed actions as a column, ``y_c`` the cost target.
    """
    alpha = agent.log_alpha.exp()
    inner = alpha.detach() * logp - torch.min(q1_all, q2_all).detach()
    if qc_all is not None:
        out["cost_loss"] = 0.5 * (qc_all.gather(1, a).squeeze(1) - y_c).pow(2).mean()
        qc_det = qc_all.detach()
        if agent.config.lambda_cost_estimate == "batch":
            qc_i = qc_det.gather(1, a).squeeze(1)
        else:  # "policy"; "episode" logs it and charges the multiplier with episode costs
            qc_i = (probs.detach() * qc_det).sum(-1)
        lam_i, out["lambda_loss"] = agent.multiplier_terms(batch, qc_i)
        inner = inner + lam_i.unsqueeze(-1) * qc_det
        out["qc_mean"] = qc_i.mean()
    out["policy_loss"] = (probs * inner).sum(-1).mean()
    neg_entropy = (probs.detach() * logp.detach()).sum(-1)
    out["alpha_loss"] = -(alpha * (neg_entropy + agent.target_entropy)).mean()
    out["entropy"] = -neg_entropy.mean()
    return out
