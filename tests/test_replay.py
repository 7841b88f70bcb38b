"""The n-step replay buffer: float costs, hand-computed n-step sums, episode ends, resume."""

import numpy as np
import pytest
import torch

from mergelab.agents.replay import Batch, NStepReplayBuffer

GAMMA = 0.9
REWARDS = [1.0, 2.0, 3.0, 4.0, 5.0]
COSTS = [0.1, 0.2, 0.0, 0.5, 0.1]


def obs(k: int) -> np.ndarray:
    """State s_k of the scripted episode: (k, -k)."""
    return np.array([k, -k], dtype=np.float32)


def play(buf: NStepReplayBuffer, end: str, start: int = 0) -> None:
    """A scripted 5-step episode, s_0 .. s_5, ending by ``end`` ("terminated" / "truncated")."""
    for t in range(5):
        last = t == 4
        buf.add(obs(start + t), t % 5, REWARDS[t], COSTS[t], obs(start + t + 1),
                terminated=last and end == "terminated", truncated=last and end == "truncated")


def stored(buf: NStepReplayBuffer) -> Batch:
    return buf.batch_at(np.arange(len(buf)))


def test_float_costs_survive_storage():
    buf = NStepReplayBuffer(10, 2, n=1, gamma=GAMMA, seed=0)
    buf.add(obs(0), 1, 0.0, 0.1, obs(1), False, False)
    buf.add(obs(1), 1, 0.0, 0.2, obs(2), False, False)
    assert buf.costs.dtype == np.float32 and buf.rewards.dtype == np.float32
    assert buf.costs[0] == np.float32(0.1) and buf.costs[1] == np.float32(0.2)
    b = stored(buf)
    assert b.costs.dtype == torch.float32
    assert b.costs.tolist() == [np.float32(0.1).item(), np.float32(0.2).item()]


@pytest.mark.parametrize("end", ["terminated", "truncated"])
def test_one_step_transitions_by_hand(end):
    buf = NStepReplayBuffer(10, 2, n=1, gamma=GAMMA, seed=0)
    play(buf, end)
    b = stored(buf)
    assert len(b) == 5
    np.testing.assert_allclose(b.rewards.numpy(), [1, 2, 3, 4, 5], rtol=1e-6)
    np.testing.assert_allclose(b.costs.numpy(), [0.1, 0.2, 0.0, 0.5, 0.1], rtol=1e-6)
    np.testing.assert_allclose(b.discounts.numpy(), [0.9] * 5, rtol=1e-6)
    np.testing.assert_array_equal(b.next_obs.numpy()[:, 0], [1, 2, 3, 4, 5])
    # only the last step of a terminated episode stops the bootstrap
    expected_done = [0, 0, 0, 0, 1] if end == "terminated" else [0, 0, 0, 0, 0]
    np.testing.assert_array_equal(b.dones.numpy(), expected_done)


