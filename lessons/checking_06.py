"""Exercise checks of lesson 06 (Lagrangian SAC-Discrete), on the framework of :mod:`checking`.

Each check runs the learner's function on several cases (random batches and edge cases: windows cut
short by termination or by the end of the data, every window terminated, a limit that differs from
one transition to the next, a multiplier at its bound) and compares it with the library: the n-step
windows of :class:`~mergelab.agents.replay.NStepReplayBuffer`, the losses :meth:`SACD.update` reports,
the :class:`~mergelab.agents.lagrange.Lagrange` object's loss and projection. The known mistakes are
written here as variants, so that no answer stands in the notebook.
"""

from __future__ import annotations

import copy
import sys
from collections.abc import Mapping

import numpy as np

from checking import Case, Mistake, check_function, named_answers

__all__ = ["check_nstep_targets", "check_sacd_losses", "check_lambda_step", "answer_or", "lesson_batch"]


def answer_or(name: str, *args):
    """What the learner's function ``name`` (from the calling cell's globals) returns on ``args``, or
    ``None`` while it is not written yet (the placeholder), or if it raises: a later lesson cell then
    takes the library's way instead, so that "Run all" reaches the end."""
    fn = sys._getframe(1).f_globals.get(name)
    if not callable(fn):
        return None
    try:
        out = fn(*args)
    except Exception:  # noqa: BLE001 - an answer that raises is reported by its check, not here
        return None
    return None if out is Ellipsis else out


# ======================================================================================================
# Exercise 06-1: n-step reward and cost targets
# ======================================================================================================

def _nstep_variant(rewards, costs, dones, next_v, next_vc, gamma, n, *, mask=True, short_power=True,
                   stop_at_done=True, discount_inside=True, done_of_last=False):
    """The n-step targets of a stream of steps, with switches for the known mistakes."""
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        R = C = 0.0
        m, ended = 0, False
        while m < n and t + m < T:
            w = gamma**m if discount_inside else 1.0
            R += w * rewards[t + m]
            C += w * costs[t + m]
            m += 1
            ended = ended or bool(dones[t + m - 1])
            if stop_at_done and dones[t + m - 1]:
                break
        last = t + m - 1
        boot = gamma**m if short_power else gamma**n
        if mask and (bool(dones[last]) if done_of_last else ended):
            boot = 0.0
        y[t] = R + boot * next_v[last]
        y_c[t] = C + boot * next_vc[last]
    return y, y_c


def _nstep_library(rewards, costs, dones, next_v, next_vc, gamma, n):
    """The targets from mergelab's replay buffer: the stream is added step by step (the last step
    ends in a time limit unless it terminates), and each stored window ``(R, C, gamma^m, done, s')``
    is bootstrapped with the value of its own ``s'``."""
    from mergelab.agents.replay import NStepReplayBuffer

    T = len(rewards)
    buf = NStepReplayBuffer(capacity=T + 1, obs_dim=1, n=n, gamma=gamma, seed=0)
    for t in range(T):
        end = bool(dones[t])
        buf.add([t], 0, float(rewards[t]), float(costs[t]), [t + 1], end, (t == T - 1) and not end)
    b = buf.batch_at(np.arange(T))
    start = b.obs[:, 0].numpy().astype(int)
    after = b.next_obs[:, 0].numpy().astype(int) - 1  # the step whose next state the window bootstraps from
    boot = (b.discounts * (1 - b.dones)).numpy().astype(float)
    y, y_c = np.zeros(T), np.zeros(T)
    y[start] = b.rewards.numpy() + boot * np.asarray(next_v, float)[after]
    y_c[start] = b.costs.numpy() + boot * np.asarray(next_vc, float)[after]
    return y, y_c


def _stream(rng, T, p_done, last_done=False):
    r = rng.normal(0.5, 1.0, T).round(3)
    c = (rng.random(T) < 0.4) * rng.choice([0.1, 0.2, 0.5, 1.0], T)
    d = (rng.random(T) < p_done).astype(float)
    if last_done:
        d[-1] = 1.0
    return r, c, d, rng.normal(5.0, 2.0, T).round(3), rng.random(T).round(3)


