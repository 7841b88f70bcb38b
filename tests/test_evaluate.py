"""Evaluation: SPEC §7 metrics on a tiny trained policy and on hand-written agents; policy files; errors."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import torch

import mergelab  # noqa: F401
from mergelab.training import checkpoint as ckpt
from mergelab.ui.cli import main
from mergelab.training.evaluation import EVALUATION_METRICS, evaluate, load_policy_file, load_policy_fn, metrics
from mergelab.training.offpolicy import OffPolicyTrainer as Trainer
from mergelab.training.trainer import TrainConfig

EPISODES = 4


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny SACD-λ-M run (shield with the MPC predictor): 150 steps, a few updates."""
    out = tmp_path_factory.mktemp("eval") / "run"
    cfg = TrainConfig(algo="sacd-lag-m", steps=150, seed=1, epoch_steps=50, checkpoint_every=1000,
                      agent={"hidden_sizes": (16, 16), "batch_size": 16, "learning_starts": 100,
                            "update_every": 5})
    Trainer(cfg, out).run()
    return out


def check_metrics(m: dict, episodes: int) -> None:
    assert set(EVALUATION_METRICS) <= set(m) and m["episodes"] == episodes
    assert isinstance(m["success_rate"], float) and 0.0 <= m["success_rate"] <= 100.0
    assert isinstance(m["collision_rate"], float) and 0.0 <= m["collision_rate"] <= 1.0
    assert isinstance(m["average_cost"], float) and m["average_cost"] >= 0.0
    assert isinstance(m["average_reward"], float) and math.isfinite(m["average_reward"])
    assert isinstance(m["interventions_per_episode"], float) and m["interventions_per_episode"] >= 0.0
    if m["success_rate"] > 0:
        assert isinstance(m["average_time"], float) and 0.0 < m["average_time"] <= 30.0
    else:
        assert m["average_time"] is None


def test_trained_policy_metrics_with_its_own_shield(trained):
    report = evaluate(policy=trained / "policy.pt", density="medium", episodes=EPISODES)
    check_metrics(report["metrics"], EPISODES)
    assert report["method"] == "sacd-lag-m" and report["shield"] == "mpc" and report["greedy"]
    assert [r["seed"] for r in report["per_episode"]] == [100_000 + i for i in range(EPISODES)]
    assert {"commit", "date", "wall_time_s", "cores", "command"} <= set(report)
    # fixed seeds, greedy: the same numbers again; without the shield there are no interventions
    assert evaluate(policy=trained / "policy.pt", episodes=EPISODES)["per_episode"] == report["per_episode"]
    bare = evaluate(policy=trained, episodes=2, shield="none")
    assert bare["shield"] == "none" and bare["metrics"]["interventions_per_episode"] == 0.0


def test_checkpoint_file_evaluates_like_the_policy_file(trained):
    a = evaluate(policy=trained / "policy.pt", episodes=2, density="high")
    b = evaluate(policy=trained / "checkpoint.pt", episodes=2, density="high")
    assert a["per_episode"] == b["per_episode"] and b["shield"] == "mpc"


def test_stochastic_evaluation_is_reproducible(trained):
    a = evaluate(policy=trained / "policy.pt", episodes=2, stochastic=True, seed_base=7)
    b = evaluate(policy=trained / "policy.pt", episodes=2, stochastic=True, seed_base=7)
    assert not a["greedy"] and a["per_episode"] == b["per_episode"]


def test_gap_agent_through_the_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "gap.json"
    assert main(["evaluate", "--agent", "gap", "--density", "medium", "--episodes", str(EPISODES),
                 "--json", str(out)]) == 0
    assert "success rate" in capsys.readouterr().out
    report = json.loads(out.read_text())
    check_metrics(report["metrics"], EPISODES)
    assert report["method"] == "gap" and report["shield"] == "none"
    assert report["metrics"]["success_rate"] >= 75.0 and report["metrics"]["collision_rate"] == 0.0
    assert report["metrics"]["interventions_per_episode"] == 0.0
    assert report["command"].startswith("mergelab evaluate") or "evaluate" in report["command"]


def test_idle_agent_never_succeeds():
    m = evaluate(agent="idle", episodes=2, density="low")["metrics"]
    assert m["success_rate"] == 0.0 and m["average_time"] is None and m["merge_rate"] == 0.0


def test_metrics_by_hand():
    rows = [{"return": 10.0, "cost": 0.0, "success": True, "crashed": False, "merged": True, "time": 10.0,
             "time_to_merge": 5.5, "interventions": 2},
            {"return": -2.0, "cost": 1.2, "success": False, "crashed": True, "merged": False, "time": 5.0,
             "time_to_merge": None, "interventions": 1}]
    m = metrics(rows)
    want = {
        "success_rate": 50.0, "collision_rate": 0.5, "average_cost": 0.6, "average_time": 10.0,
        "average_time_to_merge": 5.5, "average_reward": 4.0, "interventions_per_episode": 1.5,
        "merge_rate": 0.5, "episodes": 2}
    assert {k: m[k] for k in want} == want


def test_load_policy_fn_acts_on_the_unwrapped_env(trained):
    fn = load_policy_fn(trained / "policy.pt")
    env = gym.make("mergelab/OnRampMerge-v0")
    obs, _ = env.reset(seed=5)
    loaded = load_policy_file(trained / "policy.pt")
    a = fn(env.unwrapped)
    assert isinstance(a, int) and 0 <= a < 5
    logits = loaded.network(torch.as_tensor(obs).reshape(1, -1))
    assert a == int(logits.argmax())
    assert load_policy_fn(loaded)(env.unwrapped) == a  # an already loaded policy is not read again


