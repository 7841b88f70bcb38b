"""Lagrangian SAC-Discrete (paper §V-A, Algorithm 2; docs/modelling.md#sacd).

One :meth:`SACD.update` on a batch of n-step transitions
``(s, a, R, C, s', discount = gamma**m, done)`` computes, with ``alpha`` the
temperature (the paper's xi), ``lambda`` the Lagrange multiplier and ``eta`` the
cost limit, every expectation over actions taken *exactly* under ``pi(.|s)``
(discrete SAC needs no sampled actions):

* soft value of the next state, from the target critics
  ``V(s') = sum_a pi(a|s') [min_i Q_targ,i(s', a) - alpha log pi(a|s')]``;
* critic targets ``y = R + discount (1 - done) V(s')`` and losses
  ``J_q,i = mean 1/2 (Q_i(s, a) - y)^2`` for the twin critics ``i = 1, 2``;
* cost critic target ``y_c = C + discount (1 - done) sum_a pi(a|s') Q_c,targ(s', a)``
  (built from the *costs*; no entropy term) and ``J_qc = mean 1/2 (Q_c(s, a) - y_c)^2``;
* policy loss ``J_pi = mean_s sum_a pi(a|s) [alpha log pi(a|s) - min_i Q_i(s, a) + lambda Q_c(s, a)]``;
* temperature loss ``G = mean_s sum_a pi(a|s) [-alpha (log pi(a|s) + H_target)]``
  with ``H_target = target_entropy_ratio * log |A|``;
* multiplier loss ``J_lambda = -lambda (mean Q_c - eta)``: gradient descent raises
  lambda while the cost estimate exceeds eta and lowers it otherwise;
  after each step lambda is projected onto ``lambda >= 0``.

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
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, fields

import numpy as np
import torch
from torch import nn

from mergelab.agents.fused import fused_update
from mergelab.agents.losses import actor_losses
from mergelab.agents.networks import CategoricalPolicy, QNetwork, space_dims
from mergelab.agents.replay import Batch, NStepReplayBuffer
from mergelab.agents.sacd_config import (  # noqa: F401 (re-exported)
    LAMBDA_COST_ESTIMATES,
    STORED_ACTIONS,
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
    """

    def __init__(self, name: str, value: float, update: int):
        self.name, self.value, self.update = name, value, update
        super().__init__(f"{name} is {value} at update {update}; the update was not applied")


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
    """

    def __init__(self, obs_dim: int, n_actions: int, config: SACDConfig | None = None, seed: int = 0):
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
        self.lam = torch.tensor(float(cfg.lambda_init) if cfg.constrained else 0.0, device=dev,
                                requires_grad=cfg.constrained)

        adam = torch.optim.Adam
        self.optimizers: dict[str, torch.optim.Optimizer] = {
            "policy": adam(self.policy.parameters(), lr=cfg.lr_policy),
            "q1": adam(self.q1.parameters(), lr=cfg.lr_critic),
            "q2": adam(self.q2.parameters(), lr=cfg.lr_critic),
            "alpha": adam([self.log_alpha], lr=cfg.lr_alpha),
        }
        if cfg.constrained:
            self.optimizers["qc"] = adam(self.qc.parameters(), lr=cfg.lr_cost_critic)
            self.optimizers["lambda"] = adam([self.lam], lr=cfg.lr_lambda)
        self.updates = 0
        self._act_rng = torch.Generator(device="cpu").manual_seed(self.seed)
        self.recent_episodes: list[tuple[float, float]] = []
        """(cost, eta) of the last training episodes, for the ``"episode"`` cost estimate."""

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
        """The Lagrange multiplier (0 in unconstrained mode)."""
        return self.lam.detach().item()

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

    # --------------------------------------------------------------- losses
    @torch.no_grad()
    def targets(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The critic target ``y`` and (constrained) cost critic target ``y_c``, each ``(B,)``."""
        _, probs, logp = self.policy.distribution(batch.next_obs)
        alpha = self.log_alpha.exp()
        q_next = torch.min(self.q1_target(batch.next_obs), self.q2_target(batch.next_obs))
        v_next = (probs * (q_next - alpha * logp)).sum(-1)
        bootstrap = batch.discounts * (1.0 - batch.dones)
        if not self.config.constrained:
            return batch.rewards - batch.costs + bootstrap * v_next, None
        y = batch.rewards + bootstrap * v_next
        vc_next = (probs * self.qc_target(batch.next_obs)).sum(-1)
        y_c = batch.costs + bootstrap * vc_next
        return y, y_c

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        """Every loss of one update, from the current parameters, plus statistics (detached)."""
        cfg = self.config
        y, y_c = self.targets(batch)
        a = batch.actions.long().unsqueeze(-1)
        q1_all, q2_all = self.q1(batch.obs), self.q2(batch.obs)
        out = {
            "q1_loss": 0.5 * (q1_all.gather(1, a).squeeze(1) - y).pow(2).mean(),
            "q2_loss": 0.5 * (q2_all.gather(1, a).squeeze(1) - y).pow(2).mean(),
        }
        _, probs, logp = self.policy.distribution(batch.obs)
        qc_all = self.qc(batch.obs) if cfg.constrained else None
        return actor_losses(self, batch, out, a, probs, logp, q1_all, q2_all, qc_all, y_c)

    def check_finite(self, losses: dict[str, float]) -> None:
        """Raise :class:`NonFiniteLossError` for the first loss (in order) that is NaN or infinite."""
        for name, value in losses.items():
            if not math.isfinite(value):
                raise NonFiniteLossError(name, value, self.updates)

    def record_episode(self, cost: float, eta: float) -> None:
        """Remember a finished training episode's undiscounted cost and its cost limit (the
        ``"episode"`` cost estimate averages the last :attr:`SACDConfig.episode_window` of them)."""
        self.recent_episodes.append((float(cost), float(eta)))
        del self.recent_episodes[:-self._episode_capacity()]

    def _episode_capacity(self) -> int:
        return self.config.episode_window

    def _episode_violations(self) -> torch.Tensor:
        """``(k, 2)`` tensor of the remembered episodes' (cost, eta)."""
        return torch.tensor(self.recent_episodes, dtype=self.lam.dtype, device=self.device).reshape(-1, 2)

    def multiplier_terms(self, batch: Batch, qc_i: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The multiplier each sample is charged with (``(B,)``, detached) and the multiplier loss
        ``J_lambda = -lambda mean_i (Q_c(s_i) - eta_i)``; ``qc_i`` is each sample's cost estimate and
        ``eta_i`` (``batch.etas``) the cost limit stored with that transition. With the ``"episode"``
        estimate the loss is ``-lambda (mean episode cost - mean eta)`` over the remembered episodes
        (zero before the first episode ends)."""
        lam = self.lam.detach().expand(qc_i.shape[0])
        if self.config.lambda_cost_estimate == "episode":
            ep = self._episode_violations()
            gap = (ep[:, 0] - ep[:, 1]).mean() if len(ep) else torch.zeros((), dtype=self.lam.dtype)
            return lam, -self.lam * gap
        return lam, -self.lam * (qc_i.mean() - batch.etas.mean())

    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step on every network, the temperature and the multiplier.

        Returns
        -------
        dict
            ``q1_loss, q2_loss, cost_loss, policy_loss, alpha_loss, lambda_loss`` (this
            update's losses), ``alpha, lambda`` (after the step), ``entropy`` (mean policy
            entropy on the batch, nats), ``qc_mean`` (the cost estimate compared with eta).
            In unconstrained mode ``cost_loss, lambda_loss, lambda, qc_mean`` are 0.

        Raises
        ------
        NonFiniteLossError
            If a loss is NaN or infinite; no parameter is changed then.
        """
        if self.config.fused_update:
            return fused_update(self, batch)
        out = self.losses(batch)
        loss_names = ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "lambda_loss")
        self.check_finite({name: out[name].detach().item() for name in loss_names if name in out})
        for opt in self.optimizers.values():
            opt.zero_grad(set_to_none=True)
        # the losses share no gradient path (targets, Q values in the policy loss, pi in the
        # temperature loss and Q_c in the multiplier loss are detached), so one backward pass
        # over their sum gives each parameter the gradient of its own loss
        sum(out[name] for name in loss_names if name in out).backward()
        if self.config.max_grad_norm is not None:
            for net in (self.policy, self.q1, self.q2, self.qc):
                if net is not None:
                    nn.utils.clip_grad_norm_(net.parameters(), self.config.max_grad_norm)
        for opt in self.optimizers.values():
            opt.step()
        with torch.no_grad():
            if self.config.constrained:
                self.lam.clamp_(min=0.0)  # projection onto lambda >= 0
            _polyak(self.q1_target, self.q1, self.config.tau)
            _polyak(self.q2_target, self.q2, self.config.tau)
            if self.qc is not None:
                _polyak(self.qc_target, self.qc, self.config.tau)
        self.updates += 1
        stats = {name: out[name].detach().item() if name in out else 0.0 for name in loss_names}
        stats.update(alpha=self.alpha, entropy=out["entropy"].item(),
                     qc_mean=out["qc_mean"].item() if "qc_mean" in out else 0.0)
        stats["lambda"] = self.lambda_
        return stats

    # ---------------------------------------------------------- checkpoints
    def _modules(self) -> dict[str, nn.Module]:
        mods = {"policy": self.policy, "q1": self.q1, "q2": self.q2,
                "q1_target": self.q1_target, "q2_target": self.q2_target}
        if self.qc is not None:
            mods.update(qc=self.qc, qc_target=self.qc_target)
        return mods

    def state_dict(self) -> dict:
        """Everything needed to resume exactly: networks, targets, optimisers, alpha, lambda,
        update count, the action sampler's RNG and the config (``torch.save``-able with
        ``weights_only=True``)."""
        return {
            "format": STATE_FORMAT,
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "seed": self.seed,
            "config": asdict(self.config),
            "networks": {k: m.state_dict() for k, m in self._modules().items()},
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "log_alpha": self.log_alpha.detach().clone(),
            "lambda": self.lam.detach().clone(),
            "updates": self.updates,
            "act_rng": self._act_rng.get_state(),
            "recent_episodes": torch.tensor(self.recent_episodes, dtype=torch.float64).reshape(-1, 2),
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
        for k, m in self._modules().items():
            m.load_state_dict(state["networks"][k])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
            self.lam.copy_(state["lambda"])
        for k, o in self.optimizers.items():  # deep copy: torch would share the moment tensors
            o.load_state_dict(copy.deepcopy(state["optimizers"][k]))
        self.updates = int(state["updates"])
        self._act_rng.set_state(state["act_rng"])
        recent = state.get("recent_episodes")  # absent in checkpoints written before it existed
        self.recent_episodes = [] if recent is None else [tuple(map(float, r)) for r in recent.tolist()]

    def policy_state(self) -> dict:
        """The policy alone (small, for ``data/``): shapes and weights; see :func:`load_policy`."""
        return {
            "format": POLICY_FORMAT,
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "hidden_sizes": tuple(self.config.hidden_sizes),
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.policy.state_dict().items()},
        }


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


@torch.no_grad()
def _polyak(target: nn.Module, online: nn.Module, tau: float) -> None:
    for pt, p in zip(target.parameters(), online.parameters()):
        pt.lerp_(p, tau)
