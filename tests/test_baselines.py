"""Every method on one harness: train each through `mergelab train`, evaluate it through `mergelab evaluate`.

Tiny budgets (120 decisions, 16-unit networks): the point is that the same
loop, log, checkpoint, policy file and evaluation serve SACD's variants, Dueling
DQN, Stable-Baselines3's PPO and the Lattice planner, not that they learn.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import torch

from mergelab.training import checkpoint as ckpt
from mergelab.ui.cli import main
from mergelab.training.offpolicy import OffPolicyTrainer as Trainer
from mergelab.training.trainer import LOG_COLUMNS, METHODS, TrainConfig, resume_trainer

STEPS, EPOCH, EPISODES = 120, 60, 2
OFF_POLICY = ["hidden_sizes=16,16", "batch_size=16", "learning_starts=60", "update_every=4", "buffer_size=2000"]
PPO_SMALL = ["hidden_sizes=16,16", "n_steps=32", "batch_size=16", "n_epochs=2"]
SACD_METHODS = ["sacd", "sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple"]
ALL = [*SACD_METHODS, "dueling-dqn", "ppo"]


def read_log(path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return list(rows[0].keys()), [{k: float(v) for k, v in r.items()} for r in rows]


def train_cli(algo: str, out, steps: int = STEPS, extra=()) -> int:
    small = PPO_SMALL if algo == "ppo" else OFF_POLICY
    return main(["train", "--algo", algo, "--steps", str(steps), "--seed", "2", "--epoch-steps", str(EPOCH),
                 "--checkpoint-every", "1000", "--out", str(out), "--quiet", "--config", *small, *extra])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One tiny run per method, trained through the CLI (the runs other tests refuse or resume)."""
    root = tmp_path_factory.mktemp("baselines")
    for algo in ("dueling-dqn", "ppo"):
        assert train_cli(algo, root / algo) == 0
    return root


def test_the_registry_names_every_method_of_the_paper():
    assert list(METHODS) == ALL
    assert {m: METHODS[m].shield for m in ALL} == {"sacd": None, "sacd-lag": None, "sacd-lag-m": "mpc",
                                                    "sacd-lag-tm": "mpc", "sacd-lag-simple": "simple",
                                                    "dueling-dqn": None, "ppo": None}
    assert [m for m in ALL if METHODS[m].constrained] == ["sacd-lag", "sacd-lag-m", "sacd-lag-tm", "sacd-lag-simple"]


@pytest.mark.parametrize("algo", SACD_METHODS)
def test_each_sacd_preset_trains_and_evaluates_through_the_cli(algo, tmp_path, capsys):
    out = tmp_path / algo
    assert train_cli(algo, out) == 0
    check_run(out, algo, METHODS[algo].shield)
    check_evaluation(out, algo, METHODS[algo].shield, tmp_path, capsys)


@pytest.mark.parametrize("algo", ["dueling-dqn", "ppo"])
def test_each_baseline_trains_and_evaluates_through_the_cli(algo, runs, tmp_path, capsys):
    out = runs / algo
    header, rows = check_run(out, algo, None)
    for col in METHODS[algo].absent:  # the SACD-only columns are nan, the others are numbers
        assert all(math.isnan(r[col]) for r in rows), col
    assert math.isfinite(rows[-1]["q_loss"]) and rows[-1]["updates"] > 0
    if algo == "ppo":  # SB3's policy-gradient loss and entropy (log 5 at the start) made it into the log
        assert math.isfinite(rows[-1]["policy_loss"]) and 0 < rows[-1]["entropy"] <= math.log(5) + 1e-6
        assert not (out / "sb3_model.zip").exists()  # nothing SB3 would unpickle is written
    check_evaluation(out, algo, None, tmp_path, capsys)