@named_answers
def check_nstep_targets(label: str, fn) -> None:
    """Exercise 06-1: ``fn(rewards, costs, dones, next_v, next_vc, gamma, n) -> (y, y_c)`` against the
    windows of mergelab's replay buffer."""
    from mergelab.agents import replay

    rng = np.random.default_rng(2624)
    ep = (np.array([1.0, 0.0, 2.0, 0.5, 3.0]), np.array([0.0, 0.2, 0.0, 0.1, 1.0]))
    vals = (np.array([4.0, 3.5, 3.0, 2.0, 1.5]), np.array([0.3, 0.4, 0.2, 0.6, 0.5]))
    cases = [
        Case("a 5-step episode that terminates, n = 3", (*ep, np.array([0, 0, 0, 0, 1.0]), *vals, 0.99, 3),
             hint="a window that ends with the terminal step does not bootstrap"),
        Case("the same 5 steps ending in a time limit (truncated), n = 3", (*ep, np.zeros(5), *vals, 0.99, 3),
             hint="a truncated episode bootstraps, with gamma^m for the m steps the window holds"),
        Case("two episodes back to back (the first terminates at step 2), n = 3",
             (*ep, np.array([0, 0, 1.0, 0, 0]), *vals, 0.9, 3),
             hint="a window ends at a terminal step: nothing after it belongs to it"),
        Case("n = 1 on a random stream of 30 steps", (*_stream(rng, 30, 0.15), 0.99, 1)),
        Case("n = 3 on a random stream of 40 steps with several episodes", (*_stream(rng, 40, 0.15), 0.9, 3)),
        Case("n = 5 on a random stream of 25 steps ending in a terminal step",
             (*_stream(rng, 25, 0.1, last_done=True), 0.8, 5)),
        Case("a single step that terminates, n = 3", (np.array([2.0]), np.array([0.5]), np.array([1.0]),
                                                       np.array([9.0]), np.array([0.9]), 0.99, 3)),
        Case("n longer than the stream (4 steps, n = 6, truncated)", (*_stream(rng, 4, 0.0), 0.95, 6)),
    ]

    def reference(*args):
        return _nstep_library(*args)

    v = _nstep_variant
    mistakes = [
        Mistake("a window that reaches a terminal step must not bootstrap: multiply the bootstrap by (1 − d)",
                variant=lambda *a: v(*a, mask=False)),
        Mistake("a window cut short by the end of the data holds only m < n steps: bootstrap with gamma^m, not "
                "gamma^n", variant=lambda *a: v(*a, short_power=False)),
        Mistake("stop summing at a terminal step: the rewards after it belong to the next episode",
                variant=lambda *a: v(*a, stop_at_done=False)),
        Mistake("stop summing at a terminal step: the rewards after it belong to the next episode",
                variant=lambda *a: v(*a, stop_at_done=False, done_of_last=True)),
        Mistake("stop summing at a terminal step: the rewards after it belong to the next episode",
                variant=lambda *a: v(*a, stop_at_done=False, mask=False)),
        Mistake("discount inside the window too: the k-th reward of the window counts gamma^k",
                variant=lambda *a: v(*a, discount_inside=False)),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes, atol=1e-5, rtol=1e-5,
                   replaces=[(replay, "NStepReplayBuffer"), (replay.NStepReplayBuffer, "_store_window")],
                   hint="y_t = sum_{k<m} gamma^k r_{t+k} + gamma^m (1 − d) V(s_{t+m}), the window ending at the "
                        "first terminal step, after n steps or at the end of the data",
                   note=f"your targets agree with mergelab's replay buffer on all {len(cases)} cases")


# ======================================================================================================
# Exercise 06-2: the losses of one SACD update
# ======================================================================================================

