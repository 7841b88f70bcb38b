"""The shared training harness: evaluation during training, cumulative collisions, Ctrl-C, stale files,
refusing to overwrite a run, and refusing incomplete or crafted checkpoints."""

from __future__ import annotations

import csv
import json
import os
import signal

import pytest
import torch

from mergelab.training import checkpoint as ckpt
from mergelab.training.harness import EVAL_COLUMNS, EVAL_SEED_BASE
from mergelab.training.offpolicy import OffPolicyTrainer
from mergelab.training.trainer import TrainConfig, TrainingInterrupted, resume, train
from mergelab.ui.cli import main

SMALL = {"hidden_sizes": (16, 16), "batch_size": 16, "learning_starts": 50}


def config(**kw) -> TrainConfig:
    base = dict(algo="sacd-lag-tm", steps=300, seed=3, epoch_steps=100, checkpoint_every=100, agent=SMALL,
                eval_every=150, eval_episodes=2)
    return TrainConfig(**{**base, **kw})


def rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_eval_log_rows_on_fixed_seeds_and_resume_gives_the_same_rows(tmp_path):
    whole = train(config(), tmp_path / "whole")
    ev = rows(tmp_path / "whole" / "eval_log.csv")
    assert tuple(ev[0]) == EVAL_COLUMNS and [int(r["env_steps"]) for r in ev] == [150, 300]
    assert all(0 <= float(r["success_rate"]) <= 100 and int(r["episodes"]) == 2 for r in ev)
    assert whole.eval_log[-1]["env_steps"] == 300 and "average_time_to_merge" in whole.eval_log[-1]
    # evaluation must not disturb training: the same run without it writes the same training log
    plain = train(config(eval_every=0), tmp_path / "plain")
    drop = lambda log: [{k: v for k, v in r.items() if k != "wall_time"} for r in log]  # noqa: E731
    assert drop(plain.log) == drop(whole.log)
    # interrupted after the first checkpoint, then resumed: same training and evaluation rows
    train(config(steps=200), tmp_path / "part")
    assert [int(r["env_steps"]) for r in rows(tmp_path / "part" / "eval_log.csv")] == [150]
    resumed = resume(tmp_path / "part", steps=300)
    assert drop(resumed.log) == drop(whole.log)
    strip = lambda r: {k: v for k, v in r.items() if k != "wall_time"}  # noqa: E731
    assert [strip(r) for r in rows(tmp_path / "part" / "eval_log.csv")] == [strip(r) for r in ev]
    cfg = json.loads((tmp_path / "whole" / "config.json").read_text())
    assert cfg["eval_seeds"] == f"{EVAL_SEED_BASE} + i" and cfg["eval_wall_time"] > 0


def test_crashes_total_counts_every_collision_since_step_zero(tmp_path):
    result = train(config(eval_every=0, algo="sacd-lag"), tmp_path / "r")  # no shield: it crashes often
    log = result.log
    totals = [r["crashes_total"] for r in log]
    assert totals == sorted(totals) and totals[-1] > 0
    prev_eps = 0
    for r, before in zip(log, [0, *totals]):
        n_eps = r["episodes"] - prev_eps
        prev_eps = r["episodes"]
        if n_eps:
            assert r["crashes_total"] - before == round(r["crash"] * n_eps)


def test_ctrl_c_writes_a_checkpoint_names_the_resume_command_and_exits_130(tmp_path, monkeypatch, capsys):
    real = OffPolicyTrainer.step

    def step(self):
        real(self)
        if self.env_steps == 120:
            os.kill(os.getpid(), signal.SIGINT)  # what a user's Ctrl-C delivers

    monkeypatch.setattr(OffPolicyTrainer, "step", step)
    out = tmp_path / "run"
    code = main(["train", "--algo", "sacd-lag", "--steps", "300", "--epoch-steps", "100", "--out", str(out),
                 "--config", "hidden_sizes=16,16", "batch_size=16", "learning_starts=50", "--quiet"])
    err = capsys.readouterr().err
    assert code == 130 and f"mergelab train --resume {out}" in err and "Traceback" not in err
    state = ckpt.load(out / "checkpoint.pt", ckpt.CHECKPOINT_KIND)
    assert state["counters"]["env_steps"] == 120  # nothing since the last step is lost
    monkeypatch.setattr(OffPolicyTrainer, "step", real)
    assert resume(out).env_steps == 300


def test_interrupt_without_output_directory_raises(monkeypatch):
    trainer = OffPolicyTrainer(config(eval_every=0, steps=50))
    trainer._stop_requested = True  # as if Ctrl-C came during the first step
    with pytest.raises(TrainingInterrupted, match="nothing saved"):
        trainer.run()