def check_run(out, algo: str, shield):
    for name in ("config.json", "log.csv", "checkpoint.pt", "policy.pt"):
        assert (out / name).is_file(), name
    header, rows = read_log(out / "log.csv")
    assert tuple(header) == LOG_COLUMNS
    assert [int(r["env_steps"]) for r in rows] == list(range(EPOCH, STEPS + 1, EPOCH))
    assert rows[-1]["episodes"] >= 2 and all(0 <= r["crash"] <= 1 for r in rows if not math.isnan(r["crash"]))
    assert all(math.isfinite(r["cost"]) and r["cost"] >= 0 for r in rows)
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["method"], cfg["shield"], cfg["train"]["seed"]) == (algo, shield, 2)
    pol = ckpt.load(out / "policy.pt", ckpt.POLICY_KIND, method=algo)
    assert (pol["obs_dim"], pol["n_actions"], pol["shield"], pol["env_steps"]) == (45, 5, shield, STEPS)
    return header, rows


def check_evaluation(out, algo: str, shield, tmp_path, capsys):
    js = tmp_path / f"{algo}.json"
    assert main(["evaluate", "--policy", str(out / "policy.pt"), "--episodes", str(EPISODES), "--algo", algo,
                 "--json", str(js)]) == 0
    printed = capsys.readouterr().out
    assert f"{algo} on medium density, {EPISODES} episodes" in printed and "success rate" in printed
    report = json.loads(js.read_text())
    assert (report["method"], report["shield"], report["episodes"]) == (algo, shield or "none", EPISODES)
    m = report["metrics"]
    rows = report["per_episode"]  # the metrics are those of the episodes reported
    assert m["success_rate"] == pytest.approx(100 * np.mean([r["success"] for r in rows]))
    assert m["collision_rate"] == pytest.approx(np.mean([r["crashed"] for r in rows]))
    assert m["average_cost"] == pytest.approx(np.mean([r["cost"] for r in rows])) and m["average_cost"] >= 0
    assert [r["seed"] for r in report["per_episode"]] == [100_000, 100_001]
    if shield is None:
        assert m["interventions_per_episode"] == 0


def test_ppo_policy_file_reproduces_the_sb3_actor_restored_from_the_tensor_checkpoint(runs):
    from mergelab.training.evaluation import load_policy_file

    model = resume_trainer(runs / "ppo").model  # SB3's PPO rebuilt from tensors, never unpickled
    loaded = load_policy_file(runs / "ppo" / "policy.pt", method="ppo")
    obs = torch.randn(64, 45, generator=torch.Generator().manual_seed(0)) * 3
    with torch.no_grad():
        sb3_logits = model.policy.get_distribution(obs).distribution.logits
        ours = torch.log_softmax(loaded.network(obs), dim=-1)
    torch.testing.assert_close(ours, sb3_logits, rtol=1e-5, atol=1e-5)
    acts = [loaded.act(o.numpy()) for o in obs[:8]]
    assert acts == [int(model.predict(o.numpy(), deterministic=True)[0]) for o in obs[:8]]


def test_ppo_trains_on_reward_minus_cost_and_logs_the_reward():
    import gymnasium as gym

    import mergelab  # noqa: F401
    from mergelab.training.sb3_ppo import RewardMinusCost, SeededEpisodes
    from mergelab.training.trainer import episode_seed

    bare, wrapped = gym.make("mergelab/OnRampMerge-v0"), SeededEpisodes(RewardMinusCost(
        gym.make("mergelab/OnRampMerge-v0")), seed=5, first_episode=3)
    wrapped.reset(seed=123)  # the caller's seed is ignored: episode 3 of run 5
    bare.reset(seed=episode_seed(5, 3))
    seen_cost = False
    for a in [3, 3, 3, 0, 0, 1, 1, 4] * 3:
        _, r, te, tr, info = bare.step(a)
        _, r2, te2, tr2, info2 = wrapped.step(a)
        assert r2 == pytest.approx(r - info["cost"]) and info2["reward"] == r and (te, tr) == (te2, tr2)
        seen_cost |= info["cost"] > 0
        if te or tr:
            break
    assert seen_cost, "the scripted actions should cost something, or r - c is not exercised"
    assert wrapped.next_episode == 4