def test_bad_policy_files_are_clear_errors(trained, tmp_path, capsys):
    with pytest.raises(FileNotFoundError, match="missing.pt: no such file"):
        load_policy_file(tmp_path / "missing.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes((trained / "policy.pt").read_bytes()[:2000])
    with pytest.raises(ValueError, match="cut.pt is not a readable mergelab file"):
        load_policy_file(cut)
    with pytest.raises(ValueError, match="holds method 'sacd-lag-m'; expected 'sacd-lag-tm'"):
        load_policy_file(trained / "policy.pt", method="sacd-lag-tm")
    torch.save({"kind": ckpt.POLICY_KIND, "method": "x", "policy": {"format": "mergelab.policy/1", "obs_dim": 45,
                "n_actions": 5, "hidden_sizes": (8,), "state_dict": {}}}, tmp_path / "hollow.pt")
    with pytest.raises(ValueError, match="hollow.pt: the policy inside cannot be rebuilt"):
        load_policy_file(tmp_path / "hollow.pt")
    np.save(tmp_path / "array.npy", np.zeros(3))
    with pytest.raises(ValueError, match="array.npy is not a readable mergelab file"):
        load_policy_file(tmp_path / "array.npy")
    # through the command line: exit code 2 and the message
    assert main(["evaluate", "--policy", str(cut), "--episodes", "1"]) == 2
    assert "cut.pt is not a readable mergelab file" in capsys.readouterr().err
    assert main(["evaluate", "--policy", str(trained / "policy.pt"), "--algo", "sacd", "--episodes", "1"]) == 2
    assert "expected 'sacd'" in capsys.readouterr().err


@pytest.mark.parametrize("kwargs, text", [
    ({"agent": "gap", "density": "dense"}, "density='dense'; expected one of"),
    ({"agent": "gap", "density": 0.3}, "outside [0.5, 1]"),
    ({"agent": "gap", "episodes": 0}, "episodes=0; expected an integer >= 1"),
    ({"agent": "werling"}, "agent='werling'; expected one of"),
    ({"agent": "gap", "shield": "always"}, "shield='always'; expected one of"),
    ({}, "give exactly one of policy"),
])
def test_bad_evaluate_arguments(kwargs, text):
    with pytest.raises(ValueError) as exc:
        evaluate(**{"episodes": 1, **kwargs})
    assert text in str(exc.value)


def test_a_policy_is_tested_behind_the_shield_look_ahead_it_was_trained_with(trained, tmp_path):
    """The policy file records its training environment; evaluation applies the method's part of it (the
    shield's own look-ahead ``shield_sigma``) and nothing else (here the cost's ``sigma`` stays the test's)."""
    state = torch.load(trained / "policy.pt", weights_only=True)
    state["env"] = {"shield_sigma": 1, "sigma": 3}
    look1 = tmp_path / "look1.pt"
    ckpt.save(state, look1)
    assert load_policy_file(look1).meta["method_env"] == {"shield_sigma": 1}
    own = evaluate(policy=look1, episodes=3)
    assert own["env"] == {"shield_sigma": 1}
    plain = evaluate(policy=trained / "policy.pt", episodes=3)
    assert "env" not in plain
    # the same network on the same scenes: only the shield's look-ahead differs, and it changes the decisions
    changed = [a["interventions"] != b["interventions"] or a["steps"] != b["steps"]
               for a, b in zip(own["per_episode"], plain["per_episode"])]
    assert any(changed), (own["per_episode"], plain["per_episode"])


def test_render_and_the_risk_dial_drive_a_policy_behind_its_own_look_ahead(trained, tmp_path, monkeypatch):
    """``load_policy_fn`` carries the method's environment settings, and the two callers that build their
    own environment (``mergelab render``, the risk dial) pass them into it; a policy without them builds the
    default environment."""
    from mergestudy.figures import risk_dial_widget as W

    state = torch.load(trained / "policy.pt", weights_only=True)
    state["env"] = {"shield_sigma": 1, "sigma": 3}
    look1 = tmp_path / "look1.pt"
    ckpt.save(state, look1)
    assert load_policy_fn(look1).env_config == {"shield_sigma": 1}
    assert load_policy_fn(trained / "policy.pt").env_config == {}

    made = []
    real_make = gym.make

    def recording_make(name, **kwargs):
        made.append(dict(kwargs.get("config", {})))
        return real_make(name, **kwargs)

    monkeypatch.setattr(gym, "make", recording_make)
    W.run_merge(90, per_level={90: look1}, render=False, seed=3)
    W.run_merge(90, per_level={90: trained / "policy.pt"}, render=False, seed=3)
    assert made == [{"density": "medium", "shield_sigma": 1}, {"density": "medium"}]

    made.clear()

    class Stop(Exception):
        pass

    def stop_after_make(name, **kwargs):
        made.append(dict(kwargs.get("config", {})))
        raise Stop

    monkeypatch.setattr(gym, "make", stop_after_make)
    with pytest.raises(Stop):
        main(["render", "--policy", str(look1), "--shield", "mpc", "--out", str(tmp_path / "a.gif")])
    assert made == [{"density": "medium", "shield_sigma": 1}]
    assert not (tmp_path / "a.gif").exists()
