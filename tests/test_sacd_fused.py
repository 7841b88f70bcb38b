"""The fused SACD update equals the readable reference update to rounding.

Two agents from the same seed see the same batches, one with ``fused_update=False`` (the
reference :meth:`SACD.losses` + one optimiser step per network), one with ``fused_update=True``
(:mod:`mergelab.agents.fused`): losses, gradients, parameters, targets, temperature, multiplier
and optimiser state must agree after several updates.
"""

import io

import pytest
import torch

from mergelab.agents import SACD, SACDConfig
from mergelab.agents.fused import fused_losses
from mergelab.agents.replay import Batch
from mergelab.agents.risk import RiskConditionedSACD

OBS_DIM, N_ACTIONS = 12, 5
TOL = dict(rtol=1e-4, atol=1e-6)


def batch(seed: int, size: int = 64, eta_spread: bool = False) -> Batch:
    g = torch.Generator().manual_seed(seed)
    etas = torch.rand(size, generator=g) * 0.2 if eta_spread else torch.full((size,), 0.05)
    obs = torch.randn(size, OBS_DIM, generator=g)
    next_obs = torch.randn(size, OBS_DIM, generator=g)
    if eta_spread:  # the risk-conditioned agent reads eta from the last feature
        obs[:, -1] = next_obs[:, -1] = etas / 0.2
    return Batch(obs=obs, actions=torch.randint(0, N_ACTIONS, (size,), generator=g),
                 rewards=torch.randn(size, generator=g), costs=torch.rand(size, generator=g) * 0.3,
                 next_obs=next_obs, discounts=torch.full((size,), 0.99 ** 3),
                 dones=(torch.rand(size, generator=g) < 0.1).float(), etas=etas)


def pair(cls=SACD, **cfg):
    common = {**dict(hidden_sizes=(32, 32), lr_policy=3e-3, lr_critic=3e-3, lr_cost_critic=3e-3, lr_alpha=3e-3,
                     lr_lambda=3e-2), **cfg}
    ref = cls(OBS_DIM, N_ACTIONS, SACDConfig(**common, fused_update=False), seed=3)
    fast = cls(OBS_DIM, N_ACTIONS, SACDConfig(**common, fused_update=True), seed=3)
    return ref, fast


def params(agent) -> dict[str, torch.Tensor]:
    out = {f"{m}.{k}": v for m, net in agent._modules().items() for k, v in net.state_dict().items()}
    out.update(log_alpha=agent.log_alpha.detach(), lam=agent.lam.detach())
    return out


def grads(agent) -> dict[str, torch.Tensor]:
    return {f"{m}.{k}": p.grad for m, net in agent._modules().items() if not m.endswith("target")
            for k, p in net.named_parameters()} | {"log_alpha": agent.log_alpha.grad, "lam": agent.lam.grad}


def assert_close(a: dict, b: dict, what: str) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if a[k] is None or b[k] is None:
            assert a[k] is None and b[k] is None, f"{what} {k}: one is None"
            continue
        torch.testing.assert_close(b[k], a[k], **TOL, msg=lambda m, k=k: f"{what} {k}: {m}")


@pytest.mark.parametrize("cfg", [{}, {"constrained": False}, {"lambda_cost_estimate": "batch"},
                                 {"max_grad_norm": 0.5}, {"lr_cost_critic": 0.0}])
def test_fused_update_equals_reference(cfg):
    ref, fast = pair(**cfg)
    b = batch(0)
    ref_losses, fast_losses = ref.losses(b), fused_losses(fast, b)
    assert ref_losses.keys() == fast_losses.keys()
    for k in ref_losses:
        torch.testing.assert_close(fast_losses[k], ref_losses[k], **TOL)
    lam_path = []
    for step in range(8):
        b = batch(step)
        s_ref, s_fast = ref.update(b), fast.update(b)
        assert s_ref.keys() == s_fast.keys()
        for k in s_ref:
            assert s_fast[k] == pytest.approx(s_ref[k], rel=1e-4, abs=1e-6), (step, k)
        if step == 0:  # same parameters before the step: same gradients
            assert_close(grads(ref), grads(fast), "gradient")
        lam_path.append(s_ref["lambda"])
    assert_close(params(ref), params(fast), "after 8 updates")
    assert ref.updates == fast.updates == 8
    if ref.config.constrained:
        assert len(set(lam_path)) > 1  # the multiplier moved: the comparison means something
    # optimiser state (moments and step counts) agrees, and stays loadable by the reference
    for name, opt in ref.optimizers.items():
        mine, theirs = opt.state_dict()["state"], fast.optimizers[name].state_dict()["state"]
        assert mine.keys() == theirs.keys()
        for i in mine:
            for k in mine[i]:
                torch.testing.assert_close(theirs[i][k], mine[i][k], **TOL)


