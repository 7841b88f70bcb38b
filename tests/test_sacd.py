"""Lagrangian SAC-Discrete: targets, losses, the multiplier, determinism, checkpoints, its methods."""

import io
import math

import numpy as np
import pytest
import torch

from mergelab.agents import (
    SACD,
    NonFiniteLossError,
    NStepReplayBuffer,
    SACDConfig,
    load_policy,
)
from mergelab.agents.replay import Batch
from mergelab.training.methods import METHODS, SACD as SACD_LEARNER, get_method

OBS_DIM, N_ACTIONS = 4, 5
SMALL = dict(hidden_sizes=(16, 16))


def agent(seed: int = 0, **cfg) -> SACD:
    return SACD(OBS_DIM, N_ACTIONS, SACDConfig(**{**SMALL, **cfg}), seed=seed)


def random_batch(size: int = 32, seed: int = 0, reward: float | None = None, cost: float | None = None,
                 done: float = 0.0, eta: float = 0.05) -> Batch:
    g = torch.Generator().manual_seed(seed)
    full = lambda v: torch.full((size,), float(v))  # noqa: E731
    return Batch(
        obs=torch.randn(size, OBS_DIM, generator=g),
        actions=torch.randint(0, N_ACTIONS, (size,), generator=g),
        rewards=full(reward) if reward is not None else torch.randn(size, generator=g),
        costs=full(cost) if cost is not None else torch.rand(size, generator=g),
        next_obs=torch.randn(size, OBS_DIM, generator=g),
        discounts=full(0.99),
        dones=full(done),
        etas=full(eta),
    )


def set_constant(net: torch.nn.Module, values) -> None:
    """Make a Q network output ``values`` (one per action) for every state."""
    last = net.body[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.as_tensor(values, dtype=torch.float32).expand_as(last.bias))


def soft_value(ag: SACD, next_obs: torch.Tensor):
    """From scratch: V(s') and V_c(s') under pi, from the target networks."""
    with torch.no_grad():
        logits = ag.policy(next_obs)
        p, logp = torch.softmax(logits, -1), torch.log_softmax(logits, -1)
        q = torch.min(ag.q1_target(next_obs), ag.q2_target(next_obs))
        v = (p * (q - ag.alpha * logp)).sum(-1)
        vc = (p * ag.qc_target(next_obs)).sum(-1) if ag.qc_target is not None else None
    return v, vc


# --------------------------------------------------------------- the multiplier
@pytest.mark.parametrize("estimate", ["policy", "batch"])
def test_lambda_rises_above_eta_falls_below_and_stays_nonnegative(estimate):
    def frozen(qc_value: float, **cfg) -> SACD:
        ag = agent(lr_cost_critic=0.0, lr_lambda=1e-3, lambda_cost_estimate=estimate, **cfg)
        set_constant(ag.qc, qc_value)  # frozen cost critic: Q_c = qc_value everywhere
        return ag

    batch = random_batch()
    above = frozen(1.0)  # Q_c > eta
    lams = [above.lambda_] + [above.update(batch)["lambda"] for _ in range(20)]
    assert all(b > a for a, b in zip(lams, lams[1:])), lams
    below = frozen(0.0)  # Q_c < eta
    lams = [below.lambda_] + [below.update(batch)["lambda"] for _ in range(20)]
    assert all(b < a for a, b in zip(lams, lams[1:])), lams
    # switching sides: Adam's momentum carries lambda on for a while (and its second moment,
    # filled by |Q_c - eta| = 0.95, makes the steps of |Q_c - eta| = 0.05 small), then it turns
    set_constant(above.qc, 0.0)
    peak = above.lambda_
    lams = [above.update(batch)["lambda"] for _ in range(150)]
    assert lams[-1] < peak and all(b < a for a, b in zip(lams[50:], lams[51:])), lams
    # never below 0: projected onto lambda >= 0, and it reaches 0 exactly
    low = frozen(0.0, lambda_init=0.004)
    lams = [low.update(batch)["lambda"] for _ in range(30)]
    assert min(lams) >= 0.0 and lams[-1] == 0.0, lams


