"""Dueling DQN: the dueling combination, double-DQN targets on reward − cost, exploration, resume."""

import numpy as np
import pytest
import torch

from mergelab.agents.dqn import DQNConfig, DuelingDQN, DuelingQNetwork, load_q_policy
from mergelab.agents.replay import Batch
from mergelab.agents.sacd import NonFiniteLossError

SMALL = dict(hidden_sizes=(16, 16), batch_size=8, buffer_size=200, learning_starts=1)


def batch(n=4, obs_dim=3, reward=1.0, cost=0.25, done=0.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    return Batch(obs=torch.randn(n, obs_dim, generator=g), actions=torch.arange(n) % 2,
                 rewards=torch.full((n,), reward), costs=torch.full((n,), cost),
                 next_obs=torch.randn(n, obs_dim, generator=g), discounts=torch.full((n,), 0.99 ** 3),
                 dones=torch.full((n,), done), etas=torch.zeros(n))


def test_dueling_head_is_value_plus_centred_advantage():
    net = DuelingQNetwork(3, 4, (8, 8))
    x = torch.randn(5, 3)
    h = torch.relu(net.trunk(x))
    v, adv = net.value(h), net.advantage(h)
    torch.testing.assert_close(net(x), v + adv - adv.mean(dim=1, keepdim=True))
    # the value is the mean of Q over actions
    torch.testing.assert_close(net(x).mean(dim=1, keepdim=True), v)


@pytest.mark.parametrize("double", [True, False])
def test_targets_use_reward_minus_cost_and_the_double_rule(double):
    agent = DuelingDQN(3, 2, DQNConfig(**SMALL, double=double), seed=1)
    with torch.no_grad():  # make online and target networks disagree
        for p in agent.q_target.parameters():
            p.add_(0.3 * torch.randn_like(p))
    b = batch()
    y = agent.targets(b)
    q_t = agent.q_target(b.next_obs)
    pick = agent.q(b.next_obs).argmax(1) if double else q_t.argmax(1)
    expected = (1.0 - 0.25) + 0.99 ** 3 * q_t.gather(1, pick[:, None]).squeeze(1)
    torch.testing.assert_close(y, expected)
    yd = agent.targets(batch(done=1.0))  # termination: no bootstrap
    torch.testing.assert_close(yd, torch.full_like(yd, 0.75))


def test_epsilon_falls_linearly_and_greedy_acting_does_not_advance_it():
    agent = DuelingDQN(3, 2, DQNConfig(**SMALL, epsilon_decay_steps=10, epsilon_end=0.1), seed=0)
    obs = np.zeros(3, np.float32)
    assert agent.epsilon == 1.0
    for _ in range(5):
        agent.act(obs)
    assert agent.epsilon == pytest.approx(0.55)
    agent.act(obs, greedy=True)
    assert agent.epsilon == pytest.approx(0.55)
    for _ in range(20):
        agent.act(obs)
    assert agent.epsilon == pytest.approx(0.1)


def test_learns_the_best_arm_of_reward_minus_cost():
    # one-step bandit: arm 0 pays reward 1 with cost 0.8 (net 0.2), arm 1 reward 0.5 cost 0 (net 0.5)
    agent = DuelingDQN(2, 2, DQNConfig(**SMALL, lr=3e-3, epsilon_decay_steps=200), seed=0)
    buf = agent.make_buffer()
    obs = np.array([1.0, 0.0], np.float32)
    for step in range(600):
        a = agent.act(obs)
        r, c = (1.0, 0.8) if a == 0 else (0.5, 0.0)
        buf.add(obs, a, r, c, obs, True, False)
        if len(buf) >= 8:
            agent.update(buf.sample(8))
    assert agent.act(obs, greedy=True) == 1
    with torch.no_grad():
        q = agent.q(torch.as_tensor(obs)[None])[0]
    assert (q[1] - q[0]).item() == pytest.approx(0.3, abs=0.1)


def test_state_dict_resumes_exactly_and_policy_state_round_trips():
    cfg = DQNConfig(**SMALL)
    a = DuelingDQN(3, 2, cfg, seed=3)
    for k in range(3):
        a.update(batch(n=8, seed=k))
        a.act(np.ones(3, np.float32))
    b = DuelingDQN(3, 2, cfg, seed=99)
    b.load_state_dict(a.state_dict())
    for k in range(3, 6):
        sa, sb = a.update(batch(n=8, seed=k)), b.update(batch(n=8, seed=k))
        assert sa == sb
        assert a.act(np.ones(3, np.float32)) == b.act(np.ones(3, np.float32))
    net = load_q_policy(a.policy_state())
    x = torch.randn(4, 3)
    torch.testing.assert_close(net(x), a.q(x))
    with pytest.raises(ValueError, match="format"):
        load_q_policy({"format": "something-else"})
    with pytest.raises(ValueError, match="format"):
        b.load_state_dict({"format": "mergelab.sacd/v1"})


def test_non_finite_loss_raises_and_leaves_the_agent_unchanged():
    agent = DuelingDQN(3, 2, DQNConfig(**SMALL), seed=0)
    before = {k: v.clone() for k, v in agent.q.state_dict().items()}
    bad = batch()
    bad.rewards[0] = float("nan")
    with pytest.raises(NonFiniteLossError, match="q_loss"):
        agent.update(bad)
    for k, v in agent.q.state_dict().items():
        torch.testing.assert_close(v, before[k])


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="epsilon_end"):
        DQNConfig(epsilon_end=1.5)
    with pytest.raises(ValueError, match="batch_size"):
        DQNConfig(batch_size=0)
