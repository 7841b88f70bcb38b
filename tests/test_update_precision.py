"""The bfloat16 update (``SACDConfig(update_precision="bfloat16")``): what runs in which precision.

The hidden layers of every forward pass of an update multiply in bfloat16; the output layers, the
losses, the weights and Adam stay float32; acting stays float32; the result is reproducible; the
default (float32) update is the one every committed run used.
"""

import pytest
import torch

from mergelab.agents import SACD, SACDConfig
from mergelab.agents.networks import QNetwork, forward
from mergelab.agents.risk import RiskConditionedSACD
from mergelab.agents.sacd import sacd_losses
from mergelab.bench.update_cost import bfloat16_is_faster
from mergelab.training.config import TrainConfig

from test_sacd_update import FAST, N_ACTIONS, OBS_DIM, batch


def agent(precision: str, cls=SACD, **kw) -> SACD:
    return cls(OBS_DIM, N_ACTIONS, SACDConfig(**FAST, update_precision=precision), seed=3, **kw)


def params(ag: SACD) -> list[torch.Tensor]:
    return [p.detach().clone() for net in ag.networks().values() for p in net.parameters()]


def layer_dtypes(ag: SACD) -> dict[str, set]:
    """Record the output dtype of every Linear layer of every network while the hooks are on."""
    seen: dict[str, set] = {}
    for name, net in ag.networks().items():
        for i, layer in enumerate(net.body):
            if isinstance(layer, torch.nn.Linear):
                layer.register_forward_hook(lambda m, a, out, key=f"{name}.{i}": seen.setdefault(key, set())
                                            .add(out.dtype))
    return seen


@pytest.mark.parametrize("precision, hidden", [("float32", torch.float32), ("bfloat16", torch.bfloat16)])
def test_the_hidden_layers_multiply_in_the_chosen_precision_and_the_output_layers_in_float32(precision, hidden):
    ag = agent(precision)
    seen = layer_dtypes(ag)
    ag.update(batch(0))
    outputs = {f"{n}.{len(net.body) - 1}" for n, net in ag.networks().items()}
    assert seen, "no layer ran"
    for key, dtypes in seen.items():
        assert dtypes == ({torch.float32} if key in outputs else {hidden}), (key, dtypes)
    for p in params(ag):
        assert p.dtype == torch.float32


def test_acting_stays_float32_after_a_bfloat16_update():
    ag = agent("bfloat16")
    ag.update(batch(0))
    seen = layer_dtypes(ag)
    ag.act(torch.randn(OBS_DIM).numpy())
    assert seen["policy.0"] == {torch.float32}


def test_a_bfloat16_update_is_reproducible_and_close_to_float32_but_not_equal():
    runs = {}
    start = params(agent("float32"))
    for key, precision in (("a", "bfloat16"), ("b", "bfloat16"), ("f", "float32")):
        ag = agent(precision)
        stats = [ag.update(batch(i)) for i in range(5)]
        runs[key] = (params(ag), stats)
    (pa, sa), (pb, sb), (pf, sf) = runs["a"], runs["b"], runs["f"]
    assert all(torch.equal(x, y) for x, y in zip(pa, pb)) and sa == sb
    assert not all(torch.equal(x, y) for x, y in zip(pa, pf))  # autocast really ran
    # ... and changed the rounding, not the update: the two differ by far less than either moved
    moved = torch.cat([(y - x0).abs().flatten() for y, x0 in zip(pf, start)]).mean()
    apart = torch.cat([(x - y).abs().flatten() for x, y in zip(pa, pf)]).mean()
    assert moved > 0 and apart < 0.1 * moved, (float(apart), float(moved))
    for s, t in zip(sa, sf):
        assert s["q1_loss"] == pytest.approx(t["q1_loss"], rel=0.05)


def test_a_learners_own_losses_run_under_the_same_precision():
    ag = agent("bfloat16", losses=sacd_losses)
    seen = layer_dtypes(ag)
    ag.update(batch(0))
    assert seen["q1.0"] == seen["q1.2"] == {torch.bfloat16} and seen["q1.4"] == {torch.float32}


def test_the_risk_conditioned_agent_takes_the_precision_too():
    ag = agent("bfloat16", cls=RiskConditionedSACD)
    seen = layer_dtypes(ag)
    ag.update(batch(0, eta_spread=True))
    assert seen["qc.0"] == {torch.bfloat16}


def test_forward_without_autocast_is_the_plain_network():
    net = QNetwork(OBS_DIM, N_ACTIONS, (16, 16))
    x = torch.randn(7, OBS_DIM)
    assert torch.equal(forward(net.body, x), net.body(x))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        out = net(x)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, net.body(x), rtol=0.05, atol=0.02)


def test_an_unknown_precision_is_refused_with_the_key_and_the_choices():
    with pytest.raises(ValueError, match=r"update_precision='float16'; expected one of \('float32', 'bfloat16'\)"):
        SACDConfig(update_precision="float16")
    with pytest.raises(ValueError, match="update_precision='half'"):
        TrainConfig(algo="sacd-lag-tm", steps=10, agent={"update_precision": "half"}).agent_config()


def test_bfloat16_is_faster_answers_with_a_bool():
    assert isinstance(bfloat16_is_faster(n=32, repeats=2), bool)
