"""The risk-conditioned agent and the eta observation wrapper."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import mergelab  # noqa: F401
from mergelab.core import fuzzy
from mergelab.agents.replay import Batch
from mergelab.agents.risk import RiskConditionedSACD, RiskConditioning
from mergelab.agents.sacd import SACDConfig
from mergelab.sim.eta_observation import EtaObservation

SMALL = SACDConfig(hidden_sizes=(16, 16), batch_size=8, buffer_size=100, constrained=True, lr_lambda=0.05)


def batch_with(etas, obs_dim=4, seed=0):
    g = torch.Generator().manual_seed(seed)
    n = len(etas)
    obs = torch.randn(n, obs_dim, generator=g)
    obs[:, -1] = torch.tensor(etas) / 0.1
    nxt = torch.randn(n, obs_dim, generator=g)
    nxt[:, -1] = obs[:, -1]
    return Batch(obs=obs, actions=torch.zeros(n, dtype=torch.long), rewards=torch.zeros(n),
                 costs=torch.full((n,), 0.5), next_obs=nxt, discounts=torch.full((n,), 0.99),
                 dones=torch.ones(n), etas=torch.tensor(etas, dtype=torch.float32))


def test_bins_cover_the_fuzzy_range():
    c = RiskConditioning()
    etas = torch.tensor([0.0, 0.02, 0.0299, 0.03, 0.0595, 0.08, 0.2])
    assert c.bin_of(etas).tolist() == [0, 0, 0, 1, 3, 5, 5]
    np.testing.assert_allclose(c.bin_centres(), [0.025, 0.035, 0.045, 0.055, 0.065, 0.075])


def test_each_bin_multiplier_moves_only_with_its_own_samples():
    agent = RiskConditionedSACD(4, 3, SMALL, seed=0)
    with torch.no_grad():  # a cost critic that says Q_c = 0.05 everywhere
        for p in agent.qc.parameters():
            p.zero_()
        agent.qc.body[-1].bias.fill_(0.05)
    before = agent.lambdas
    # bin 0 (eta 0.025 < Q_c 0.05: violated) and bin 5 (eta 0.075 > 0.05: satisfied); bins 1-4 absent
    for _ in range(5):
        agent.update(batch_with([0.025] * 4 + [0.075] * 4))
        with torch.no_grad():  # keep the critic's estimate fixed
            for p in agent.qc.parameters():
                p.zero_()
            agent.qc.body[-1].bias.fill_(0.05)
    after = agent.lambdas
    assert after[0] > before[0]
    assert after[5] < before[5]
    np.testing.assert_array_equal(after[1:5], before[1:5])
    assert agent.lambda_for(0.026) == pytest.approx(after[0])


def test_multipliers_stay_nonnegative():
    agent = RiskConditionedSACD(4, 3, SACDConfig(**{**SMALL.__dict__, "lambda_init": 0.01}), seed=0)
    for _ in range(10):
        agent.update(batch_with([0.075] * 8))
    assert agent.lambdas.min() >= 0.0


def test_state_round_trip_and_format_checks():
    a = RiskConditionedSACD(4, 3, SMALL, seed=1)
    a.update(batch_with([0.03] * 8))
    b = RiskConditionedSACD(4, 3, SMALL, seed=2)
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.lambdas, b.lambdas)
    with pytest.raises(ValueError, match="format"):
        b.load_state_dict({**a.state_dict(), "format": "mergelab.sacd/1"})
    with pytest.raises(ValueError, match="constrained"):
        RiskConditionedSACD(4, 3, SACDConfig(constrained=False))
    assert a.policy_state()["conditioning"]["n_bins"] == 6


def test_eta_wrapper_appends_the_episode_limit():
    env = EtaObservation(gym.make("mergelab/OnRampMerge-v0"), risk=45)
    obs, info = env.reset(seed=0)
    assert obs.shape == (46,)
    assert info["eta"] == pytest.approx(float(fuzzy.cost_limit(env.unwrapped.rho, 45)))
    assert obs[-1] == pytest.approx(info["eta"] / 0.1, rel=1e-6)
    obs2, *_ , info2 = env.step(1)
    assert obs2[-1] == obs[-1] and info2["eta"] == info["eta"]
    check_env(env, skip_render_check=True)


def test_eta_wrapper_draws_risk_per_episode_reproducibly():
    env = EtaObservation(gym.make("mergelab/OnRampMerge-v0"))
    risks = [env.reset(seed=s)[1]["risk"] for s in range(6)]
    again = [env.reset(seed=s)[1]["risk"] for s in range(6)]
    assert risks == again and len(set(risks)) == 6 and all(0 <= r <= 100 for r in risks)
    with pytest.raises(ValueError, match="risk"):
        EtaObservation(gym.make("mergelab/OnRampMerge-v0"), risk=150)


def test_risk_conditioned_training_and_evaluation_use_the_risk(tmp_path, capsys):
    import json

    from mergelab.ui.cli import main
    from mergelab.training.evaluation import load_policy_file

    out = tmp_path / "rc"
    assert main(["train", "--algo", "sacd-lag-tm", "--risk-conditioned", "--steps", "300", "--epoch-steps", "100",
                 "--out", str(out), "--quiet", "--config", "hidden_sizes=16,16", "batch_size=16",
                 "learning_starts=100"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["eta_rule"]["rule"] == "risk-conditioned"
    loaded = load_policy_file(out / "policy.pt")
    assert loaded.meta["risk_conditioned"] and loaded.network.obs_dim == 46
    reports = {}
    for risk in (10, 90):
        path = tmp_path / f"eval{risk}.json"
        assert main(["evaluate", "--policy", str(out / "policy.pt"), "--density", "medium", "--episodes", "2",
                     "--risk", str(risk), "--json", str(path)]) == 0
        reports[risk] = json.loads(path.read_text())
    for r10, r90 in zip(reports[10]["per_episode"], reports[90]["per_episode"]):
        assert r10["rho"] == r90["rho"]  # the same episodes ...
        assert r10["eta"] == pytest.approx(float(fuzzy.cost_limit(r10["rho"], 10)))
        assert r90["eta"] == pytest.approx(float(fuzzy.cost_limit(r90["rho"], 90)))
        assert r90["eta"] > r10["eta"]  # ... with different limits
    # the conditioning is used: on some visited state the two limits give different actions
    env = EtaObservation(gym.make("mergelab/OnRampMerge-v0"), risk=50)
    obs, _ = env.reset(seed=0)
    states = []
    for t in range(40):
        states.append(obs)
        obs, _, te, tr, _ = env.step(t % 5)
        if te or tr:
            obs, _ = env.reset(seed=t + 1)
    x = torch.as_tensor(np.array(states))
    lo, hi = x.clone(), x.clone()
    lo[:, -1], hi[:, -1] = 0.02 / 0.1, 0.08 / 0.1
    with torch.no_grad():
        p_lo = torch.softmax(loaded.network(lo), -1)
        p_hi = torch.softmax(loaded.network(hi), -1)
    assert (p_lo - p_hi).abs().max() > 1e-4  # the eta input reaches the output (the committed policy's
    # different *actions* at different risks are tested in tests/test_data.py)
    # a risk-conditioned policy without a risk is refused with a clear message
    assert main(["evaluate", "--policy", str(out / "policy.pt"), "--episodes", "1"]) == 2
    assert "--risk" in capsys.readouterr().err


def test_risk_conditioning_needs_a_constrained_method():
    from mergelab.training.trainer import TrainConfig

    with pytest.raises(ValueError, match="constrained"):
        TrainConfig(algo="sacd", risk_conditioned=True)
    with pytest.raises(ValueError, match="neither"):
        TrainConfig(algo="sacd-lag-tm", risk_conditioned=True, risk=40)


def test_episode_estimate_moves_each_bin_with_its_own_episodes():
    cfg = SACDConfig(**{**SMALL.__dict__, "lambda_cost_estimate": "episode", "episode_window": 2})
    agent = RiskConditionedSACD(4, 3, cfg, seed=0)
    before = agent.lambdas
    # bin 0 (eta 0.025): episodes cost 0.1, over the limit; bin 5 (eta 0.075): cost 0, within it
    for _ in range(3):
        agent.end_episode(0.1, 0.025)
        agent.end_episode(0.0, 0.075)
    assert len(agent.lagrange.episodes) == 6 and agent.lagrange.capacity == 2 * agent.conditioning.n_bins
    for _ in range(3):
        agent.update(batch_with([0.045] * 8))  # the batch's etas do not matter for this estimate
    after = agent.lambdas
    assert after[0] > before[0] and after[5] < before[5]
    np.testing.assert_array_equal(after[1:5], before[1:5])
