"""The SACD update takes its losses as a function: the library's by default, or the caller's own.

A function that computes what :func:`sacd_losses` computes trains the same weights bit for bit; one with
a mistake (lambda's sign reversed, critic targets with max instead of min) trains others; a value that
cannot be a losses function is refused in one line, naming ``losses``, before anything is trained or
written. A training run records which function trained it, and the two-core collection takes a custom
function (only the learner calls it).
"""

import json

import pytest
import torch

from mergelab.agents import SACD
from mergelab.agents.replay import Batch
from mergelab.agents.sacd import LOSS_NAMES, _losses, check_losses, losses_name, sacd_losses
from mergelab.training.methods import get_method
from mergelab.training.trainer import TrainConfig, resume, train

OBS_DIM, N_ACTIONS, UPDATES = 12, 5, 8
FAST = dict(hidden_sizes=(32, 32), lr_policy=3e-3, lr_critic=3e-3, lr_cost_critic=3e-3, lr_alpha=3e-3,
            lr_lambda=3e-2)
SMALL = {"hidden_sizes": (16, 16), "batch_size": 32, "learning_starts": 100, "update_every": 4,
         "buffer_size": 2000}


def batch(seed: int, size: int = 64) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(obs=torch.randn(size, OBS_DIM, generator=g), actions=torch.randint(0, N_ACTIONS, (size,), generator=g),
                 rewards=torch.randn(size, generator=g), costs=torch.rand(size, generator=g) * 0.3,
                 next_obs=torch.randn(size, OBS_DIM, generator=g), discounts=torch.full((size,), 0.99 ** 3),
                 dones=(torch.rand(size, generator=g) < 0.1).float(), etas=torch.full((size,), 0.05))


def agent(algo="sacd-lag-tm", losses=None) -> SACD:
    return SACD(OBS_DIM, N_ACTIONS, get_method(algo).agent_config(**FAST), seed=4, losses=losses)


def trained(ag: SACD) -> dict:
    for i in range(UPDATES):
        ag.update(batch(i))
    return {k: v.detach().clone() for k, m in ag.networks().items() for k, v in
            ((f"{k}.{n}", p) for n, p in m.state_dict().items())} | {"log_alpha": ag.log_alpha.detach().clone(),
                                                                       "lambda": torch.tensor(ag.lambda_)}


def same_as_library(ag, b):
    """The library's losses, written again outside it."""
    return dict(_losses(ag, b)[0])


def lambda_sign_reversed(ag, b):
    out = sacd_losses(ag, b)
    return out | {"lambda_loss": -out["lambda_loss"]}


def critic_targets_with_max(ag, b):
    out = sacd_losses(ag, b)
    a = b.actions.long().unsqueeze(-1)
    with torch.no_grad():
        logp = torch.log_softmax(ag.policy(b.next_obs), dim=-1)
        q = torch.max(ag.q1_target(b.next_obs), ag.q2_target(b.next_obs))
        y = b.rewards + b.discounts * (1 - b.dones) * (logp.exp() * (q - ag.log_alpha.exp() * logp)).sum(-1)
    return out | {"q1_loss": 0.5 * (ag.q1(b.obs).gather(1, a).squeeze(1) - y).pow(2).mean(),
                  "q2_loss": 0.5 * (ag.q2(b.obs).gather(1, a).squeeze(1) - y).pow(2).mean()}


@pytest.mark.parametrize("algo", ["sacd-lag-tm", "sacd"])
def test_a_function_equal_to_the_library_trains_bit_identical_weights(algo):
    ref = trained(agent(algo))
    for fn in (sacd_losses, same_as_library):
        mine = trained(agent(algo, fn))
        assert mine.keys() == ref.keys() and all(torch.equal(mine[k], ref[k]) for k in ref)


def test_the_library_function_is_the_updates_losses():
    ag = agent()
    b = batch(0)
    losses = {k: float(v.detach()) for k, v in sacd_losses(ag, b).items()}
    stats = ag.update(b)
    assert list(losses) == list(LOSS_NAMES) and all(losses[k] == stats[k] for k in LOSS_NAMES)