def lesson_batch(obs_dim: int = 45, n_actions: int = 5, size: int = 16, seed: int = 0, eta=0.05,
                 done_rate: float = 0.2, discount: float = 0.99**3):
    """A fixed random batch of n-step transitions (``eta``: one limit for all, or an array of limits)."""
    import torch

    from mergelab.agents.replay import Batch

    g = torch.Generator().manual_seed(seed)
    etas = torch.as_tensor(np.broadcast_to(np.asarray(eta, dtype=np.float32), (size,)).copy())
    return Batch(obs=torch.rand(size, obs_dim, generator=g) * 2 - 1,
                 actions=torch.randint(0, n_actions, (size,), generator=g),
                 rewards=torch.randn(size, generator=g), costs=torch.rand(size, generator=g) * 0.3,
                 next_obs=torch.rand(size, obs_dim, generator=g) * 2 - 1, discounts=torch.full((size,), discount),
                 dones=(torch.rand(size, generator=g) < done_rate).float(), etas=etas)


def _losses_variant(ag, batch, *, twin=None, soft_value=True, lam_sign=1.0, eta_of=None, alpha_as="alpha",
                    value_alpha="alpha"):
    """The six losses of one SACD update (as floats), with switches for the known mistakes."""
    import torch

    with torch.no_grad():
        alpha = ag.log_alpha.exp()
        a = batch.actions.long()[:, None]
        logp_n = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_n = logp_n.exp()
        q_n = (twin or torch.min)(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        xi = alpha if value_alpha == "alpha" else ag.log_alpha
        v_n = (p_n * (q_n - (xi * logp_n if soft_value else 0))).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_n
        y_c = batch.costs + keep * (p_n * ag.qc_target(batch.next_obs)).sum(-1)
        q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
        logp = torch.log_softmax(ag.policy(batch.obs), -1)
        p = logp.exp()
        lam = ag.lagrange.lam
        etas = batch.etas if eta_of is None else eta_of(batch)
        qc_est = (p * qc).sum(-1)
        ent_term = (p * logp).sum(-1) + ag.target_entropy
        temp = alpha if alpha_as == "alpha" else ag.log_alpha
        out = {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
               "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
               "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
               "policy_loss": (p * (alpha * logp - torch.min(q1, q2) + lam * qc)).sum(-1).mean(),
               "alpha_loss": -(temp * ent_term).mean(),
               "lambda_loss": -lam_sign * lam * (qc_est.mean() - etas.mean())}
    return {k: float(v) for k, v in out.items()}


_LOSS_KEYS = ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "lambda_loss")


def _as_numbers(fn):
    """The learner's function, its result read as floats (tensors detached)."""
    def losses(ag, batch):
        out = fn(ag, batch)
        if not isinstance(out, Mapping):
            return out
        read = {}
        for k, v in out.items():
            try:
                read[k] = float(v.detach()) if hasattr(v, "detach") else float(v)
            except Exception:  # noqa: BLE001 - a value that is no number stays as it is, and fails
                read[k] = v
        return read

    return losses


def _sacd_case(name, *, seed=0, obs_dim=45, n_actions=5, size=16, eta=0.05, done_rate=0.2, alpha=None, lam=None,
               batch_seed=0, discount=0.99**3, hint=""):
    import torch

    from mergelab.agents import SACD
    from mergelab.training.methods import get_method

    cfg = get_method("sacd-lag-tm").agent_config(hidden_sizes=(32, 32))
    ag = SACD(obs_dim=obs_dim, n_actions=n_actions, config=cfg, seed=seed)
    with torch.no_grad():
        if alpha is not None:
            ag.log_alpha.fill_(float(np.log(alpha)))
        if lam is not None:
            ag.lagrange.lam.fill_(float(lam))
    batch = lesson_batch(obs_dim, n_actions, size, batch_seed, eta, done_rate, discount)
    stats = copy.deepcopy(ag).update(batch)  # the library's step on a copy: the losses before it
    want = {k: float(stats[k]) for k in _LOSS_KEYS}
    return Case(name, (ag, batch), want=want, hint=hint)


