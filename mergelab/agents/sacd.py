"""Lagrangian SAC-Discrete (paper §V-A, Algorithm 2; docs/modelling.md#sacd).

One :meth:`SACD.update` on a batch of n-step transitions
``(s, a, R, C, s', discount = gamma**m, done, eta)`` computes, with ``alpha`` the
temperature (the paper's xi), ``lambda`` the Lagrange multiplier and ``eta`` the
cost limit stored with each transition, every expectation over actions taken
*exactly* under ``pi(.|s)`` (discrete SAC needs no sampled actions):

* soft value of the next state, from the target critics
  ``V(s') = sum_a pi(a|s') [min_i Q_targ,i(s', a) - alpha log pi(a|s')]``;
* critic targets ``y = R + discount (1 - done) V(s')`` and losses
  ``J_q,i = mean 1/2 (Q_i(s, a) - y)^2`` for the twin critics ``i = 1, 2``;
* cost critic target ``y_c = C + discount (1 - done) sum_a pi(a|s') Q_c,targ(s', a)``
  (built from the *costs*; no entropy term) and ``J_qc = mean 1/2 (Q_c(s, a) - y_c)^2``;
* policy loss ``J_pi = mean_s sum_a pi(a|s) [alpha log pi(a|s) - min_i Q_i(s, a) + lambda Q_c(s, a)]``;
* temperature loss ``G = mean_s sum_a pi(a|s) [-alpha (log pi(a|s) + H_target)]``
  with ``H_target = target_entropy_ratio * log |A|``;
* multiplier loss ``J_lambda = -lambda (mean Q_c - mean eta)``
  (:class:`~mergelab.agents.lagrange.Lagrange`, which owns lambda, its optimiser and
  the projection onto ``lambda >= 0``): gradient descent raises lambda while the
  cost estimate exceeds eta and lowers it otherwise;

then one gradient step on every loss and the Polyak update of the target critics.
The update reads top to bottom in :meth:`SACD.update`, the only implementation.

Unconstrained mode (the SACD baseline) has no cost critic and no lambda: it
learns from ``R - C``, the reward minus the cost.

Paper notes (where the paper's equations are loose or silent, and what this module does):

* The paper writes its policy loss with a single ``q_omega``; with twin critics
  we use ``min(Q_1, Q_2)`` in both the policy loss and the soft value (the
  standard clipped double-Q of SAC, the paper's stated reason for two critics).
* The targets (paper eqs. "target q", "target cost" and their n-step forms) have
  no terminal mask; we multiply the bootstrap by ``(1 - done)``, with ``done``
  set only by *termination*, never by the 30 s truncation.
* The n-step forms write ``gamma^n E_{s_{t+1}}[V(s_{t+n})]``; the subscript
  should read ``s_{t+n}``, and windows shortened by the episode end use
  ``gamma^m`` for the ``m`` steps actually summed. The authors' code used ``gamma``.
* The multiplier loss is written with ``Q_c(s_t, a_t)``, ``a_t`` from the replay
  buffer. By default (``lambda_cost_estimate="policy"``) we use the current
  policy's ``sum_a pi(a|s) Q_c(s, a)`` instead: the constraint is on the policy
  being learned, not on the old (exploring, shielded) actions in the buffer, and
  the expectation has lower variance. ``"batch"`` gives the paper's literal form.
* ``Q_c`` averaged over replay states is the discounted cost-to-go from states
  visited anywhere in an episode, not ``J_C`` from the initial state that the
  CMDP constrains; comparing it with ``eta`` is the paper's approximation
  (its eq. ``J_pi^C = Q_c(s_t, a_t)``), kept as the default. Measured on our runs,
  that average stays above a neutral user's eta for most of training (the buffer
  keeps the early, crash-prone states while the current policy's episodes cost
  almost nothing), so lambda only grows and eta hardly changes the policy.
  ``lambda_cost_estimate="episode"`` compares eta with the mean cost of recent
  training episodes instead (as OmniSafe's Lagrangian methods do with the episode
  cost), so that lambda falls again once the policy is within its limit.
* The temperature loss G(xi) is the paper's (which omits the expectation over
  ``s_t``; we average over the batch), with xi = exp(log xi) learned
  through its logarithm so it stays positive. The authors' target entropy
  ``-|A|`` (a continuous-SAC habit) is meaningless for a categorical policy,
  whose entropy lies in ``[0, log |A|]``; we use a fraction of ``log |A|``.
* With a shield, the buffer holds the *executed* action ``a^⊙`` (Algorithm 2,
  line 9), but ``V(s')`` and ``V_c(s')`` average over the raw ``pi(.|s')``: the
  critics value the unshielded policy from ``s'`` on, as in the paper. Then
  ``Q(s, a)`` of an action the shield always replaces at ``s`` is never trained,
  yet the policy loss and ``V(s')`` read it. ``stored_action="proposed"`` stores
  the policy's own action with the transition the shield made of it instead: the
  critics then learn the *shielded* MDP, in which proposing ``a`` at ``s`` leads
  to what the shield executes, so every value the policy reads is one the data
  trains (the paper's version stays the default).
* All losses are computed from the same parameters and then all optimisers step
  (Algorithm 2 lists the steps one after another; with learning rates of 1e-4 the
  difference is immaterial), so a non-finite loss leaves the agent untouched.

What makes the update fast on a CPU, measured with ``mergelab bench train``: the
eight network passes the algorithm needs (``pi`` and the target critics on ``s'``
without gradients, ``pi`` and the critics on ``s`` with them) and one backward pass
over the sum of the losses; then **one** Adam step for every parameter
(:func:`adam_step`, torch's fused Adam kernel over the optimisers' own state, so
checkpoints keep their format), **one** Polyak update of all target parameters, and
**one** read-out of the statistics. Running the networks as one batched ensemble
(stacked weights, ``vmap``, a shared wide first layer) measured no faster than the
separate ``(256 x 256)`` products, which already run near the machine's
matrix-product throughput. What is left is the precision of those products:
``update_precision="bfloat16"`` (ours, off by default) runs the update's hidden layers in
bfloat16 under torch's autocast, the output layers, losses, weights and Adam in float32;
on a CPU with bfloat16 instructions an update then costs less (data/speed/README.md).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, fields
from typing import Callable

import numpy as np
import torch
from torch import nn
from torch.optim.adam import adam as functional_adam

from mergelab.agents.lagrange import Bins, Lagrange
from mergelab.agents.loss_functions import (  # noqa: F401 (re-exported)
    LOSS_NAMES,
    check_loss_dict,
    check_losses,
    check_losses_fn,
    loss_names,
    losses_name,
)
from mergelab.agents.networks import CategoricalPolicy, QNetwork, space_dims
from mergelab.agents.replay import Batch, NStepReplayBuffer
from mergelab.agents.sacd_config import (  # noqa: F401 (re-exported)
    LAMBDA_COST_ESTIMATES,
    STORED_ACTIONS,
    UPDATE_PRECISIONS,
    SACDConfig,
)

STATE_FORMAT = "mergelab.sacd/1"
POLICY_FORMAT = "mergelab.policy/1"


class NonFiniteLossError(FloatingPointError):
    """A loss became NaN or infinite; the update was not applied.

    Attributes
    ----------
    name : str
        Which loss (``"q1_loss"``, ``"policy_loss"``, ...).
    value : float
        Its value.
    update : int
        How many updates had succeeded before this one.
    applied : bool
        False (SACD, Dueling DQN): the check came before the step, nothing changed. True: the
        learner only sees its losses after its step (Stable-Baselines3's PPO).
    """

    def __init__(self, name: str, value: float, update: int, applied: bool = False):
        self.name, self.value, self.update, self.applied = name, value, update, applied
        super().__init__(f"{name} is {value} at update {update}; the update was {'' if applied else 'not '}applied")


class SACD:
    """Lagrangian SAC-Discrete agent: twin soft Q critics, cost critic, categorical policy.

    Parameters
    ----------
    obs_dim : int
        Length of the flat observation.
    n_actions : int
        Number of discrete actions ``|A|``.
    config : SACDConfig, optional
        Hyperparameters (defaults of docs/modelling.md#sacd).
    seed : int
        Seeds the network initialisation and the action sampler (the global torch
        RNG is left untouched).
    multiplier_bins : Bins, optional
        One Lagrange multiplier per bin of eta instead of one (the risk-conditioned agent's table).
    losses : callable, optional
        ``losses(agent, batch) -> dict`` of scalar loss tensors with the keys of :func:`loss_names`, used by
        :meth:`update` in place of :func:`sacd_losses` (None: the library's); also the attribute ``losses``,
        which may be set later.
    """

    def __init__(self, obs_dim: int, n_actions: int, config: SACDConfig | None = None, seed: int = 0,
                 multiplier_bins: Bins | None = None, losses: Callable | None = None):
        self.losses = check_losses_fn(losses)
        for name, v, lo in (("obs_dim", obs_dim, 1), ("n_actions", n_actions, 2)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name}={v!r} must be an integer >= {lo}")
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.config = config if config is not None else SACDConfig()
        self.seed = int(seed)
        cfg, dev = self.config, torch.device(self.config.device)
        self.device = dev
        self.target_entropy = cfg.target_entropy_ratio * math.log(self.n_actions)

        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            h = cfg.hidden_sizes
            self.policy = CategoricalPolicy(self.obs_dim, self.n_actions, h).to(dev)
            self.q1 = QNetwork(self.obs_dim, self.n_actions, h).to(dev)
            self.q2 = QNetwork(self.obs_dim, self.n_actions, h).to(dev)
            self.qc = QNetwork(self.obs_dim, self.n_actions, h).to(dev) if cfg.constrained else None
        self.q1_target, self.q2_target = _frozen_copy(self.q1), _frozen_copy(self.q2)
        self.qc_target = _frozen_copy(self.qc) if self.qc is not None else None

        self.log_alpha = torch.tensor(math.log(cfg.init_alpha), device=dev, requires_grad=True)
        self.lagrange = Lagrange(cfg.lambda_init, cfg.lr_lambda, multiplier_bins, cfg.episode_window,
                                 dev) if cfg.constrained else None
        """The Lagrange multiplier (None in unconstrained mode)."""

        adam = torch.optim.Adam
        self.optimizers: dict[str, torch.optim.Optimizer] = {
            "policy": adam(self.policy.parameters(), lr=cfg.lr_policy),
            "q1": adam(self.q1.parameters(), lr=cfg.lr_critic),
            "q2": adam(self.q2.parameters(), lr=cfg.lr_critic),
            "alpha": adam([self.log_alpha], lr=cfg.lr_alpha),
        }
        if cfg.constrained:
            self.optimizers["qc"] = adam(self.qc.parameters(), lr=cfg.lr_cost_critic)
        self.updates = 0
        self._act_rng = torch.Generator(device="cpu").manual_seed(self.seed)

    @classmethod
    def from_spaces(cls, observation_space, action_space, config: SACDConfig | None = None,
                    seed: int = 0) -> "SACD":
        """Build an agent for a gymnasium ``Box`` observation space and ``Discrete`` action space."""
        return cls(*space_dims(observation_space, action_space), config, seed)

    def make_buffer(self, seed: int | None = None) -> NStepReplayBuffer:
        """A replay buffer matching this agent's config (capacity, n_step, gamma)."""
        cfg = self.config
        return NStepReplayBuffer(cfg.buffer_size, self.obs_dim, cfg.n_step, cfg.gamma,
                                 self.seed if seed is None else seed)

    # --------------------------------------------------------------- values
    @property
    def alpha(self) -> float:
        """The temperature xi = exp(log xi)."""
        return self.log_alpha.detach().exp().item()

    @property
    def lambda_(self) -> float:
        """The Lagrange multiplier (the table's mean for a table; 0 in unconstrained mode)."""
        return self.lagrange.value if self.lagrange is not None else 0.0

    # --------------------------------------------------------------- acting
    @torch.inference_mode()
    def act(self, obs: np.ndarray, greedy: bool = False) -> int | np.ndarray:
        """Choose an action for one observation (returns ``int``) or a batch (returns int64 array).

        ``greedy=False`` samples from ``pi(.|s)`` with the agent's own seeded generator.
        """
        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        single = x.ndim == 1
        if x.shape[-1] != self.obs_dim or x.ndim not in (1, 2):
            raise ValueError(f"obs has shape {tuple(x.shape)}; expected ({self.obs_dim},) or (B, {self.obs_dim})")
        x = x.reshape(-1, self.obs_dim)
        if greedy:
            a = self.policy.greedy(x)
        else:
            probs = torch.softmax(self.policy(x), dim=-1).cpu()
            a = torch.multinomial(probs, 1, generator=self._act_rng).squeeze(-1)
        a = a.cpu().numpy().astype(np.int64)
        return int(a[0]) if single else a

    # --------------------------------------------------------------- learning
    def update(self, batch: Batch) -> dict[str, float]:
        """One learning step of Algorithm 2 (lines 10-16) on ``batch``: every loss from the same parameters,
        one gradient step on each, ``lambda <- max(0, lambda)``, the Polyak update of the target critics.

        The losses are :func:`sacd_losses`'s, or those of the agent's own ``losses`` function (see
        :class:`SACD`). Returns ``q1_loss, q2_loss, cost_loss, policy_loss, alpha_loss, lambda_loss`` (the
        losses before the step), ``alpha, entropy`` (mean entropy of pi on the batch, nats), ``qc_mean`` (the
        cost estimate compared with eta) and ``lambda`` (after the step); unconstrained, the cost and
        multiplier entries are 0. Raises :class:`NonFiniteLossError` on a NaN or infinite loss, before
        anything changes, and ``ValueError`` if a custom ``losses`` function returns other keys.
        """
        cfg, lagrange = self.config, self.lagrange
        constrained = lagrange is not None
        # bfloat16: the forward passes' hidden layers multiply in bfloat16, the rest stays float32
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=cfg.update_precision == "bfloat16"):
            if self.losses is None:
                losses, neg_entropy, qc_i = _losses(self, batch)
            else:
                losses = check_loss_dict(self.losses(self, batch), self.losses, loss_names(constrained))
                neg_entropy, qc_i = _diagnostics(self, batch)
        values = torch.stack([loss.detach() for loss in losses.values()])
        if not bool(torch.isfinite(values).all()):  # before anything changes
            name, value = next((n, v) for n, v in zip(losses, values.tolist()) if not math.isfinite(v))
            raise NonFiniteLossError(name, value, self.updates)

        # the losses share no gradient path (the targets, the critics in the policy loss, pi in the
        # temperature loss and Q_c in the multiplier loss are held fixed), so one backward pass over
        # their sum gives each parameter the gradient of its own loss; then one Adam step for all
        optimizers = [*self.optimizers.values(), *([lagrange.optimizer] if constrained else [])]
        for p in (p for opt in optimizers for group in opt.param_groups for p in group["params"]):
            p.grad = None
        sum(losses.values()).backward()
        if cfg.max_grad_norm is not None:
            for net in (self.policy, self.q1, self.q2, self.qc):
                if net is not None:
                    nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
        adam_step(optimizers)
        with torch.no_grad():
            if constrained:
                lagrange.project()  # lambda <- max(0, lambda)
            pairs = [(self.q1_target, self.q1), (self.q2_target, self.q2)]
            pairs += [(self.qc_target, self.qc)] if constrained else []
            torch._foreach_lerp_([p for target, _ in pairs for p in target.parameters()],  # Polyak: target +=
                                 [p for _, online in pairs for p in online.parameters()], cfg.tau)  # tau (online - target)
        self.updates += 1

        # the statistics, read out of the tensors at once
        read = torch.cat([values, torch.stack([-neg_entropy.mean(), qc_i.mean() if constrained
                                               else torch.zeros(())])]).tolist()
        stats = dict.fromkeys(LOSS_NAMES, 0.0) | dict(zip(losses, read[:-2]))
        return stats | {"alpha": self.alpha, "entropy": read[-2], "qc_mean": read[-1], "lambda": self.lambda_}

    def end_episode(self, cost: float, eta: float) -> None:
        """A training episode ended with undiscounted ``cost`` under the limit ``eta`` (the multiplier's
        episode-cost estimate remembers it)."""
        if self.lagrange is not None:
            self.lagrange.record_episode(cost, eta)

    def stats(self, mean: Callable[[str], float]) -> dict[str, float]:
        """The log columns of an epoch; ``mean(key)`` is the epoch's mean of an :meth:`update` statistic."""
        return {"lambda": self.lambda_, "alpha": self.alpha, "q_loss": (mean("q1_loss") + mean("q2_loss")) / 2,
                "cost_loss": mean("cost_loss"), "policy_loss": mean("policy_loss"),
                "alpha_loss": mean("alpha_loss"), "entropy": mean("entropy"), "qc": mean("qc_mean"),
                "updates": self.updates}

    # ---------------------------------------------------------- checkpoints
    def networks(self) -> dict[str, nn.Module]:
        """The networks by name: policy, critics, their targets (and the cost critic's)."""
        mods = {"policy": self.policy, "q1": self.q1, "q2": self.q2,
                "q1_target": self.q1_target, "q2_target": self.q2_target}
        if self.qc is not None:
            mods.update(qc=self.qc, qc_target=self.qc_target)
        return mods

    def state_dict(self) -> dict:
        """Everything needed to resume exactly: networks, targets, optimisers, alpha, lambda,
        update count, the action sampler's RNG and the config (``torch.save``-able with
        ``weights_only=True``)."""
        optimizers = {k: o.state_dict() for k, o in self.optimizers.items()}
        lagrange = self.lagrange.state_dict() if self.lagrange is not None else None
        if lagrange is not None:
            optimizers["lambda"] = lagrange["optimizer"]
        return {
            "format": STATE_FORMAT,
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "seed": self.seed,
            "config": asdict(self.config),
            "networks": {k: m.state_dict() for k, m in self.networks().items()},
            "optimizers": optimizers,
            "log_alpha": self.log_alpha.detach().clone(),
            "lambda": lagrange["lambda"] if lagrange is not None else torch.zeros(()),
            "updates": self.updates,
            "act_rng": self._act_rng.get_state(),
            "recent_episodes": lagrange["episodes"] if lagrange is not None else torch.zeros((0, 2),
                                                                                          dtype=torch.float64),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`. The checkpoint's hyperparameters replace this agent's;
        its shapes (obs_dim, n_actions, hidden_sizes, constrained) must match.

        Raises
        ------
        ValueError
            If ``state`` is not a SACD state or its shapes differ from this agent's.
        """
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            found = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise ValueError(f"state format={found!r}; expected {STATE_FORMAT!r}")
        theirs_cfg = SACDConfig(**{f.name: state["config"][f.name] for f in fields(SACDConfig)
                                   if f.name in state["config"]})
        mine = (self.obs_dim, self.n_actions, self.config.hidden_sizes, self.config.constrained)
        theirs = (state["obs_dim"], state["n_actions"], theirs_cfg.hidden_sizes, theirs_cfg.constrained)
        if mine != theirs:
            raise ValueError(f"checkpoint has (obs_dim, n_actions, hidden_sizes, constrained)={theirs}; "
                             f"this agent has {mine}")
        self.config = theirs_cfg
        self.target_entropy = theirs_cfg.target_entropy_ratio * math.log(self.n_actions)
        for k, m in self.networks().items():
            m.load_state_dict(state["networks"][k])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        for k, o in self.optimizers.items():  # deep copy: torch would share the moment tensors
            o.load_state_dict(copy.deepcopy(state["optimizers"][k]))
        if self.lagrange is not None:  # "recent_episodes" is absent in checkpoints written before it existed
            self.lagrange.load_state_dict({"lambda": state["lambda"], "optimizer": state["optimizers"]["lambda"],
                                           "episodes": state.get("recent_episodes")})
        self.updates = int(state["updates"])
        self._act_rng.set_state(state["act_rng"])

    def policy_state(self) -> dict:
        """The policy alone (small, for ``data/``): shapes and weights; see :func:`load_policy`."""
        return {
            "format": POLICY_FORMAT,
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "hidden_sizes": tuple(self.config.hidden_sizes),
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.policy.state_dict().items()},
        }


def sacd_losses(agent: SACD, batch: Batch) -> dict[str, torch.Tensor]:
    """The losses of one :meth:`SACD.update` of ``agent`` on ``batch`` (the module docstring's equations), as
    scalar tensors that still carry their gradients: ``q1_loss, q2_loss, policy_loss, alpha_loss``, and
    ``cost_loss, lambda_loss`` when the agent is constrained (the keys of :func:`loss_names`).

    This is the function ``SACD.update`` uses unless the agent was given its own (``SACD(..., losses=fn)``,
    ``fn(agent, batch)`` returning the same keys); it computes nothing else and changes nothing.
    """
    return _losses(agent, batch)[0]


def _losses(agent: SACD, batch: Batch):
    """The losses, the policy's negative entropy per state and the cost estimate per state (for the statistics)."""
    cfg, lagrange = agent.config, agent.lagrange
    constrained = lagrange is not None
    a = batch.actions.long().unsqueeze(-1)

    # targets, from the target critics and the current policy at s' (no gradient)
    with torch.no_grad():
        logp_next = torch.log_softmax(agent.policy(batch.next_obs), dim=-1)
        probs_next = logp_next.exp()
        q_next = torch.min(agent.q1_target(batch.next_obs), agent.q2_target(batch.next_obs))
        v_next = (probs_next * (q_next - agent.log_alpha.exp() * logp_next)).sum(-1)  # soft value V(s')
        bootstrap = batch.discounts * (1.0 - batch.dones)  # gamma**m, 0 after termination
        if constrained:
            y = batch.rewards + bootstrap * v_next
            y_c = batch.costs + bootstrap * (probs_next * agent.qc_target(batch.next_obs)).sum(-1)
        else:  # the SACD baseline learns from reward - cost
            y = batch.rewards - batch.costs + bootstrap * v_next

    # critic losses, on s
    logits, q1_all, q2_all = agent.policy(batch.obs), agent.q1(batch.obs), agent.q2(batch.obs)
    qc_all = agent.qc(batch.obs) if constrained else None
    q1_loss = 0.5 * (q1_all.gather(1, a).squeeze(1) - y).pow(2).mean()
    q2_loss = 0.5 * (q2_all.gather(1, a).squeeze(1) - y).pow(2).mean()
    logp = torch.log_softmax(logits, dim=-1)
    probs = logp.exp()

    # policy loss: alpha log pi - min Q (+ lambda Q_c) per action, weighted by pi; the critics held fixed
    alpha = agent.log_alpha.exp()
    inner = alpha.detach() * logp - torch.min(q1_all, q2_all).detach()
    cost_loss = lambda_loss = qc_i = None
    if constrained:
        cost_loss = 0.5 * (qc_all.gather(1, a).squeeze(1) - y_c).pow(2).mean()
        qc = qc_all.detach()
        if cfg.lambda_cost_estimate == "batch":  # the paper's Q_c(s, a) at the buffer's actions
            qc_i = qc.gather(1, a).squeeze(1)
        else:  # the current policy's cost (logged, not used, by the episode estimate)
            qc_i = (probs.detach() * qc).sum(-1)
        lambda_loss = (lagrange.episode_loss() if cfg.lambda_cost_estimate == "episode"
                       else lagrange.loss(qc_i, batch.etas))  # each transition brings its own eta
        inner = inner + lagrange.multiplier(batch.etas).unsqueeze(-1) * qc
    policy_loss = (probs * inner).sum(-1).mean()

    # temperature loss: alpha rises while the entropy is below its target
    neg_entropy = (probs.detach() * logp.detach()).sum(-1)
    alpha_loss = -(alpha * (neg_entropy + agent.target_entropy)).mean()

    losses = {n: v for n, v in zip(LOSS_NAMES, (q1_loss, q2_loss, cost_loss, policy_loss, alpha_loss,
                                                lambda_loss)) if v is not None}
    return losses, neg_entropy, qc_i


@torch.no_grad()
def _diagnostics(agent: SACD, batch: Batch):
    """The statistics the library's losses give beside them, for a custom losses function."""
    _, neg_entropy, qc_i = _losses(agent, batch)
    return neg_entropy, qc_i


def adam_step(optimizers) -> None:
    """One Adam step of every optimiser in ``optimizers`` (``torch.optim.Adam``), as few fused calls.

    The parameter groups with the same settings go into one call of torch's fused Adam kernel;
    the state (``step``, ``exp_avg``, ``exp_avg_sq``) is each optimiser's own, created as
    ``torch.optim.Adam`` creates it, so ``state_dict`` / ``load_state_dict`` are unchanged. (One
    ``step()`` per optimiser, parameter by parameter, costs several times more.)

    Raises
    ------
    ValueError
        If a group uses amsgrad, decoupled weight decay or a tensor learning rate.
    """
    calls: dict[tuple, list[list[torch.Tensor]]] = {}
    for opt in optimizers:
        for group in opt.param_groups:
            if group["amsgrad"] or group.get("decoupled_weight_decay", False) or torch.is_tensor(group["lr"]):
                raise ValueError("adam_step supports plain Adam groups "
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


def load_policy(state: dict) -> CategoricalPolicy:
    """Rebuild a :class:`CategoricalPolicy` from :meth:`SACD.policy_state` (in eval mode).

    Raises
    ------
    ValueError
        If ``state`` is not a policy state, or its weights do not fit its shapes.
    """
    if not isinstance(state, dict) or state.get("format") != POLICY_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"policy format={found!r}; expected {POLICY_FORMAT!r}")
    policy = CategoricalPolicy(int(state["obs_dim"]), int(state["n_actions"]), tuple(state["hidden_sizes"]))
    try:
        policy.load_state_dict(state["state_dict"])
    except RuntimeError as err:  # missing keys or wrong tensor shapes
        raise ValueError(f"policy weights do not match its declared shapes: {err}") from None
    return policy.eval()


def _frozen_copy(net: nn.Module) -> nn.Module:
    target = copy.deepcopy(net)
    for p in target.parameters():
        p.requires_grad_(False)
    return target