def test_ppo_resumes_from_its_checkpoint_and_keeps_the_log(runs, tmp_path):
    import shutil

    out = tmp_path / "ppo"
    shutil.copytree(runs / "ppo", out)
    before = (out / "log.csv").read_text().splitlines()
    assert main(["train", "--resume", str(out), "--steps", str(STEPS + EPOCH), "--quiet"]) == 0
    after = (out / "log.csv").read_text().splitlines()
    assert after[: len(before)] == before and len(after) == len(before) + 1
    state = ckpt.load(out / "checkpoint.pt", method="ppo")
    assert state["counters"]["env_steps"] == STEPS + EPOCH
    segments = json.loads((out / "config.json").read_text())["segments"]
    assert [(s["from_step"], s["to_step"]) for s in segments] == [(0, STEPS), (STEPS, STEPS + EPOCH)]


def test_ppo_with_the_shield_the_authors_left_out(tmp_path):
    out = tmp_path / "ppo-mpc"
    assert main(["train", "--algo", "ppo", "--steps", str(EPOCH), "--epoch-steps", str(EPOCH), "--out", str(out),
                 "--quiet", "--config", *PPO_SMALL, "shield=mpc"]) == 0
    assert json.loads((out / "config.json").read_text())["shield"] == "mpc"
    assert ckpt.load(out / "policy.pt")["shield"] == "mpc"
    _, rows = read_log(out / "log.csv")
    assert rows[0]["interventions"] >= 0  # counted (not nan) when the shield is in the loop
    from mergelab.training.evaluation import evaluate

    assert evaluate(policy=out, episodes=1)["shield"] == "mpc"  # its own shield by default


def test_shield_options_any_for_the_baselines_a_swap_for_shielded_sacd():
    cfg = TrainConfig(algo="ppo", agent={"shield": "mpc", "n_steps": 32})
    assert cfg.shield_name == "mpc" and cfg.agent == {"n_steps": 32}
    assert TrainConfig(algo="dueling-dqn", shield="simple").shield_name == "simple"
    assert TrainConfig(algo="sacd-lag-tm").shield_name == "mpc"
    assert TrainConfig(algo="sacd-lag-tm", shield="horizon").shield_name == "horizon"  # the same method, another shield
    with pytest.raises(ValueError, match="method 'sacd-lag-tm' fixes its shield"):
        TrainConfig(algo="sacd-lag-tm", shield="none")  # without a shield it is SACD-λ
    with pytest.raises(ValueError, match="method 'sacd-lag' fixes its shield"):
        TrainConfig(algo="sacd-lag", shield="horizon")  # with one it would be another preset
    with pytest.raises(ValueError, match=r"shield='bogus'; expected one of"):
        TrainConfig(algo="ppo", shield="bogus")
    with pytest.raises(ValueError, match=r"unknown or method-controlled PPO option\(s\) \['learning_starts'\]"):
        TrainConfig(algo="ppo", agent={"learning_starts": 10})
    with pytest.raises(ValueError, match=r"method-controlled Dueling DQN option\(s\) \['n_step'\]"):
        TrainConfig(algo="dueling-dqn", agent={"n_step": 3})
    with pytest.raises(ValueError, match="n_steps=1 must be >= 2"):
        TrainConfig(algo="ppo", agent={"n_steps": 1})


def test_a_checkpoint_from_another_method_is_refused(runs, tmp_path, capsys):
    dqn, ppo = runs / "dueling-dqn", runs / "ppo"
    assert main(["evaluate", "--policy", str(dqn / "checkpoint.pt"), "--algo", "sacd-lag-tm", "--episodes", "1"]) == 2
    assert "holds method 'dueling-dqn'; expected 'sacd-lag-tm'" in capsys.readouterr().err
    assert main(["evaluate", "--policy", str(ppo), "--algo", "dueling-dqn", "--episodes", "1"]) == 2
    assert "holds method 'ppo'; expected 'dueling-dqn'" in capsys.readouterr().err
    from mergelab.training.sb3_ppo import PPOTrainer

    with pytest.raises(ValueError, match=r"dueling-dqn/checkpoint.pt lacks \['ppo'\]"):
        PPOTrainer.resume(dqn)
    with pytest.raises(ValueError, match="is trained by mergelab.training.sb3_ppo:PPOTrainer"):
        Trainer(TrainConfig(algo="ppo"))
    assert type(resume_trainer(ppo)).__name__ == "PPOTrainer"  # resuming dispatches on the stored method
    assert main(["evaluate", "--policy", str(dqn), "--stochastic", "--episodes", "1"]) == 2
    assert "has a greedy policy only" in capsys.readouterr().err


