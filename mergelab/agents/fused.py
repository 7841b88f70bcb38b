"""The fused SACD update: the losses and steps of :meth:`SACD.update`, with less overhead per step.

:meth:`mergelab.agents.sacd.SACD.losses` is the readable form of the update. This module
computes the same losses from the same network calls (the eight passes the algorithm needs:
``[pi, Q_1,targ, Q_2,targ, Q_c,targ]`` on ``s'`` without gradients, ``[pi, Q_1, Q_2, Q_c]`` on
``s`` with them) and fuses what costs time around them on a CPU:

* **one optimiser kernel.** Every Adam step (policy, critics, temperature, multiplier) runs
  as torch's fused Adam over all parameters that share the same settings, reading and writing
  the optimisers' own state, so checkpoints keep their format (six optimisers stepping one
  parameter at a time cost several times more);
* **one target update**, ``torch._foreach_lerp_`` over all target parameters;
* **one check and one read-out**: the losses are tested for finiteness together, and the
  statistics leave the tensors in one ``tolist``.

Running the networks as one batched ensemble does not pay on a CPU at these sizes: stacked
weights with ``baddbmm``, ``torch.func.vmap`` over stacked parameters and a first layer shared
as one wide product all measured no faster than the separate ``(256 x 256)`` products, which
already run near the machine's matrix-product throughput.

The losses are computed with the reference's operations; the fused Adam kernel orders its
floating-point operations differently, so results agree to rounding, not bit for bit
(``tests/test_sacd_fused.py`` checks losses, gradients, parameters, optimiser state,
temperature and multiplier after several updates).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.optim.adam import adam as functional_adam

from mergelab.agents.losses import actor_losses

LOSS_NAMES = ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "lambda_loss")


def fused_losses(agent, batch) -> dict[str, torch.Tensor]:
    """The losses and statistics of :meth:`SACD.losses` (the same operations)."""
    cfg = agent.config
    constrained = cfg.constrained
    with torch.no_grad():
        nxt = [net(batch.next_obs) for net in [agent.policy, agent.q1_target, agent.q2_target]
               + ([agent.qc_target] if constrained else [])]
        logp_n = torch.log_softmax(nxt[0], dim=-1)
        probs_n = logp_n.exp()
        alpha_n = agent.log_alpha.exp()
        v_next = (probs_n * (torch.min(nxt[1], nxt[2]) - alpha_n * logp_n)).sum(-1)
        bootstrap = batch.discounts * (1.0 - batch.dones)
        if constrained:
            y = batch.rewards + bootstrap * v_next
            y_c = batch.costs + bootstrap * (probs_n * nxt[3]).sum(-1)
        else:
            y = batch.rewards - batch.costs + bootstrap * v_next
    cur = [net(batch.obs) for net in [agent.policy, agent.q1, agent.q2] + ([agent.qc] if constrained else [])]
    logits, q1_all, q2_all = cur[:3]
    a = batch.actions.long().unsqueeze(-1)
    out = {"q1_loss": 0.5 * (q1_all.gather(1, a).squeeze(1) - y).pow(2).mean(),
           "q2_loss": 0.5 * (q2_all.gather(1, a).squeeze(1) - y).pow(2).mean()}
    logp = torch.log_softmax(logits, dim=-1)
    probs = logp.exp()
    return actor_losses(agent, batch, out, a, probs, logp, q1_all, q2_all, cur[3] if constrained else None,
                        y_c if constrained else None)


def fused_adam_step(optimizers) -> None:
    """One Adam step of every optimiser in ``optimizers`` (``torch.optim.Adam``), as few fused calls.

    Parameter groups with the same settings go into one call of torch's fused Adam kernel; the
    state (``step``, ``exp_avg``, ``exp_avg_sq``) is each optimiser's own, created as
    ``torch.optim.Adam`` creates it, so ``state_dict`` / ``load_state_dict`` are unchanged.
    """
    calls: dict[tuple, list[list[torch.Tensor]]] = {}
    for opt in optimizers:
        for group in opt.param_groups:
            if group["amsgrad"] or group.get("decoupled_weight_decay", False) or torch.is_tensor(group["lr"]):
                raise ValueError("the fused update supports plain Adam groups "
                                 "(no amsgrad, no decoupled weight decay, a float lr)")
            key = (group["lr"], group["betas"], group["eps"], group["weight_decay"], group["maximize"])
            lists = calls.setdefault(key, [[], [], [], [], []])
            for p in group["params"]:
                if p.grad is None:
                    continue
                state = opt.state[p]
                if not state:
                    state["step"] = torch.tensor(0.0, dtype=torch.float32)
                    state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                    state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                for lst, t in zip(lists, (p, p.grad, state["exp_avg"], state["exp_avg_sq"], state["step"])):
                    lst.append(t)
    for (lr, (beta1, beta2), eps, wd, maximize), (ps, grads, m1, m2, steps) in calls.items():
        if ps:
            functional_adam(ps, grads, m1, m2, [], steps, fused=True, amsgrad=False, beta1=beta1,
                            beta2=beta2, lr=lr, weight_decay=wd, eps=eps, maximize=maximize)


def fused_update(agent, batch) -> dict[str, float]:
    """:meth:`SACD.update` with :func:`fused_losses`, one fused Adam step and one target lerp.

    Same contract as the reference: raises
    :class:`~mergelab.agents.sacd.NonFiniteLossError` (through ``agent.check_finite``, before
    anything changes) on a non-finite loss.
    """
    cfg = agent.config
    out = fused_losses(agent, batch)
    names = [n for n in LOSS_NAMES if n in out]
    losses = torch.stack([out[n].detach() for n in names])
    if not bool(torch.isfinite(losses).all()):
        agent.check_finite(dict(zip(names, losses.tolist())))  # raises NonFiniteLossError
    params = [p for opt in agent.optimizers.values() for g in opt.param_groups for p in g["params"]]
    for p in params:
        p.grad = None
    # the losses share no gradient path (see SACD.update): one backward over their sum
    sum(out[n] for n in names).backward()
    if cfg.max_grad_norm is not None:
        for net in (agent.policy, agent.q1, agent.q2, agent.qc):
            if net is not None:
                nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
    fused_adam_step(agent.optimizers.values())
    with torch.no_grad():
        if cfg.constrained:
            agent.lam.clamp_(min=0.0)  # projection onto lambda >= 0
        targets, online = _target_pairs(agent)
        torch._foreach_lerp_(targets, online, cfg.tau)
    agent.updates += 1
    extra = torch.stack([out["entropy"].detach(), out["qc_mean"].detach() if "qc_mean" in out else torch.zeros(())])
    values = torch.cat([losses, extra]).tolist()
    stats = dict.fromkeys(LOSS_NAMES, 0.0)
    stats.update(zip(names, values[:-2]))
    stats.update(alpha=agent.alpha, entropy=values[-2], qc_mean=values[-1])
    stats["lambda"] = agent.lambda_
    return stats


def _target_pairs(agent) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """The target parameters and the online parameters they follow (cached on the agent)."""
    cached = getattr(agent, "_fused_target_pairs", None)
    if cached is None:
        pairs = [(agent.q1_target, agent.q1), (agent.q2_target, agent.q2)]
        if agent.qc is not None:
            pairs.append((agent.qc_target, agent.qc))
        cached = ([p for t, _ in pairs for p in t.parameters()], [p.detach() for _, o in pairs for p in o.parameters()])
        agent._fused_target_pairs = cached
    return cached
