"""The one SACD update: equal to the textbook form of Algorithm 2, and old checkpoints continue exactly.

:meth:`SACD.update` fuses what costs time on a CPU (one backward pass over the sum of the losses, one
fused Adam step over every optimiser, one Polyak update of all target parameters). Here it is set
against the update written as Algorithm 2 reads, from scratch in this file: each loss on its own,
one ``torch.optim.Adam.step()`` per network, ``lambda <- max(0, lambda)`` and a Polyak update per
target network. Losses, gradients, parameters, optimiser state, temperature and multiplier must agree
after several updates (to rounding: the fused Adam kernel orders its floating-point operations
differently from torch's default Adam).
"""

import io
import math
import sys
from pathlib import Path

import pytest
import torch

from mergelab.agents import SACD, SACDConfig
from mergelab.agents.replay import Batch
from mergelab.agents.risk import RiskConditionedSACD
from mergelab.agents.sacd import NonFiniteLossError

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import make  # noqa: E402
import old_checkpoints  # noqa: E402

OBS_DIM, N_ACTIONS = 12, 5
TOL = dict(rtol=1e-4, atol=1e-6)
FAST = dict(hidden_sizes=(32, 32), lr_policy=3e-3, lr_critic=3e-3, lr_cost_critic=3e-3, lr_alpha=3e-3,
            lr_lambda=3e-2)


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


# ------------------------------------------------------- Algorithm 2, as it reads
class Textbook:
    """The update of Algorithm 2 written out step by step on a copy of an agent's networks."""

    def __init__(self, agent: SACD):
        self.ag = ag = agent
        adam = torch.optim.Adam
        cfg = ag.config
        self.opt = {"policy": adam(ag.policy.parameters(), lr=cfg.lr_policy),
                    "q1": adam(ag.q1.parameters(), lr=cfg.lr_critic),
                    "q2": adam(ag.q2.parameters(), lr=cfg.lr_critic),
                    "alpha": adam([ag.log_alpha], lr=cfg.lr_alpha)}
        if ag.qc is not None:
            self.opt["qc"] = adam(ag.qc.parameters(), lr=cfg.lr_cost_critic)
            self.opt["lambda"] = adam([ag.lagrange.lam], lr=cfg.lr_lambda)

    def losses(self, b: Batch) -> dict[str, torch.Tensor]:
        ag, cfg = self.ag, self.ag.config
        a = b.actions.long()
        rows = torch.arange(len(a))
        with torch.no_grad():
            p_next = torch.softmax(ag.policy(b.next_obs), -1)
            logp_next = torch.log_softmax(ag.policy(b.next_obs), -1)
            alpha = ag.log_alpha.exp()
            v = (p_next * (torch.min(ag.q1_target(b.next_obs), ag.q2_target(b.next_obs)) - alpha * logp_next)).sum(-1)
            r = b.rewards if ag.qc is not None else b.rewards - b.costs
            y = r + b.discounts * (1 - b.dones) * v
            if ag.qc is not None:
                y_c = b.costs + b.discounts * (1 - b.dones) * (p_next * ag.qc_target(b.next_obs)).sum(-1)
        q1, q2 = ag.q1(b.obs), ag.q2(b.obs)
        out = {"q1_loss": 0.5 * ((q1[rows, a] - y) ** 2).mean(), "q2_loss": 0.5 * ((q2[rows, a] - y) ** 2).mean()}
        p = torch.softmax(ag.policy(b.obs), -1)
        logp = torch.log_softmax(ag.policy(b.obs), -1)
        per_action = ag.log_alpha.exp().detach() * logp - torch.min(q1, q2).detach()
        if ag.qc is not None:
            qc = ag.qc(b.obs)
            out["cost_loss"] = 0.5 * ((qc[rows, a] - y_c) ** 2).mean()
            lam = ag.lagrange.lam
            lam_i = lam.detach().expand(len(a)) if lam.ndim == 0 else lam.detach()[ag.conditioning.bin_of(b.etas)]
            per_action = per_action + lam_i[:, None] * qc.detach()
            est = qc.detach()[rows, a] if cfg.lambda_cost_estimate == "batch" else (p.detach() * qc.detach()).sum(-1)
            if lam.ndim == 0:
                out["lambda_loss"] = -lam * (est.mean() - b.etas.mean())
            else:  # each bin against its own samples
                k = ag.conditioning.bin_of(b.etas)
                out["lambda_loss"] = -sum(lam[j] * (est[k == j] - b.etas[k == j]).mean()
                                          for j in range(len(lam)) if (k == j).any())
        out["policy_loss"] = (p * per_action).sum(-1).mean()
        out["alpha_loss"] = (-ag.log_alpha.exp() * ((p * logp).detach().sum(-1) + ag.target_entropy)).mean()
        return out

    def update(self, b: Batch) -> dict[str, float]:
        ag, cfg = self.ag, self.ag.config
        out = self.losses(b)
        for opt in self.opt.values():
            opt.zero_grad(set_to_none=True)
        for loss in out.values():
            loss.backward()
        if cfg.max_grad_norm is not None:
            for net in (ag.policy, ag.q1, ag.q2, ag.qc):
                if net is not None:
                    torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
        for opt in self.opt.values():
            opt.step()
        with torch.no_grad():
            if ag.qc is not None:
                ag.lagrange.lam.clamp_(min=0.0)
            for target, online in ((ag.q1_target, ag.q1), (ag.q2_target, ag.q2), (ag.qc_target, ag.qc)):
                if online is not None:
                    for pt, p in zip(target.parameters(), online.parameters()):
                        pt.mul_(1 - cfg.tau).add_(cfg.tau * p)
        ag.updates += 1
        return {k: v.item() for k, v in out.items()} | {"alpha": ag.alpha, "lambda": ag.lambda_}