def test_lambda_penalty_steers_the_policy_away_from_costly_actions():
    ag = agent(lr_critic=0.0, lr_cost_critic=0.0, lr_policy=1e-2, lr_lambda=0.0, lambda_init=1.0)
    for net in (ag.q1, ag.q2):
        set_constant(net, 0.0)
    set_constant(ag.qc, [5.0, 0.0, 0.0, 0.0, 0.0])  # action 0 is expensive
    batch = random_batch(64)
    p0 = ag.policy.distribution(batch.obs)[1][:, 0].mean().item()
    for _ in range(30):
        ag.update(batch)
    p1 = ag.policy.distribution(batch.obs)[1][:, 0].mean().item()
    assert p1 < 0.5 * p0


# ------------------------------------------------------------------- targets
def losses_for_targets(ag: SACD, batch: Batch, y, y_c) -> dict[str, float]:
    """The critic losses that targets ``y`` and ``y_c`` give with the agent's current critics."""
    rows, a = torch.arange(len(batch.actions)), batch.actions
    with torch.no_grad():
        out = {"q1_loss": 0.5 * ((ag.q1(batch.obs)[rows, a] - y) ** 2).mean().item(),
               "q2_loss": 0.5 * ((ag.q2(batch.obs)[rows, a] - y) ** 2).mean().item()}
        if y_c is not None:
            out["cost_loss"] = 0.5 * ((ag.qc(batch.obs)[rows, a] - y_c) ** 2).mean().item()
    return out


def assert_update_used_targets(ag: SACD, batch: Batch, y, y_c) -> None:
    """One update reports the critic losses of exactly these targets (from the parameters before it)."""
    want = losses_for_targets(ag, batch, y, y_c)
    got = ag.update(batch)
    for name, value in want.items():
        assert got[name] == pytest.approx(value, rel=1e-5, abs=1e-7), name


def test_cost_critic_target_is_built_from_costs_not_rewards():
    # terminal transitions: the target is the immediate signal alone
    ag, batch = agent(), random_batch(reward=5.0, cost=0.3, done=1.0)
    assert_update_used_targets(ag, batch, torch.full((32,), 5.0), torch.full((32,), 0.3))
    # bootstrapped transitions: cost + discount * sum_a pi(a|s') Q_c,targ(s', a)
    ag, batch = agent(), random_batch(reward=5.0, cost=0.3, done=0.0)
    set_constant(ag.qc_target, [0.1, 0.2, 0.3, 0.4, 0.5])
    v, vc = soft_value(ag, batch.next_obs)
    right = losses_for_targets(ag, batch, 5.0 + 0.99 * v, 0.3 + 0.99 * vc)["cost_loss"]
    from_rewards = losses_for_targets(ag, batch, 5.0 + 0.99 * v, 5.0 + 0.99 * vc)["cost_loss"]
    assert from_rewards != pytest.approx(right, rel=1e-3)  # the check below tells the two apart
    assert_update_used_targets(ag, batch, 5.0 + 0.99 * v, 0.3 + 0.99 * vc)
    # unconstrained SACD learns from reward - cost
    un = agent(constrained=False)
    assert_update_used_targets(un, random_batch(reward=5.0, cost=0.3, done=1.0), torch.full((32,), 4.7), None)


@pytest.mark.parametrize("n", [1, 3])
@pytest.mark.parametrize("end", ["terminated", "truncated"])
def test_n_step_target_matches_hand_computation(n, end):
    """A scripted 5-step episode through the buffer and the agent's update, against targets by hand."""
    gamma = 0.9
    ag = agent(gamma=gamma, n_step=n)
    buf = NStepReplayBuffer(10, OBS_DIM, n=n, gamma=gamma, seed=0)
    states = [np.full(OBS_DIM, 0.1 * k, dtype=np.float32) for k in range(6)]
    r, c = [1.0, 2.0, 3.0, 4.0, 5.0], [0.1, 0.2, 0.0, 0.5, 0.1]
    for t in range(5):
        buf.add(states[t], t, r[t], c[t], states[t + 1], end == "terminated" and t == 4,
                end == "truncated" and t == 4)
    batch = buf.batch_at(np.arange(len(buf)))
    if n == 1:
        R, C = r, c
        disc, nxt = [0.9] * 5, [1, 2, 3, 4, 5]
        done = [0, 0, 0, 0, 1]
    else:
        R = [5.23, 7.94, 10.65, 8.5, 5.0]
        C = [0.28, 0.605, 0.531, 0.59, 0.1]
        disc, nxt = [0.729, 0.729, 0.729, 0.81, 0.9], [3, 4, 5, 5, 5]
        done = [0, 0, 1, 1, 1]
    if end == "truncated":
        done = [0] * 5  # truncation bootstraps
    v, vc = soft_value(ag, torch.as_tensor(np.stack([states[k] for k in nxt])))
    mask = 1.0 - torch.tensor(done, dtype=torch.float32)
    expect_y = torch.tensor(R) + torch.tensor(disc) * mask * v
    expect_yc = torch.tensor(C) + torch.tensor(disc) * mask * vc
    assert torch.allclose(batch.rewards, torch.tensor(R)) and torch.allclose(batch.costs, torch.tensor(C))
    assert torch.allclose(batch.discounts, torch.tensor(disc)) and torch.equal(batch.dones, 1 - mask)
    assert_update_used_targets(ag, batch, expect_y, expect_yc)


