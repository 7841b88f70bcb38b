"""The Lagrange multiplier: the loss's sign and gradient, the projection onto lambda >= 0, the table
over eta bins and the episode-cost estimate; and that every constrained SACD holds its lambda there."""

import io

import numpy as np
import pytest
import torch

from mergelab.agents.lagrange import Lagrange
from mergelab.agents.risk import RiskConditionedSACD, RiskConditioning
from mergelab.agents.sacd import SACD, SACDConfig


def grad_of(lagrange: Lagrange, loss: torch.Tensor) -> torch.Tensor:
    lagrange.lam.grad = None
    loss.backward()
    return lagrange.lam.grad.clone()


def step(lagrange: Lagrange, loss: torch.Tensor) -> None:
    lagrange.optimizer.zero_grad()
    loss.backward()
    lagrange.optimizer.step()
    lagrange.project()


@pytest.mark.parametrize("cost,eta", [(0.10, 0.05), (0.02, 0.05), (0.3, 0.31)])
def test_the_gradient_is_minus_the_violation_and_descent_follows_its_sign(cost, eta):
    lag = Lagrange(init=1.0, lr=1e-2)
    c, e = torch.full((8,), cost), torch.full((8,), eta)
    loss = lag.loss(c, e)
    assert loss.item() == pytest.approx(-1.0 * (cost - eta), abs=1e-7)  # J = -lambda (C - eta)
    assert grad_of(lag, lag.loss(c, e)).item() == pytest.approx(-(cost - eta), abs=1e-7)
    step(lag, lag.loss(c, e))
    assert np.sign(lag.value - 1.0) == np.sign(cost - eta)  # over the limit: lambda rises


def test_the_limit_comes_with_each_sample():
    """The same cost estimate raises lambda against small etas and lowers it against large ones;
    the loss compares the mean estimate with the mean of the samples' own limits."""
    lag = Lagrange(init=2.0, lr=1e-2)
    c = torch.tensor([0.04, 0.06, 0.05, 0.05])
    mixed = torch.tensor([0.01, 0.09, 0.02, 0.08])
    assert lag.loss(c, mixed).item() == pytest.approx(-2.0 * (0.05 - 0.05), abs=1e-7)
    assert grad_of(lag, lag.loss(c, torch.full((4,), 0.01))).item() < 0 < \
        grad_of(lag, lag.loss(c, torch.full((4,), 0.09))).item()


def test_projection_keeps_lambda_nonnegative_and_reaches_zero_exactly():
    lag = Lagrange(init=0.004, lr=1e-3)
    below = (torch.zeros(4), torch.full((4,), 0.05))  # cost far below the limit: lambda falls
    values = []
    for _ in range(30):
        step(lag, lag.loss(*below))
        values.append(lag.value)
    assert min(values) >= 0.0 and values[-1] == 0.0
    assert lag.lam.ndim == 0 and lag.lam.requires_grad  # projected, not re-parameterised
    with pytest.raises(ValueError, match="init"):
        Lagrange(init=-0.1, lr=1e-3)


def test_a_table_moves_each_bin_with_its_own_samples_only():
    bins = RiskConditioning()
    lag = Lagrange(init=1.0, lr=1e-2, bins=bins)
    eta = torch.tensor([0.025] * 4 + [0.075] * 4)  # bin 0 and bin 5
    cost = torch.full((8,), 0.05)  # over bin 0's limits, under bin 5's
    g = grad_of(lag, lag.loss(cost, eta))
    assert g[0] == pytest.approx(-0.025, abs=1e-6) and g[5] == pytest.approx(0.025, abs=1e-6)
    assert torch.all(g[1:5] == 0)
    torch.testing.assert_close(lag.multiplier(eta), torch.ones(8))
    step(lag, lag.loss(cost, eta))
    assert lag.values[0] > 1.0 > lag.values[5] and np.all(lag.values[1:5] == 1.0)
    assert lag.for_eta(0.026) == pytest.approx(lag.values[0]) and lag.value == pytest.approx(lag.values.mean())


def test_the_episode_estimate_compares_recent_episodes_with_their_own_limits():
    lag = Lagrange(init=1.0, lr=1e-2, window=3)
    assert lag.episode_loss().item() == 0.0  # nothing remembered: lambda stays
    for cost in (5.0, 5.0, 0.0, 0.0, 0.02):
        lag.record_episode(cost, 0.05)
    assert lag.episodes == [(0.0, 0.05), (0.0, 0.05), (0.02, 0.05)]  # only the last window counts
    assert grad_of(lag, lag.episode_loss()).item() == pytest.approx(-(0.02 / 3 - 0.05), abs=1e-7)
    step(lag, lag.episode_loss())
    assert lag.value < 1.0  # the recent episodes are within their limit
    table = Lagrange(init=1.0, lr=1e-2, bins=RiskConditioning(), window=2)
    assert table.capacity == 2 * 6
    table.record_episode(0.1, 0.025)
    table.record_episode(0.0, 0.075)
    step(table, table.episode_loss())
    assert table.values[0] > 1.0 > table.values[5] and np.all(table.values[1:5] == 1.0)


def test_state_round_trip_keeps_lambda_its_moments_and_the_episodes():
    a = Lagrange(init=1.0, lr=1e-2, window=4)
    a.record_episode(0.3, 0.05)
    for _ in range(3):
        step(a, a.loss(torch.full((2,), 0.2), torch.full((2,), 0.05)))
    buf = io.BytesIO()
    torch.save(a.state_dict(), buf)
    buf.seek(0)
    b = Lagrange(init=5.0, lr=1e-2, window=4)
    b.load_state_dict(torch.load(buf, weights_only=True))
    assert b.value == a.value and b.episodes == a.episodes
    for lag in (a, b):
        step(lag, lag.loss(torch.full((2,), 0.0), torch.full((2,), 0.05)))
    assert a.value == b.value  # the optimiser's moments came along
    state, moment = a.state_dict(), a.optimizer.state[a.lam]["exp_avg"].clone()
    c, d = Lagrange(init=0.0, lr=1e-2), Lagrange(init=0.0, lr=1e-2)
    c.load_state_dict(state)
    d.load_state_dict(state)
    step(c, c.loss(torch.full((2,), 0.2), torch.full((2,), 0.05)))
    for other in (a, d):  # a step of one copy moves no one else's moments
        assert torch.equal(other.optimizer.state[other.lam]["exp_avg"], moment)


def test_every_constrained_sacd_holds_its_multiplier_in_one_lagrange():
    cfg = SACDConfig(hidden_sizes=(8, 8), lambda_init=0.5, lr_lambda=0.02)
    plain, risk = SACD(4, 3, cfg, seed=0), RiskConditionedSACD(4, 3, cfg, seed=0)
    for agent, shape in ((plain, ()), (risk, (6,))):
        lag = agent.lagrange
        assert lag.lam.shape == shape and torch.all(lag.lam == 0.5)
        assert lag.optimizer.param_groups[0]["params"] == [lag.lam] and lag.optimizer.param_groups[0]["lr"] == 0.02
        assert "lambda" not in agent.optimizers  # the multiplier's optimiser is the Lagrange's own
    assert risk.lagrange.bins is risk.conditioning
    assert SACD(4, 3, SACDConfig(hidden_sizes=(8, 8), constrained=False)).lagrange is None