def pair(cls=SACD, **cfg):
    config = {**FAST, **cfg}
    return cls(OBS_DIM, N_ACTIONS, SACDConfig(**config), seed=3), Textbook(cls(OBS_DIM, N_ACTIONS,
                                                                                SACDConfig(**config), seed=3))


def params(agent) -> dict[str, torch.Tensor]:
    out = {f"{m}.{k}": v for m, net in agent.networks().items() for k, v in net.state_dict().items()}
    out["log_alpha"] = agent.log_alpha.detach()
    if agent.lagrange is not None:
        out["lambda"] = agent.lagrange.lam.detach()
    return out


def grads(agent) -> dict[str, torch.Tensor]:
    out = {f"{m}.{k}": p.grad for m, net in agent.networks().items() if not m.endswith("target")
           for k, p in net.named_parameters()} | {"log_alpha": agent.log_alpha.grad}
    if agent.lagrange is not None:
        out["lambda"] = agent.lagrange.lam.grad
    return out


def assert_close(a: dict, b: dict, what: str) -> None:
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(b[k], a[k], **TOL, msg=lambda m, k=k: f"{what} {k}: {m}")


@pytest.mark.parametrize("cfg", [{}, {"constrained": False}, {"lambda_cost_estimate": "batch"},
                                 {"max_grad_norm": 0.5}, {"lr_cost_critic": 0.0}])
def test_the_update_is_algorithm_2(cfg):
    agent, book = pair(**cfg)
    lam_path = []
    for step in range(8):
        b = batch(step)
        got, want = agent.update(b), book.update(b)
        for k, v in want.items():
            assert got[k] == pytest.approx(v, rel=1e-4, abs=1e-6), (step, k)
        if step == 0:  # same parameters before the step: same gradients
            assert_close(grads(book.ag), grads(agent), "gradient")
        lam_path.append(got["lambda"])
    assert_close(params(book.ag), params(agent), "after 8 updates")
    assert agent.updates == book.ag.updates == 8
    if agent.config.constrained:
        assert len(set(lam_path)) > 1  # the multiplier moved: the comparison means something
    # the optimiser state (moments, step counts) is torch.optim.Adam's own
    mine = agent.state_dict()["optimizers"]
    for name, opt in book.opt.items():
        theirs = opt.state_dict()["state"]
        assert mine[name]["state"].keys() == theirs.keys()
        for i in theirs:
            for k in theirs[i]:
                torch.testing.assert_close(mine[name]["state"][i][k], theirs[i][k], **TOL)


def test_the_risk_conditioned_update_is_algorithm_2_with_a_multiplier_per_bin():
    agent, book = pair(RiskConditionedSACD)
    for step in range(6):
        b = batch(step, eta_spread=True)
        got, want = agent.update(b), book.update(b)
        for k, v in want.items():
            assert got[k] == pytest.approx(v, rel=1e-4, abs=1e-6), (step, k)
    assert_close(params(book.ag), params(agent), "risk-conditioned, after 6 updates")
    assert len(set(agent.lambdas.round(6))) > 1  # bins moved differently