def test_losses_match_a_from_scratch_computation():
    ag = agent(lambda_init=0.7)
    b = random_batch(16, seed=3, eta=0.02)
    with torch.no_grad():
        v, vc = soft_value(ag, b.next_obs)
        y, y_c = b.rewards + 0.99 * v, b.costs + 0.99 * vc
        a = b.actions
        q1, q2, qc = ag.q1(b.obs), ag.q2(b.obs), ag.qc(b.obs)
        p = torch.softmax(ag.policy(b.obs), -1)
        logp = torch.log(p)
        rows = torch.arange(16)
        alpha, lam = ag.alpha, 0.7
        expect = {
            "q1_loss": 0.5 * ((q1[rows, a] - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2[rows, a] - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc[rows, a] - y_c) ** 2).mean(),
            "policy_loss": (p * (alpha * logp - torch.min(q1, q2) + lam * qc)).sum(-1).mean(),
            "alpha_loss": (-alpha * ((p * logp).sum(-1) + 0.5 * math.log(N_ACTIONS))).mean(),
            "lambda_loss": -lam * ((p * qc).sum(-1).mean() - 0.02),
            "entropy": -(p * logp).sum(-1).mean(),
            "qc_mean": (p * qc).sum(-1).mean(),
        }
    got = ag.update(b)  # reports the losses of the parameters before its step
    for name, value in expect.items():
        assert got[name] == pytest.approx(value.item(), abs=1e-5), name


# ------------------------------------------------------- determinism, checkpoints
def test_same_seed_gives_identical_updates_and_actions():
    runs = []
    for seed in (0, 0, 1):
        ag = agent(seed=seed)
        stats = [ag.update(random_batch(seed=k)) for k in range(5)]
        acts = [ag.act(np.zeros(OBS_DIM)) for _ in range(20)]
        runs.append((stats, acts, [p.detach().clone() for p in ag.policy.parameters()]))
    assert runs[0][0] == runs[1][0] and runs[0][1] == runs[1][1]
    assert all(torch.equal(a, b) for a, b in zip(runs[0][2], runs[1][2]))
    assert runs[0][0] != runs[2][0]


def test_state_dict_resumes_exactly():
    a = agent(seed=4)
    for k in range(3):
        a.update(random_batch(seed=k))
    a.act(np.zeros(OBS_DIM))
    blob = io.BytesIO()
    torch.save(a.state_dict(), blob)
    blob.seek(0)
    b = agent(seed=99)
    b.load_state_dict(torch.load(blob, weights_only=True))
    for k in range(3, 6):
        assert a.update(random_batch(seed=k)) == b.update(random_batch(seed=k))
    assert [a.act(np.ones(OBS_DIM)) for _ in range(10)] == [b.act(np.ones(OBS_DIM)) for _ in range(10)]
    with pytest.raises(ValueError, match="constrained"):
        agent(constrained=False).load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="format"):
        b.load_state_dict({"format": "something else"})


def test_policy_state_round_trip():
    ag = agent(seed=2)
    ag.update(random_batch())
    policy = load_policy(ag.policy_state())
    x = torch.randn(50, OBS_DIM)
    assert np.array_equal(policy.greedy(x).numpy(), ag.act(x.numpy(), greedy=True))
    assert "optimizers" not in ag.policy_state()
    bad = ag.policy_state()
    bad["hidden_sizes"] = (8,)
    with pytest.raises(ValueError, match="shapes"):
        load_policy(bad)
    with pytest.raises(ValueError, match="format"):
        load_policy(ag.state_dict())