@pytest.mark.parametrize("wrong", [lambda_sign_reversed, critic_targets_with_max])
def test_a_wrong_function_trains_other_weights(wrong):
    ref, mine = trained(agent()), trained(agent(losses=wrong))
    changed = [k for k in ref if not torch.equal(ref[k], mine[k])]
    assert changed
    if wrong is lambda_sign_reversed:
        assert mine["lambda"] != ref["lambda"]


def test_a_custom_function_still_reports_entropy_and_cost_estimate():
    a, b = agent(), agent(losses=same_as_library)
    s, t = a.update(batch(0)), b.update(batch(0))
    assert s == t


@pytest.mark.parametrize("value, says", [
    (3, "losses=3; expected a function"),
    (lambda ag, b: {"q1_loss": torch.zeros(())}, "expected a dict with the keys"),
    (lambda ag, b: None, "returned NoneType"),
    (lambda ag, b: {k: 1.0 for k in LOSS_NAMES}, "non-scalar or non-tensor values"),
    (lambda ag, b: 1 / 0, "raised ZeroDivisionError"),
    (lambda ag, b: {k: v.detach() for k, v in sacd_losses(ag, b).items()}, "without a gradient"),
])
def test_bad_values_are_one_line_errors_naming_losses(value, says):
    with pytest.raises(ValueError, match="^losses=") as err:
        check_losses(value, agent())
    assert says in str(err.value) and "\n" not in str(err.value)


def test_a_run_refuses_bad_losses_before_writing_anything(tmp_path):
    cfg = TrainConfig(algo="sacd-lag-tm", steps=200, seed=1, epoch_steps=100, agent=SMALL)
    for bad in ("sacd_losses", lambda ag, b: {}):
        with pytest.raises(ValueError, match="^losses="):
            train(cfg, out=tmp_path / "run", quiet=True, losses=bad)
        assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match="^losses=.*for the SACD methods only"):
        train(TrainConfig(algo="dueling-dqn", steps=200, epoch_steps=100), quiet=True, losses=same_as_library)


def test_losses_name():
    assert losses_name(None) == losses_name(sacd_losses) == "mergelab"
    assert losses_name(lambda_sign_reversed) == "test_sacd_losses.lambda_sign_reversed"


@pytest.mark.parametrize("collect", ["sync", "async"])
def test_a_run_records_its_losses_and_trains_as_the_library_does(collect, tmp_path):
    cfg = dict(algo="sacd-lag-tm", steps=300, seed=1, epoch_steps=100, checkpoint_every=100, agent=SMALL,
               collect=collect, block_steps=50)
    ref = train(TrainConfig(**cfg), out=tmp_path / "ref", quiet=True)
    mine = train(TrainConfig(**cfg), out=tmp_path / "mine", quiet=True, losses=same_as_library)
    docs = {k: json.loads((tmp_path / k / "config.json").read_text()) for k in ("ref", "mine")}
    assert docs["ref"]["losses"] == "mergelab"
    assert docs["mine"]["losses"] == docs["mine"]["segments"][0]["losses"] == "test_sacd_losses.same_as_library"
    weights = [torch.load(tmp_path / k / "policy.pt")["policy"]["state_dict"] for k in ("ref", "mine")]
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert [r["q_loss"] for r in ref.log] == [r["q_loss"] for r in mine.log]
    resume(tmp_path / "mine", steps=400, quiet=True, losses=lambda_sign_reversed)
    doc = json.loads((tmp_path / "mine" / "config.json").read_text())
    assert [s["losses"] for s in doc["segments"]] == ["test_sacd_losses.same_as_library",
                                                      "test_sacd_losses.lambda_sign_reversed"]


def test_on_check_sees_every_verdict(tmp_path):
    seen = []
    cfg = TrainConfig(algo="sacd-lag-tm", steps=300, seed=1, epoch_steps=100, agent=SMALL, until_pass=True,
                      pass_every=150, pass_episodes=2, pass_confirm_episodes=2)
    train(cfg, out=tmp_path / "run", quiet=True, on_check=seen.append)
    assert seen and [c["env_steps"] for c in seen[-1]["checks"]] == [150, 300]
    assert seen[-1] == json.loads((tmp_path / "run" / "pass.json").read_text())
    with pytest.raises(ValueError, match="until_pass=False"):
        train(TrainConfig(algo="sacd-lag-tm", steps=100, agent=SMALL), quiet=True, on_check=print)
