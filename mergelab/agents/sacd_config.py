"""The hyperparameters of (Lagrangian) SAC-Discrete (:mod:`mergelab.agents.sacd`), one documented field each.

Defaults come from docs/modelling.md#sacd and the paper's hyperparameter table; the fields the paper
leaves open are marked *(ours)*, and the paper notes of :mod:`mergelab.agents.sacd` give the reasons
where a field departs from the paper.
"""

from __future__ import annotations

from dataclasses import dataclass


from mergelab.core.checks import check_integer, check_number, is_integer

LAMBDA_COST_ESTIMATES = ("policy", "batch", "episode")
"""What the multiplier compares with eta (:attr:`SACDConfig.lambda_cost_estimate`)."""
STORED_ACTIONS = ("executed", "proposed")
"""Which action of a shielded step the buffer stores (:attr:`SACDConfig.stored_action`)."""
UPDATE_PRECISIONS = ("float32", "bfloat16")
"""The precisions of an update's hidden-layer products (:attr:`SACDConfig.update_precision`)."""


@dataclass
class SACDConfig:
    """Hyperparameters of (Lagrangian) SAC-Discrete; defaults from docs/modelling.md#sacd and the paper's Table.

    Fields the paper leaves open are marked *(ours)*.
    """

    hidden_sizes: tuple[int, ...] = (256, 256)
    """Hidden layer widths of every network (policy, critics, cost critic); ReLU between."""

    lr_policy: float = 1e-4
    """Adam learning rate of the policy (paper: alpha_theta = 1e-4)."""

    lr_critic: float = 1e-4
    """Adam learning rate of each soft Q critic (paper: alpha_omega = 1e-4)."""

    lr_cost_critic: float = 1e-4
    """Adam learning rate of the cost critic (paper: alpha_omega_c = 1e-4). 0 freezes it."""

    lr_alpha: float = 1e-4
    """Adam learning rate of log-temperature (paper: alpha_xi = 1e-4)."""

    lr_lambda: float = 1e-4
    """Adam learning rate of the Lagrange multiplier (paper: alpha_lambda = 1e-4). Adam
    normalises the gradient -(Q_c - eta): lambda moves about lr per update whatever the size
    of the violation, and after Q_c crosses eta its momentum and second moment keep it moving
    the old way, slowly, for tens of updates (tests/test_sacd.py shows it)."""

    gamma: float = 0.99
    """Discount factor; an m-step transition bootstraps with gamma**m."""

    n_step: int = 1
    """Steps per transition: 1 for SACD-λ and SACD-λ-M, 3 for SACD-λ-TM."""

    tau: float = 0.005
    """Polyak rate Gamma of the target networks, target <- tau*online + (1-tau)*target
    after every update *(ours: the paper does not give it; 0.005 is SAC's usual value,
    a target time constant of 200 updates)*."""

    target_entropy_ratio: float = 0.5
    """Target entropy as a fraction of the maximum, H_target = ratio * log|A|
    *(ours)*. 0.5 * log 5 = 0.80 nats, e.g. about 80 % on the preferred action: enough
    exploration, yet a policy that can commit to merging. (0.98, as in Christodoulou's
    SAC-Discrete, keeps the policy near uniform; -|A| is meaningless here.)"""

    init_alpha: float = 0.1
    """Initial temperature *(ours)*. With alpha = 1 the per-step entropy bonus (up to
    log 5 = 1.6) would dwarf the per-step reward (+0.1 / -0.5) and pay the agent to dawdle
    until the time limit; at lr 1e-4 it would take ~1e4 updates to shrink."""

    constrained: bool = True
    """True: cost critic and Lagrange multiplier (SACD-λ...). False: the SACD baseline,
    which learns from reward - cost."""

    lambda_init: float = 1.0
    """Initial Lagrange multiplier lambda_0 (paper: 1.0). lambda is kept >= 0 by
    *projection*, lambda <- max(0, lambda) after each Adam step, rather than by a softplus:
    it is the projected dual ascent that the paper's Lemma 1 / Theorem 2 analyse, lambda can
    reach exactly 0 when the constraint is slack (a softplus only approaches 0, and its
    gradient vanishes there, so a multiplier near 0 would react slowly when costs rise again)."""

    lambda_cost_estimate: str = "policy"
    """Cost estimate in the multiplier loss: ``"policy"`` uses sum_a pi(a|s) Q_c(s,a) (the
    current policy's cost, default, ours); ``"batch"`` uses Q_c(s, a) at the buffer's actions
    (the paper's literal eq.); ``"episode"`` uses the mean undiscounted cost of the last
    :attr:`episode_window` training episodes against the mean of their own eta *(ours: the
    limit then means what a user reads it as, the expected cost of one episode; see the
    paper notes of :mod:`mergelab.agents.sacd`)*. The policy loss keeps ``lambda Q_c`` in every mode."""

    episode_window: int = 50
    """Training episodes the ``"episode"`` cost estimate averages *(ours)*; the risk-conditioned
    agent keeps this many times its number of eta bins (about this many per bin)."""

    buffer_size: int = 100_000
    """Replay buffer capacity (paper: 1e5)."""

    batch_size: int = 256
    """Minibatch size (paper: 256)."""

    learning_starts: int = 1_000
    """Environment steps collected before the first update *(ours)*; used by the trainer."""

    update_every: int = 1
    """Environment steps between rounds of updates *(ours)*; used by the trainer."""

    gradient_steps: int = 1
    """Updates per round *(ours)*; one update per environment step by default."""

    max_grad_norm: float | None = None
    """If set, clip each network's gradient to this L2 norm before its step *(ours; off)*."""

    stored_action: str = "executed"
    """Which action of a shielded step the replay buffer stores: ``"executed"`` (default, the
    paper's Algorithm 2, line 9: the shield's replacement ``a^⊙``) or ``"proposed"`` (the policy's
    own ``a_raw``, with the transition the shield made of it) *(ours, off by default; see the
    paper notes of :mod:`mergelab.agents.sacd`)*. Without a shield both are the same action."""

    update_precision: str = "float32"
    """The precision of the hidden layers' matrix products in an update: ``"float32"`` (default, every
    committed run) or ``"bfloat16"`` *(ours, a speed lever)*: the update's forward passes run under torch's
    autocast, so the hidden layers multiply in bfloat16 (8 bits of mantissa) while the output layers, the
    losses, their gradients' accumulation into the float32 weights and Adam stay float32; acting and
    evaluating stay float32 throughout. On a CPU with bfloat16 instructions (AVX512-BF16 or AMX) an
    update costs less, by how much varies with the machine and its load
    (``mergelab bench train --update-precision bfloat16``); on one without them it can cost more
    (:func:`~mergelab.bench.update_cost.bfloat16_is_faster` tells which)."""

    device: str = "cpu"
    """Torch device of the networks."""

    def __post_init__(self) -> None:
        if isinstance(self.hidden_sizes, (str, bytes)) or not hasattr(self.hidden_sizes, "__iter__"):
            raise ValueError(f"hidden_sizes={self.hidden_sizes!r} must be positive integers")
        self.hidden_sizes = tuple(self.hidden_sizes)
        if not self.hidden_sizes or any(not is_integer(h) or h < 1 for h in self.hidden_sizes):
            raise ValueError(f"hidden_sizes={self.hidden_sizes!r} must be positive integers")
        self.hidden_sizes = tuple(int(h) for h in self.hidden_sizes)
        for name in ("lr_policy", "lr_critic", "lr_cost_critic", "lr_alpha", "lr_lambda"):
            check_number(name, getattr(self, name), 0.0, expected="a finite learning rate >= 0")
        check_number("gamma", self.gamma, 0.0, 1.0, expected="a number in [0, 1]")
        check_number("tau", self.tau, 0.0, 1.0, expected="a number in [0, 1]")
        check_number("target_entropy_ratio", self.target_entropy_ratio, 0.0, 1.0, expected="a number in [0, 1]")
        check_number("init_alpha", self.init_alpha, 1e-12, expected="a finite number > 0")
        check_number("lambda_init", self.lambda_init, 0.0)
        if self.lambda_cost_estimate not in LAMBDA_COST_ESTIMATES:
            raise ValueError(
                f"lambda_cost_estimate={self.lambda_cost_estimate!r}; expected one of {LAMBDA_COST_ESTIMATES}"
            )
        for name in ("n_step", "buffer_size", "batch_size", "update_every", "gradient_steps", "episode_window"):
            setattr(self, name, check_integer(name, getattr(self, name), 1))
        self.learning_starts = check_integer("learning_starts", self.learning_starts, 0)
        if self.stored_action not in STORED_ACTIONS:
            raise ValueError(f"stored_action={self.stored_action!r}; expected one of {STORED_ACTIONS}")
        if self.update_precision not in UPDATE_PRECISIONS:
            raise ValueError(f"update_precision={self.update_precision!r}; expected one of {UPDATE_PRECISIONS}")
        if self.max_grad_norm is not None:
            check_number("max_grad_norm", self.max_grad_norm, 1e-12, expected="None or a finite number > 0")


__all__ = ["LAMBDA_COST_ESTIMATES", "STORED_ACTIONS", "UPDATE_PRECISIONS", "SACDConfig"]