@named_answers
def check_sacd_losses(label: str, fn) -> None:
    """Exercise 06-2: ``fn(agent, batch) -> {loss name: tensor}``, the six losses of one update, against the
    losses :meth:`SACD.update` reports for the same agent and batch (taken on a copy of the agent)."""
    from mergelab.agents import SACD
    from mergelab.agents.lagrange import Lagrange

    if not callable(fn):
        return check_function(label, fn, [])
    cases = [
        _sacd_case("the lesson's batch: 16 transitions, eta 0.05"),
        _sacd_case("every window terminated", done_rate=1.1, batch_seed=1,
                   hint="with every window terminated, y = R and y_c = C"),
        _sacd_case("a limit eta that differs from one transition to the next", eta=np.linspace(0.0, 0.08, 16),
                   batch_seed=2, hint="each transition carries its own eta: average the limits of the batch"),
        _sacd_case("a large temperature (alpha 2) and lambda 3", alpha=2.0, lam=3.0, batch_seed=3, seed=1),
        _sacd_case("one transition, 3 actions, 7 observations", obs_dim=7, n_actions=3, size=1, seed=2,
                   batch_seed=4, lam=0.4, alpha=0.5),
        _sacd_case("64 transitions, no window terminated, lambda 0.5", size=64, done_rate=0.0, lam=0.5, alpha=0.3,
                   seed=3, batch_seed=5, discount=0.99),
    ]
    v = _losses_variant
    mistakes = [
        Mistake("clipped double Q takes the min of the two target critics, not the max (the max overestimates)",
                variant=lambda ag, b: v(ag, b, twin=lambda x, y: __import__("torch").max(x, y))),
        Mistake("the soft value of s' keeps the entropy term: V(s') = sum_a pi(a|s') [min_i Q_i(s', a) − alpha "
                "log pi(a|s')]", variant=lambda ag, b: v(ag, b, soft_value=False)),
        Mistake("the multiplier's loss is −lambda (Q_c − eta): you reversed its sign, so lambda would fall while "
                "the cost is above the limit", variant=lambda ag, b: v(ag, b, lam_sign=-1.0)),
        Mistake("take eta from the batch (batch.etas, one per transition), not from a setting",
                variant=lambda ag, b: v(ag, b, eta_of=lambda bb: bb.etas[:1])),
        Mistake("take eta from the batch (batch.etas, one per transition), not from a setting",
                variant=lambda ag, b: v(ag, b, eta_of=lambda bb: bb.etas.new_full((1,), 0.05))),
        Mistake("alpha's loss uses alpha = exp(log_alpha) (the gradient reaches log_alpha through it), not "
                "log_alpha itself", variant=lambda ag, b: v(ag, b, alpha_as="log")),
        Mistake("the temperature in the soft value is alpha = exp(log_alpha), not log_alpha",
                variant=lambda ag, b: v(ag, b, value_alpha="log")),
        Mistake("the policy loss is an expectation over the discrete policy, sum_a pi(a|s) [alpha log pi(a|s) − "
                "min_i Q_i(s, a) + lambda Q_c(s, a)]: no action is sampled, and the critics, alpha and lambda are "
                "held fixed in it",
                spot=lambda got, case: isinstance(got, Mapping) and set(got) == set(case.want) and all(
                    abs(float(got[k]) - case.want[k]) <= 1e-5 for k in case.want if k != "policy_loss")),
    ]
    check_function(label, _as_numbers(fn), cases, mistakes=mistakes, atol=1e-5, rtol=1e-5,
                   replaces=[(SACD, "update"), (Lagrange, "loss")],
                   hint="compare each loss with its equation above",
                   note=f"your six losses agree with SACD.update's on all {len(cases)} batches")


# ======================================================================================================
# Exercise 06-3: one step of the multiplier
# ======================================================================================================