@pytest.mark.parametrize("end", ["terminated", "truncated"])
def test_three_step_transitions_by_hand(end):
    buf = NStepReplayBuffer(10, 2, n=3, gamma=GAMMA, seed=0)
    play(buf, end)
    b = stored(buf)
    assert len(b) == 5  # 3 full windows + 2 flushed at the episode end
    np.testing.assert_array_equal(b.obs.numpy()[:, 0], [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(b.actions.numpy(), [0, 1, 2, 3, 4])
    # R: 1 + .9*2 + .81*3 ; 2 + .9*3 + .81*4 ; 3 + .9*4 + .81*5 ; 4 + .9*5 ; 5
    np.testing.assert_allclose(b.rewards.numpy(), [5.23, 7.94, 10.65, 8.5, 5.0], rtol=1e-6)
    # C: .1 + .9*.2 + 0 ; .2 + 0 + .81*.5 ; 0 + .9*.5 + .81*.1 ; .5 + .9*.1 ; .1
    np.testing.assert_allclose(b.costs.numpy(), [0.28, 0.605, 0.531, 0.59, 0.1], rtol=1e-6)
    np.testing.assert_allclose(b.discounts.numpy(), [0.729, 0.729, 0.729, 0.81, 0.9], rtol=1e-6)
    np.testing.assert_array_equal(b.next_obs.numpy()[:, 0], [3, 4, 5, 5, 5])
    # termination: every window reaching the last step is done; truncation: none is (bootstrap)
    expected_done = [0, 0, 1, 1, 1] if end == "terminated" else [0, 0, 0, 0, 0]
    np.testing.assert_array_equal(b.dones.numpy(), expected_done)


def test_windows_never_cross_episodes_and_short_episodes_flush():
    buf = NStepReplayBuffer(20, 2, n=3, gamma=GAMMA, seed=0)
    buf.add(obs(0), 0, 1.0, 0.0, obs(1), False, False)
    assert len(buf) == 0  # still filling the window
    assert buf.add(obs(1), 0, 2.0, 0.0, obs(2), True, False) == 2  # 2-step episode, both flushed
    play(buf, "truncated", start=10)
    b = stored(buf)
    assert len(b) == 7
    np.testing.assert_allclose(b.rewards.numpy()[:2], [1 + 0.9 * 2, 2], rtol=1e-6)
    np.testing.assert_allclose(b.discounts.numpy()[:2], [0.81, 0.9], rtol=1e-6)
    np.testing.assert_array_equal(b.dones.numpy()[:2], [1, 1])
    # the second episode's first window sums only its own rewards
    np.testing.assert_allclose(b.rewards.numpy()[2], 5.23, rtol=1e-6)
    np.testing.assert_array_equal(b.next_obs.numpy()[2:, 0], [13, 14, 15, 15, 15])


def test_circular_overwrite_and_sampling():
    buf = NStepReplayBuffer(4, 2, n=1, gamma=GAMMA, seed=0)
    play(buf, "terminated")  # 5 transitions into 4 slots: the first is overwritten
    assert len(buf) == 4
    np.testing.assert_array_equal(np.sort(buf.obs[:, 0]), [1, 2, 3, 4])
    b = buf.sample(32)
    assert b.obs.shape == (32, 2) and b.actions.dtype == torch.int64 and len(b) == 32


def test_state_dict_resumes_exactly(tmp_path):
    a = NStepReplayBuffer(50, 2, n=3, gamma=GAMMA, seed=7)
    play(a, "truncated")
    a.add(obs(20), 1, 0.5, 0.1, obs(21), False, False)  # a running episode: one queued step
    a.sample(8)  # advance the sampling generator
    np.savez(tmp_path / "replay.npz", **a.state_dict())
    b = NStepReplayBuffer(50, 2, n=3, gamma=GAMMA, seed=0)
    with np.load(tmp_path / "replay.npz", allow_pickle=False) as f:
        b.load_state_dict(dict(f))
    for buf in (a, b):
        buf.add(obs(21), 2, 0.5, 0.2, obs(22), False, False)
        buf.add(obs(22), 3, 0.5, 0.3, obs(23), True, False)
    assert len(a) == len(b) == 8
    for name in NStepReplayBuffer._ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    sa, sb = a.sample(16), b.sample(16)
    assert torch.equal(sa.obs, sb.obs) and torch.equal(sa.costs, sb.costs)
    with pytest.raises(ValueError, match="capacity, obs_dim, n, gamma"):
        NStepReplayBuffer(50, 2, n=1, gamma=GAMMA).load_state_dict(a.state_dict())


def test_bad_inputs_raise_value_errors():
    with pytest.raises(ValueError, match="capacity"):
        NStepReplayBuffer(0, 2)
    with pytest.raises(ValueError, match="gamma"):
        NStepReplayBuffer(10, 2, gamma=1.5)
    buf = NStepReplayBuffer(10, 2)
    with pytest.raises(ValueError, match="obs has shape"):
        buf.add(np.zeros(3), 0, 0.0, 0.0, obs(1), False, False)
    with pytest.raises(ValueError, match="cost"):
        buf.add(obs(0), 0, 0.0, float("nan"), obs(1), False, False)
    with pytest.raises(ValueError, match="action"):
        buf.add(obs(0), -1, 0.0, 0.0, obs(1), False, False)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(4)


def test_each_transition_keeps_the_cost_limit_of_its_own_episode(tmp_path):
    """eta travels with the data: windows carry the eta of the step they start at, across episodes."""
    buf = NStepReplayBuffer(capacity=10, obs_dim=2, n=3, gamma=0.9, seed=0)
    for t in range(4):  # episode 1, eta 0.02, truncated after 4 steps: 4 windows
        buf.add(obs(t), 0, 0.0, 0.0, obs(t + 1), False, t == 3, eta=0.02)
    buf.add(obs(10), 0, 0.0, 0.0, obs(11), False, False, eta=0.07)  # episode 2, one queued step
    assert buf.etas[: len(buf)].tolist() == pytest.approx([0.02] * 4)
    clone = NStepReplayBuffer(capacity=10, obs_dim=2, n=3, gamma=0.9, seed=0)
    clone.load_state_dict(buf.state_dict())
    for b in (buf, clone):  # the queued step's eta survives a checkpoint
        b.add(obs(11), 0, 0.0, 0.0, obs(12), True, False, eta=0.07)
    for b in (buf, clone):
        assert b.etas[: len(b)].tolist() == pytest.approx([0.02] * 4 + [0.07] * 2)
        assert b.batch_at(np.array([0, 5])).etas.tolist() == pytest.approx([0.02, 0.07])
    with pytest.raises(ValueError, match="eta"):
        buf.add(obs(0), 0, 0.0, 0.0, obs(1), False, False, eta=float("nan"))