def test_lattice_evaluates_through_the_cli_with_its_planning_time(tmp_path, capsys):
    js = tmp_path / "lattice.json"
    assert main(["evaluate", "--agent", "lattice", "--episodes", str(EPISODES), "--json", str(js)]) == 0
    printed = capsys.readouterr().out
    assert "lattice on medium density" in printed and "planning time" in printed and "ms p95" in printed
    report = json.loads(js.read_text())
    t, rows = report["planning_time_ms"], report["per_episode"]
    assert t["n"] == sum(r["steps"] for r in rows)  # one plan per decision
    assert 0 < t["median"] <= t["p95"] <= t["max"] and 0 < t["mean"] <= t["max"] and t["fallbacks"] >= 0
    assert report["method"] == "lattice" and report["shield"] == "none"
    assert report["metrics"]["collision_rate"] == 0.0  # the planner checks every candidate against the traffic
    assert np.isfinite(report["metrics"]["average_reward"])


def test_a_non_finite_ppo_loss_stops_training_and_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    from mergelab.training.sb3_ppo import PPOTrainer
    from mergelab.training.trainer import TrainingDiverged

    real = PPO.train

    def broken(self):
        real(self)
        self.logger.record("train/value_loss", float("nan"))

    monkeypatch.setattr(PPO, "train", broken)
    cfg = TrainConfig(algo="ppo", steps=96, epoch_steps=16, checkpoint_every=32,
                      agent={"hidden_sizes": (16,), "n_steps": 32, "batch_size": 16, "n_epochs": 1})
    with pytest.raises(TrainingDiverged, match="env step 32: PPO value_loss is nan"):
        PPOTrainer(cfg, tmp_path).run()
    assert ckpt.load(tmp_path / "checkpoint.pt", method="ppo")["counters"]["env_steps"] == 32


def test_a_ppo_checkpoint_carrying_a_pickled_payload_runs_no_code(runs, tmp_path, capsys):
    """A crafted checkpoint (SB3's model zip with a cloudpickle payload in lr_schedule, stored as a uint8
    tensor as SB3-based trainers do) passes torch's weights-only check; resuming must not unpickle it."""
    import base64
    import io
    import shutil
    import zipfile

    import cloudpickle
    from stable_baselines3 import PPO

    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    out = tmp_path / "ppo"
    shutil.copytree(runs / "ppo", out)
    model = resume_trainer(out).model
    buf = io.BytesIO()
    model.save(buf)
    src, crafted = zipfile.ZipFile(io.BytesIO(buf.getvalue())), io.BytesIO()
    with zipfile.ZipFile(crafted, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "data":
                doc = json.loads(data)
                doc["lr_schedule"] = {":type:": "<class 'function'>",
                                      ":serialized:": base64.b64encode(cloudpickle.dumps(Payload())).decode()}
                data = json.dumps(doc).encode()
            dst.writestr(item, data)
    try:  # the payload is real: SB3's own loader runs it
        PPO.load(io.BytesIO(crafted.getvalue()))
    except Exception:  # noqa: BLE001  (whatever SB3 makes of the file afterwards)
        pass
    assert marker.exists()
    marker.unlink()
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    blob = torch.frombuffer(bytearray(crafted.getvalue()), dtype=torch.uint8).clone()
    for variant in ({**state, "sb3_zip": blob}, {k: v for k, v in {**state, "sb3_zip": blob}.items() if k != "ppo"}):
        torch.save(variant, out / "checkpoint.pt")
        code = main(["train", "--resume", str(out), "--steps", str(state["counters"]["env_steps"] + 32), "--quiet"])
        assert code in (0, 2) and not marker.exists(), capsys.readouterr().err
    assert "lacks ['ppo']" in capsys.readouterr().err  # the old layout is refused, the payload never read