# -------------------------------------------------------------------- failures
@pytest.mark.parametrize("field,loss", [("rewards", "q1_loss"), ("costs", "cost_loss")])
def test_non_finite_loss_raises_and_leaves_the_agent_untouched(field, loss):
    ag = agent()
    batch = random_batch()
    getattr(batch, field)[0] = float("nan")
    before = [p.detach().clone() for p in ag.q1.parameters()]
    with pytest.raises(NonFiniteLossError, match=loss) as err:
        ag.update(batch)
    assert err.value.name == loss and ag.updates == 0
    assert all(torch.equal(p, q) for p, q in zip(before, ag.q1.parameters()))


def test_unconstrained_mode_has_no_cost_critic():
    ag = agent(constrained=False)
    stats = ag.update(random_batch())
    assert ag.qc is None and stats["lambda"] == 0.0 and stats["cost_loss"] == 0.0
    assert set(stats) == {"q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss", "lambda_loss",
                          "alpha", "lambda", "entropy", "qc_mean"}


def test_bad_config_and_inputs_raise_value_errors():
    with pytest.raises(ValueError, match="gamma"):
        SACDConfig(gamma=1.5)
    with pytest.raises(ValueError, match="lambda_cost_estimate"):
        SACDConfig(lambda_cost_estimate="max")
    with pytest.raises(ValueError, match="n_actions"):
        SACD(4, 1)
    with pytest.raises(ValueError, match="obs has shape"):
        agent().act(np.zeros(OBS_DIM + 1))


def test_act_samples_valid_actions_and_greedy_is_argmax():
    ag = agent()
    acts = ag.act(np.zeros((200, OBS_DIM)))
    assert acts.dtype == np.int64 and acts.min() >= 0 and acts.max() < N_ACTIONS
    assert len(set(acts.tolist())) > 1  # near-uniform initial policy explores
    x = np.random.default_rng(0).standard_normal((10, OBS_DIM)).astype(np.float32)
    logits = ag.policy(torch.as_tensor(x)).detach().numpy()
    np.testing.assert_array_equal(ag.act(x, greedy=True), logits.argmax(-1))


# --------------------------------------------------------------------- the SACD methods
def test_the_sacd_methods_are_one_learner_with_three_switches():
    sacd = [m for m in METHODS.values() if m.learner == SACD_LEARNER]
    assert [m.name for m in sacd] == ["sacd", "sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple"]
    assert all(m.learner_cls() is SACD for m in sacd)
    tm = get_method("sacd-lag-tm")
    assert (tm.constrained, tm.shield, dict(tm.switches), tm.label) == (True, "mpc", {"constrained": True, "n_step": 3},
                                                                        "SACD-λ-TM")
    assert get_method("sacd").constrained is False and get_method("sacd").shield is None
    assert get_method("sacd-lag-simple").shield == "simple"
    cfg = tm.agent_config(batch_size=64)
    assert isinstance(cfg, SACDConfig) and cfg.n_step == 3 and cfg.constrained and cfg.batch_size == 64
    assert tm.agent_config(n_step=3).n_step == 3  # restating a switch is allowed
    with pytest.raises(ValueError, match="sacd-lag-tm"):
        get_method("sacd-lagtm")
    with pytest.raises(ValueError, match="contradicts"):
        tm.agent_config(n_step=1)
    with pytest.raises(ValueError, match="no risk-conditioned learner"):
        get_method("sacd").learner_cls(risk_conditioned=True)  # unconstrained: no multiplier to condition


def test_from_gymnasium_spaces_and_matching_buffer():
    from gymnasium import spaces

    obs_space = spaces.Box(-1.0, 1.0, shape=(9, 5), dtype=np.float32)
    ag = SACD.from_spaces(obs_space, spaces.Discrete(5), get_method("sacd-lag-tm").agent_config(**SMALL))
    assert (ag.obs_dim, ag.n_actions) == (45, 5)
    buf = ag.make_buffer()
    assert (buf.n, buf.gamma, buf.capacity) == (3, 0.99, 100_000)
    with pytest.raises(ValueError, match="Discrete"):
        SACD.from_spaces(obs_space, spaces.Box(0, 1, shape=(2,)))