def test_a_checkpoint_continues_in_plain_adam_and_back():
    """The fused step keeps torch.optim.Adam's state format: the state it writes is loaded by the
    textbook update, which continues as the agent itself would."""
    agent, book = pair()
    for step in range(3):
        agent.update(batch(step))
    buf = io.BytesIO()
    torch.save(agent.state_dict(), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)
    book.ag.load_state_dict(state)
    for name, opt in book.opt.items():
        opt.load_state_dict(state["optimizers"][name])
    for step in range(3, 6):
        got, want = agent.update(batch(step)), book.update(batch(step))
        for k, v in want.items():
            assert got[k] == pytest.approx(v, rel=1e-4, abs=1e-6), (step, k)
    assert_close(params(book.ag), params(agent), "resumed")


@pytest.mark.parametrize("case", sorted(old_checkpoints.CASES))
def test_checkpoints_of_an_older_version_load_and_continue_exactly(case):
    """tests/golden/sacd_checkpoints.pt was written before the update was one method and lambda a
    Lagrange object: same keys, and the same statistics after loading (bit for bit on its machine)."""
    saved = torch.load(old_checkpoints.FILE, weights_only=True)
    same_machine = saved["machine"] == {k: str(v) for k, v in make.machine().items()}
    old = saved["cases"][case]
    agent = old_checkpoints.agent(case, seed=99)
    agent.load_state_dict(old["state"])
    assert set(agent.state_dict()) == set(old["state"])
    assert list(agent.state_dict()["optimizers"]) == list(old["state"]["optimizers"])
    assert agent.lagrange.episodes == old_checkpoints.episodes(case)[-agent.lagrange.capacity:]
    for k, want in enumerate(old["stats"]):
        got = list(agent.update(old_checkpoints.batch(old_checkpoints.BEFORE + k)).items())
        if same_machine:
            assert got == want, f"{case}: update {k} after loading differs"
        else:
            assert [n for n, _ in got] == [n for n, _ in want]
            assert [v for _, v in got] == pytest.approx([v for _, v in want], rel=1e-5, abs=1e-7)


def test_an_old_config_naming_the_update_form_still_loads():
    agent, _ = pair()
    state = agent.state_dict()
    state["config"]["fused_update"] = False  # written when the update had two forms
    fresh = SACD(OBS_DIM, N_ACTIONS, SACDConfig(**FAST), seed=0)
    fresh.load_state_dict(state)
    assert not hasattr(fresh.config, "fused_update")


def test_non_finite_loss_changes_nothing():
    agent, _ = pair()
    before = {k: v.clone() for k, v in params(agent).items()}
    b = batch(0)
    b.rewards[3] = float("nan")
    with pytest.raises(NonFiniteLossError, match="q1_loss"):
        agent.update(b)
    assert agent.updates == 0 and all(p.grad is None for p in agent.policy.parameters())
    for k, v in params(agent).items():
        assert torch.equal(v, before[k]), k


def test_update_passes_count_the_flop_of_every_linear_layer():
    from mergelab.bench.update_cost import update_passes

    agent, _ = pair()
    linears = [m for m in agent.q1.modules() if isinstance(m, torch.nn.Linear)]
    fwd = sum(2 * 64 * m.in_features * m.out_features for m in linears)
    bwd = fwd + sum(2 * 64 * m.in_features * m.out_features for m in linears[1:])  # no input grad at layer 1
    passes = dict(update_passes(OBS_DIM, N_ACTIONS, (32, 32), 64, constrained=True))
    assert sum(passes.values()) == 4 * (2 * fwd + bwd)
    unconstrained = dict(update_passes(OBS_DIM, N_ACTIONS, (32, 32), 64, constrained=False))
    assert sum(unconstrained.values()) == 3 * (2 * fwd + bwd)


def test_committed_policy_loads_and_acts_as_its_weights_say():
    """data/results/sacd-lag-tm/seed0/policy.pt: same keys, and greedy actions equal to a forward pass
    written out in numpy from the stored weights; an agent holding those weights acts the same."""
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
    agent = SACD(saved["obs_dim"], saved["n_actions"], SACDConfig(hidden_sizes=tuple(saved["hidden_sizes"])))
    agent.policy.load_state_dict(saved["state_dict"])
    assert np.array_equal(agent.act(obs, greedy=True), greedy)
    assert agent.policy_state()["state_dict"].keys() == saved["state_dict"].keys()
    assert math.isfinite(agent.lambda_)