def test_stale_temp_files_are_removed_when_a_run_starts(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    stale = out / ".checkpoint.pt.abc123.tmp"
    stale.write_bytes(b"half a checkpoint")
    train(config(steps=100, eval_every=0), out, force=True)
    assert not stale.exists() and (out / "checkpoint.pt").is_file()


def test_a_fresh_run_refuses_a_directory_with_a_run_unless_forced(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    (out / "policy.pt").write_bytes(b"a committed policy")  # a run directory without checkpoint.pt
    args = ["train", "--algo", "sacd", "--steps", "10", "--out", str(out), "--config", "hidden_sizes=8,8"]
    assert main(args) == 2
    assert "already holds policy.pt" in capsys.readouterr().err and (out / "policy.pt").read_bytes() == \
        b"a committed policy"
    (tmp_path / "file").write_text("x")
    assert main([*args[:-4], "--out", str(tmp_path / "file"), "--quiet"]) == 2
    assert "is a file" in capsys.readouterr().err
    assert main([*args, "learning_starts=5", "--force", "--quiet"]) == 0
    assert (out / "policy.pt").read_bytes() != b"a committed policy"


@pytest.mark.parametrize("damage, text", [
    (lambda s: s.pop("counters"), "lacks ['counters']"),
    (lambda s: s.update(train_config=json.dumps({**json.loads(s["train_config"]), "bogus": 1})),
     "unknown training configuration key(s) ['bogus']"),
    (lambda s: s.update(counters={"env_steps": 100}), "counters or logs are incomplete"),
    (lambda s: s.update(agent=7), "agent, buffer or RNG state is malformed"),
])
def test_incomplete_or_tampered_checkpoints_are_refused_with_one_line(damage, text, tmp_path, capsys):
    out = tmp_path / "r"
    train(config(steps=100, eval_every=0, algo="sacd"), out, quiet=True)
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    damage(state)
    torch.save(state, out / "checkpoint.pt")
    assert main(["train", "--resume", str(out), "--steps", "200"]) == 2
    err = capsys.readouterr().err
    assert text in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("stored", ["executed", "proposed"])
def test_the_buffer_stores_the_action_the_config_names_when_the_shield_intervenes(stored):
    trainer = OffPolicyTrainer(config(algo="sacd-lag-m", steps=400, eval_every=0,
                                      agent={**SMALL, "learning_starts": 10_000, "stored_action": stored}))
    seen, real_step = [], trainer.env.step

    def step(action):
        out = real_step(action)
        seen.append((int(action), int(out[4]["shield"]["executed"])))
        return out

    trainer.env.step = step
    for _ in range(400):
        trainer.step()
    replaced = [i for i, (raw, done) in enumerate(seen) if raw != done]
    assert replaced, "the random warm-up policy should meet the shield at least once"
    want = [raw if stored == "proposed" else done for raw, done in seen]
    assert trainer.buffer.actions[:len(seen)].tolist() == want


def test_stored_action_refuses_an_unknown_name():
    from mergelab.agents import SACDConfig

    with pytest.raises(ValueError, match="stored_action='raw'; expected one of"):
        SACDConfig(stored_action="raw")


def test_every_learner_has_the_learner_interface_and_only_its_own_columns(tmp_path):
    """SACD (plain and risk-conditioned), Dueling DQN and the PPO adapter are Learners; a learner reports
    the log columns it has, and the registry names the ones it lacks."""
    import math

    from mergelab.agents.dqn import DuelingDQN
    from mergelab.agents.learner import Learner, OffPolicyLearner
    from mergelab.agents.risk import RiskConditionedSACD
    from mergelab.agents.sacd import SACD, SACDConfig
    from mergelab.training.harness import LOG_COLUMNS
    from mergelab.training.methods import METHODS

    sacd, risk, dqn = SACD(6, 5, SACDConfig()), RiskConditionedSACD(6, 5, SACDConfig()), DuelingDQN(6, 5)
    assert all(isinstance(x, OffPolicyLearner) for x in (sacd, risk, dqn))
    assert not hasattr(dqn, "alpha") and not hasattr(dqn, "lambda_")  # it has neither
    pytest.importorskip("stable_baselines3")
    from mergelab.training.sb3_ppo import PPOTrainer

    ppo = PPOTrainer(TrainConfig(algo="ppo", steps=64, epoch_steps=32, agent={"n_steps": 32, "batch_size": 16,
                                                                              "n_epochs": 1, "hidden_sizes": (8,)}))
    assert isinstance(ppo.learner, Learner) and not isinstance(ppo.learner, OffPolicyLearner)
    for name, learner in (("sacd-lag-tm", sacd), ("dueling-dqn", dqn), ("ppo", ppo.learner)):
        columns = set(learner.stats(lambda key: math.nan)) | {"eta"}
        absent = set(METHODS[name].absent)
        assert not columns & absent, name
        assert columns | absent >= set(LOG_COLUMNS) - {"env_steps", "episodes", "return", "cost", "success", "crash",
                                                      "interventions", "wall_time", "crashes_total"}, name
    result = ppo.run()
    assert result.log[-1]["updates"] > 0 and math.isfinite(result.log[-1]["q_loss"])


def test_the_loops_never_ask_a_learner_what_it_is():
    """No ``hasattr`` and no ``isinstance`` on the learner in the harness and its two loops: they use the
    Learner interface only, and the method registry names the learner."""
    import ast
    from pathlib import Path

    import mergelab.training as training

    for name in ("harness.py", "offpolicy.py", "sb3_ppo.py", "trainer.py"):
        tree = ast.parse((Path(training.__file__).parent / name).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("hasattr",
                                                                                                  "isinstance"):
                subject = ast.unparse(node.args[0])
                assert node.func.id != "hasattr", f"{name}: {ast.unparse(node)}"
                assert not any(w in subject for w in ("learner", "agent", "model")), f"{name}: {ast.unparse(node)}"