def test_risk_conditioned_fused_update_equals_reference():
    ref, fast = pair(RiskConditionedSACD)
    for step in range(6):
        b = batch(step, eta_spread=True)
        s_ref, s_fast = ref.update(b), fast.update(b)
        for k in s_ref:
            assert s_fast[k] == pytest.approx(s_ref[k], rel=1e-4, abs=1e-6), (step, k)
    assert_close(params(ref), params(fast), "risk-conditioned, after 6 updates")
    assert len(set(ref.lambdas.round(6))) > 1  # bins moved differently


def test_checkpoints_cross_between_fused_and_reference():
    ref, fast = pair()
    for step in range(3):
        fast.update(batch(step))
    buf = io.BytesIO()
    torch.save(fast.state_dict(), buf)
    buf.seek(0)
    ref.load_state_dict(torch.load(buf, weights_only=True))
    ref.config.fused_update = fast.config.fused_update = False
    for step in range(3, 5):  # the reference continues exactly as the fused agent would
        s_a, s_b = ref.update(batch(step)), fast.update(batch(step))
        assert s_a == s_b
    assert_close(params(ref), params(fast), "resumed")


def test_non_finite_loss_changes_nothing():
    _, fast = pair()
    before = {k: v.clone() for k, v in params(fast).items()}
    b = batch(0)
    b.rewards[3] = float("nan")
    from mergelab.agents.sacd import NonFiniteLossError

    with pytest.raises(NonFiniteLossError, match="q1_loss"):
        fast.update(b)
    assert fast.updates == 0
    for k, v in params(fast).items():
        assert torch.equal(v, before[k]), k


def test_update_passes_count_the_flop_of_every_linear_layer():
    from mergelab.bench.update_cost import update_passes

    ref, _ = pair()
    linears = [m for m in ref.q1.modules() if isinstance(m, torch.nn.Linear)]
    fwd = sum(2 * 64 * m.in_features * m.out_features for m in linears)
    bwd = fwd + sum(2 * 64 * m.in_features * m.out_features for m in linears[1:])  # no input grad at layer 1
    passes = dict(update_passes(OBS_DIM, N_ACTIONS, (32, 32), 64, constrained=True))
    assert sum(passes.values()) == 4 * (2 * fwd + bwd)
    unconstrained = dict(update_passes(OBS_DIM, N_ACTIONS, (32, 32), 64, constrained=False))
    assert sum(unconstrained.values()) == 3 * (2 * fwd + bwd)


def test_committed_policy_loads_and_acts_as_its_weights_say():
    """data/results/sacd-lag-tm/seed0/policy.pt: same keys, and greedy actions equal to a forward pass
    written out in numpy from the stored weights; the fused agent's policy acts the same."""
    from pathlib import Path

    import numpy as np

    from mergelab.agents.sacd import load_policy

    path = Path(__file__).resolve().parents[1] / "data" / "results" / "sacd-lag-tm" / "seed0" / "policy.pt"
    saved = torch.load(path, weights_only=True)["policy"]
    assert list(saved["state_dict"]) == ["body.0.weight", "body.0.bias", "body.2.weight", "body.2.bias",
                                         "body.4.weight", "body.4.bias"]
    policy = load_policy(saved)
    w = {k: v.numpy().astype(np.float64) for k, v in saved["state_dict"].items()}
    obs = np.random.default_rng(0).uniform(-1, 1, size=(200, saved["obs_dim"])).astype(np.float32)
    h = np.maximum(obs @ w["body.0.weight"].T + w["body.0.bias"], 0)
    h = np.maximum(h @ w["body.2.weight"].T + w["body.2.bias"], 0)
    logits = h @ w["body.4.weight"].T + w["body.4.bias"]
    top2 = np.sort(logits, axis=1)[:, -2:]
    clear = top2[:, 1] - top2[:, 0] > 1e-4  # rows whose argmax float32 rounding cannot flip
    greedy = policy.greedy(torch.as_tensor(obs)).numpy()
    assert clear.sum() > 150
    assert np.array_equal(greedy[clear], logits.argmax(axis=1)[clear])
    agent = SACD(saved["obs_dim"], saved["n_actions"], SACDConfig(hidden_sizes=tuple(saved["hidden_sizes"]),
                                                                  fused_update=True))
    agent.policy.load_state_dict(saved["state_dict"])
    assert np.array_equal(agent.act(obs, greedy=True), greedy)
    assert agent.policy_state()["state_dict"].keys() == saved["state_dict"].keys()