def test_constraint_changes_the_learned_choice_on_a_bandit():
    """One-step bandit: action 0 pays reward 2 at cost 1, action 1 pays 0.5 at no cost.

    Reward - cost prefers action 0 (1 > 0.5), so SACD pays a cost near 1 per step. With
    eta = 0.1 the constrained agent's multiplier rises until 2 - lambda < 0.5 and its
    average cost over the second half of training (the primal-dual *average* iterate, which
    is what converges) comes down near eta (0.10-0.22 over seeds 0-5).
    """
    R, C = np.array([2.0, 0.5, 0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    fast = dict(hidden_sizes=(16, 16), lr_policy=3e-3, lr_critic=3e-3, lr_cost_critic=3e-3,
                lr_alpha=3e-3, lr_lambda=2e-2, target_entropy_ratio=0.2)
    steps, avg_cost, lam = 1200, {}, {}
    for constrained in (False, True):
        ag = SACD(3, 5, SACDConfig(constrained=constrained, **fast), seed=0)
        buf = NStepReplayBuffer(2000, 3, n=1, gamma=0.99, seed=0)
        rng = np.random.default_rng(0)
        costs = []
        for t in range(steps):
            s = rng.standard_normal(3).astype(np.float32)
            a = ag.act(s)
            costs.append(C[a])
            buf.add(s, a, R[a], C[a], s, True, False, eta=0.1)
            if t >= 100:
                lam[constrained] = ag.update(buf.sample(64))["lambda"]
        avg_cost[constrained] = float(np.mean(costs[steps // 2:]))
    assert avg_cost[False] > 0.8 and lam[False] == 0.0
    assert avg_cost[True] < 0.35 and lam[True] > 0.5


def test_the_multiplier_compares_the_cost_estimate_with_the_batch_etas():
    """Only the etas stored with the sampled transitions set the constraint: the same agent and
    the same Q_c = 0.05 raise lambda against etas of 0.01 and lower it against etas of 0.09."""
    rising, falling = agent(lr_cost_critic=0.0, lr_lambda=1e-2), agent(lr_cost_critic=0.0, lr_lambda=1e-2)
    for ag in (rising, falling):
        set_constant(ag.qc, 0.05)
    lam0 = rising.lambda_
    assert rising.update(random_batch(eta=0.01))["lambda"] > lam0
    assert falling.update(random_batch(eta=0.09))["lambda"] < lam0


# --------------------------------------------------------------- the episode cost estimate
def test_episode_estimate_follows_recent_episode_costs_not_the_cost_critic():
    """With lambda_cost_estimate="episode" the multiplier compares the remembered training
    episodes' costs with their etas; the cost critic (here Q_c = 1 everywhere, far above every
    eta) no longer moves it, and before any episode ends lambda stays put."""
    def frozen() -> SACD:
        ag = agent(lr_cost_critic=0.0, lr_lambda=1e-2, lambda_cost_estimate="episode", episode_window=3)
        set_constant(ag.qc, 1.0)
        return ag

    batch = random_batch()
    idle = frozen()
    lam0 = idle.lambda_
    assert idle.update(batch)["lambda"] == pytest.approx(lam0)
    safe, risky = frozen(), frozen()
    for _ in range(3):
        safe.end_episode(0.0, 0.05)
        risky.end_episode(0.2, 0.05)
    assert safe.update(batch)["lambda"] < lam0 < risky.update(batch)["lambda"]
    # the window: only the last three episodes count (three safe ones after a risky past)
    for c in (5.0, 5.0, 0.0, 0.0, 0.0):
        idle.end_episode(c, 0.05)
    assert idle.lagrange.episodes == [(0.0, 0.05)] * 3
    assert idle.update(batch)["lambda"] < lam0
    # the policy loss still charges lambda * Q_c: the default estimate is untouched
    assert agent().config.lambda_cost_estimate == "policy"


def test_episode_memory_survives_a_checkpoint_and_old_checkpoints_load():
    ag = agent(lambda_cost_estimate="episode", episode_window=4)
    for c in (0.1, 0.2, 0.3):
        ag.end_episode(c, 0.05)
    buf = io.BytesIO()
    torch.save(ag.state_dict(), buf)
    buf.seek(0)
    back = agent(lambda_cost_estimate="episode", episode_window=4)
    back.load_state_dict(torch.load(buf, weights_only=True))
    assert back.lagrange.episodes == ag.lagrange.episodes  # float64: exact
    old = ag.state_dict()
    del old["recent_episodes"]  # written before the episode estimate existed
    fresh = agent()
    fresh.load_state_dict(old)
    assert fresh.lagrange.episodes == []
    with pytest.raises(ValueError, match="episode_window"):
        SACDConfig(episode_window=0)
    with pytest.raises(ValueError, match="lambda_cost_estimate"):
        SACDConfig(lambda_cost_estimate="episodes")