def _lambda_variant(lam, cost_estimate, etas, lr, *, sign=1.0, project=True, eta_of=None):
    q = np.asarray(cost_estimate, float)
    e = np.asarray(etas, float) if eta_of is None else eta_of(np.asarray(etas, float))
    new = lam + sign * lr * (q.mean() - e.mean())
    return max(0.0, new) if project else new


def _lambda_library(lam, cost_estimate, etas, lr):
    """One plain gradient step on the :class:`Lagrange` object's loss, then its projection."""
    import torch

    from mergelab.agents.lagrange import Lagrange

    lg = Lagrange(init=float(lam), lr=float(lr))
    loss = lg.loss(torch.as_tensor(cost_estimate, dtype=torch.float64),
                   torch.as_tensor(etas, dtype=torch.float64))
    loss.backward()
    with torch.no_grad():
        lg.lam -= lr * lg.lam.grad
    lg.project()
    return lg.value


@named_answers
def check_lambda_step(label: str, fn) -> None:
    """Exercise 06-3: ``fn(lam, cost_estimate, etas, lr) -> new lambda`` against one gradient step on the
    Lagrange object's loss followed by its projection."""
    from mergelab.agents.lagrange import Lagrange

    rng = np.random.default_rng(6)
    cases = [
        Case("cost estimate above the limit", (1.0, np.array([0.10, 0.12, 0.08]), np.full(3, 0.05), 0.5)),
        Case("cost estimate below the limit", (1.0, np.array([0.02, 0.01, 0.03]), np.full(3, 0.05), 0.5)),
        Case("lambda near 0 and the cost well below the limit", (0.01, np.array([0.0, 0.01]), np.full(2, 0.08), 1.0),
             hint="lambda is a Lagrange multiplier: project it back onto lambda ≥ 0 after the step"),
        Case("a different limit for every transition", (0.5, rng.random(8) * 0.2, np.linspace(0.0, 0.06, 8), 0.3),
             hint="each transition carries its own eta: compare the mean cost estimate with the mean limit"),
        Case("a random batch of 32, lambda 2", (2.0, rng.random(32) * 0.3, rng.random(32) * 0.1, 0.1)),
        Case("lambda at 0 and the cost exactly at the limit", (0.0, np.full(4, 0.05), np.full(4, 0.05), 0.1)),
        Case("lambda 0 and the cost above the limit", (0.0, np.full(5, 0.3), np.full(5, 0.05), 0.2)),
    ]
    v = _lambda_variant
    mistakes = [
        Mistake("the sign is reversed: dJ/dlambda = −(Q_c − eta), and descent subtracts it, so lambda rises "
                "while the cost estimate is above the limit", variant=lambda *a: v(*a, sign=-1.0)),
        Mistake("the sign is reversed: dJ/dlambda = −(Q_c − eta), and descent subtracts it, so lambda rises "
                "while the cost estimate is above the limit", variant=lambda *a: v(*a, sign=-1.0, project=False)),
        Mistake("lambda is a Lagrange multiplier: project it back onto lambda ≥ 0 after the step, max(0, lambda)",
                variant=lambda *a: v(*a, project=False)),
        Mistake("take eta per transition (the etas you are given), not one limit from a setting",
                variant=lambda *a: v(*a, eta_of=lambda e: e[:1])),
        Mistake("take eta per transition (the etas you are given), not one limit from a setting",
                variant=lambda *a: v(*a, eta_of=lambda e: np.full(1, 0.05))),
    ]
    check_function(label, fn, cases, _lambda_library, mistakes=mistakes, atol=1e-6, rtol=1e-6,
                   replaces=[(Lagrange, "loss"), (Lagrange, "project")],
                   hint="lambda − lr · dJ/dlambda with J = −lambda (mean Q_c − mean eta), then max(0, ·)",
                   note=f"your step agrees with the Lagrange object's loss and projection on all {len(cases)} cases")
