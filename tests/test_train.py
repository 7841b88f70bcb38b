"""Training: smoke run, exact resume, determinism, executed actions, eta rule, divergence, errors."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from mergelab.training import checkpoint as ckpt
from mergelab.core import fuzzy
from mergelab.agents import NonFiniteLossError, SACD
from mergelab.ui.cli import main
from mergelab.training.offpolicy import OffPolicyTrainer as Trainer
from mergelab.training.trainer import LOG_COLUMNS, TrainConfig, TrainingDiverged, episode_seed, parse_overrides

# tiny budgets: small networks, small batches, an update every 4th step
SMALL = {"hidden_sizes": (16, 16), "batch_size": 32, "learning_starts": 300, "update_every": 4,
         "buffer_size": 5000}
SMALL_CLI = ["hidden_sizes=16,16", "batch_size=32", "learning_starts=300", "update_every=4", "buffer_size=5000"]
ALGO, SEED, EPOCH = "sacd-lag-tm", 3, 250


def small_config(**kw) -> TrainConfig:
    base = dict(algo=ALGO, density="medium", steps=2000, seed=SEED, epoch_steps=EPOCH, checkpoint_every=1000,
                agent=SMALL)
    return TrainConfig(**{**base, **kw})


def read_log(path, drop=("wall_time",)) -> list[list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if c not in drop]
    return [[r[i] for i in keep] for r in rows]


def weights(path) -> dict[str, torch.Tensor]:
    state = ckpt.load(path, ckpt.CHECKPOINT_KIND)
    return {f"{net}.{k}": v for net, sd in state["agent"]["networks"].items() for k, v in sd.items()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A 2000-step run straight through (API), and 1000 steps + resume to 2000 (CLI)."""
    root = tmp_path_factory.mktemp("train")
    straight = Trainer(small_config(), root / "straight")
    steps = []  # (raw, executed) of every decision, recorded around the shielded env's step
    inner = straight.env.step

    def recording_step(action):
        out = inner(action)
        steps.append((int(action), int(out[4]["shield"]["executed"])))
        return out

    straight.env.step = recording_step
    straight.run()
    part = root / "part"
    argv = ["train", "--algo", ALGO, "--density", "medium", "--steps", "1000", "--seed", str(SEED),
            "--out", str(part), "--epoch-steps", str(EPOCH), "--checkpoint-every", "1000", "--quiet",
            "--config", *SMALL_CLI]
    assert main(argv) == 0
    part_log_1000 = (part / "log.csv").read_text()
    mid_episode = json.loads(ckpt.load(part / "checkpoint.pt")["episode"])["raw"]
    assert main(["train", "--resume", str(part), "--steps", "2000", "--quiet"]) == 0
    return {"root": root, "straight": straight, "steps": steps, "part": part, "part_log_1000": part_log_1000,
            "mid_episode": mid_episode}


def test_smoke_run_writes_log_checkpoint_policy_and_config(runs):
    out = runs["root"] / "straight"
    for name in ("log.csv", "checkpoint.pt", "policy.pt", "config.json"):
        assert (out / name).is_file(), name
    rows = read_log(out / "log.csv", drop=())
    assert tuple(rows[0]) == LOG_COLUMNS
    assert [int(r[0]) for r in rows[1:]] == [250, 500, 750, 1000, 1250, 1500, 1750, 2000]
    log = runs["straight"].log
    assert log[-1]["episodes"] > 10 and log[-1]["updates"] == (2000 - 300) // 4 + 1
    assert np.isnan(log[0]["q_loss"]) and np.isfinite(log[-1]["q_loss"])  # no updates before learning starts
    assert all(0 <= r["success"] <= 1 and 0 <= r["crash"] <= 1 for r in log if np.isfinite(r["success"]))
    assert all(r["lambda"] >= 0 and r["alpha"] > 0 for r in log)
    wall = [r["wall_time"] for r in log]
    assert wall == sorted(wall) and wall[0] > 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["method"] == ALGO and cfg["shield"] == "mpc" and cfg["train"]["seed"] == SEED
    assert cfg["agent"]["n_step"] == 3 and cfg["agent"]["hidden_sizes"] == [16, 16]
    assert cfg["eta_rule"]["rule"] == "fuzzy" and cfg["eta_rule"]["risk"] == 50.0
    assert {"commit", "date", "cores", "torch_threads"} <= set(cfg)
    state = ckpt.load(out / "checkpoint.pt", ckpt.CHECKPOINT_KIND, method=ALGO)
    assert state["counters"]["env_steps"] == 2000
    pol = ckpt.load(out / "policy.pt", ckpt.POLICY_KIND)
    assert (pol["method"], pol["shield"], pol["obs_dim"], pol["n_actions"]) == (ALGO, "mpc", 45, 5)
    assert (out / "policy.pt").stat().st_size < (out / "checkpoint.pt").stat().st_size / 10


def test_resume_gives_the_same_log_and_weights_as_an_uninterrupted_run(runs):
    assert runs["mid_episode"], "the 1000-step checkpoint should fall inside an episode (exercises the replay)"
    straight, part = runs["root"] / "straight", runs["part"]
    assert read_log(part / "log.csv") == read_log(straight / "log.csv")
    a, b = weights(straight / "checkpoint.pt"), weights(part / "checkpoint.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    sa, sb = ckpt.load(straight / "checkpoint.pt"), ckpt.load(part / "checkpoint.pt")
    assert torch.equal(sa["buffer"]["actions"], sb["buffer"]["actions"])
    assert sa["agent"]["lambda"] == sb["agent"]["lambda"]
    segments = json.loads((part / "config.json").read_text())["segments"]
    assert [(s["from_step"], s["to_step"]) for s in segments] == [(0, 1000), (1000, 2000)]


def test_resuming_a_finished_run_trains_nothing_and_adds_no_segment(runs, tmp_path):
    import shutil

    done = tmp_path / "done"
    shutil.copytree(runs["part"], done)
    before = (done / "config.json").read_text(), read_log(done / "log.csv")
    result = Trainer.resume(done).run()
    assert result.env_steps == 2000 and read_log(done / "log.csv") == before[1]
    after = json.loads((done / "config.json").read_text())
    assert after["segments"] == json.loads(before[0])["segments"] and after["env_steps"] == 2000


def test_same_seed_same_first_1000_steps_and_another_seed_differs(runs, tmp_path):
    first = read_log(runs["root"] / "straight" / "log.csv")[:5]  # header + rows at 250..1000
    from io import StringIO

    separate = list(csv.reader(StringIO(runs["part_log_1000"])))
    keep = [i for i, c in enumerate(separate[0]) if c != "wall_time"]
    assert [[r[i] for i in keep] for r in separate] == first
    other = Trainer(small_config(seed=SEED + 1, steps=500), tmp_path / "other").run()
    assert [r["return"] for r in other.log] != [r["return"] for r in runs["straight"].log[:2]]
    assert episode_seed(SEED, 0) != episode_seed(SEED + 1, 0) and episode_seed(SEED, 0) != episode_seed(SEED, 1)


def test_a_training_seed_is_never_a_report_seed(monkeypatch):
    from mergelab.training import harness, seeds

    bases = [seeds.FINAL_EVAL_SEED_BASE, seeds.CONFIRMATORY_SEED_BASE, seeds.GAP_SEED_BASE,
             seeds.FRONTIER_SEED_BASE, seeds.EXAMPLE_SEED_BASE]
    assert all(any(lo <= b < hi for lo, hi in harness.REPORT_SEEDS) for b in bases)
    plain = [episode_seed(SEED, k) for k in range(3)]
    monkeypatch.setattr(harness, "REPORT_SEEDS", ((plain[1], plain[1] + 1),))  # episode 1's hash is reserved
    again = [episode_seed(SEED, k) for k in range(3)]
    assert again[0] == plain[0] and again[2] == plain[2]  # the other episodes keep their seeds
    assert again[1] != plain[1] and again[1] == episode_seed(SEED, 1)  # drawn again, deterministically
    assert 0 <= again[1] < 2**32


def test_buffer_holds_the_executed_actions_not_the_raw_ones(runs):
    steps, buf = runs["steps"], runs["straight"].buffer
    raw = np.array([s[0] for s in steps])
    executed = np.array([s[1] for s in steps])
    assert (raw != executed).sum() > 10  # the shield did intervene
    n = len(buf)  # every decision starts one stored window, in order (the last few may be pending)
    assert np.array_equal(buf.actions[:n], executed[:n])
    assert not np.array_equal(buf.actions[:n], raw[:n])


def test_eta_is_the_fuzzy_limit_of_each_episode_rho(runs):
    tr = runs["straight"]
    slots = tr.buffer.etas[: len(tr.buffer)]
    lo, hi = fuzzy.cost_limit(np.array([0.5, 0.6, 0.7, 0.8, 0.9, 1.0]), 50.0).min(), 0.1
    assert len(np.unique(slots)) > 5 and slots.min() >= lo - 1e-12 and slots.max() <= hi
    assert tr.log[-1]["eta"] == pytest.approx(slots.mean(), rel=1e-6)
    rho = tr.env.unwrapped.rho
    assert tr.ep["eta"] == pytest.approx(fuzzy.cost_limit(rho, 50.0))
    fixed = small_config(cost_limit=0.03).cost_limit_rule()
    assert fixed.eta(0.55) == fixed.eta(0.95) == 0.03 and fixed.describe() == {"rule": "fixed", "eta": 0.03}


def test_non_finite_loss_stops_training_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    cfg = TrainConfig(algo="sacd-lag", steps=400, seed=0, epoch_steps=100, checkpoint_every=100,
                      agent={**SMALL, "learning_starts": 100, "update_every": 1})
    real = SACD.update

    def flaky(self, batch):
        if self.updates >= 150:  # update 151 comes at env step 250
            raise NonFiniteLossError("q1_loss", float("nan"), self.updates)
        return real(self, batch)

    monkeypatch.setattr(SACD, "update", flaky)
    with pytest.raises(TrainingDiverged, match=r"env step 250: q1_loss is nan.*last good checkpoint"):
        Trainer(cfg, tmp_path).run()
    state = ckpt.load(tmp_path / "checkpoint.pt", ckpt.CHECKPOINT_KIND)
    assert state["counters"]["env_steps"] == 200 and state["agent"]["updates"] == 101
    assert [int(r[0]) for r in read_log(tmp_path / "log.csv")[1:]] == [100, 200]


def test_checkpoint_errors_name_the_path_and_the_expectation(runs, tmp_path):
    out = runs["root"] / "straight"
    with pytest.raises(FileNotFoundError, match="nothing.pt: no such file"):
        ckpt.load(tmp_path / "nothing.pt")
    cut = tmp_path / "cut.pt"
    cut.write_bytes((out / "checkpoint.pt").read_bytes()[:5000])
    with pytest.raises(ValueError, match="cut.pt is not a readable mergelab file"):
        ckpt.load(cut)
    with pytest.raises(ValueError, match="policy.pt has kind='mergelab.policy-file/1'; expected 'mergelab.checkpoint/1'"):
        ckpt.load(out / "policy.pt", ckpt.CHECKPOINT_KIND)
    with pytest.raises(ValueError, match="holds method 'sacd-lag-tm'; expected 'sacd'"):
        ckpt.load(out / "checkpoint.pt", method="sacd")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="kind=None"):
        ckpt.load(tmp_path / "other.pt")
    with pytest.raises(ValueError, match="refusing to save"):
        ckpt.save({"kind": "nope"}, tmp_path / "x.pt")


@pytest.mark.parametrize("argv, text", [
    (["--density", "dense"], "density='dense'; expected one of"),
    (["--density", "1.3"], "outside [0.5, 1]"),
    (["--risk", "120"], "risk=120.0; expected a number in [0, 100]"),
    (["--risk", "nan"], "risk=nan; expected a number in [0, 100]"),
    (["--steps", str(10**30)], "expected an integer >= 1 and <= 1000000000"),
    (["--config", "hidden_sizes=-1"], "hidden_sizes="),
    (["--steps", "0"], "steps=0; expected an integer >= 1"),
    (["--cost-limit", "-1"], "cost_limit=-1.0; expected a finite number >= 0"),
    (["--config", "n_step=1"], "unknown or method-controlled SACD-λ-TM option(s) ['n_step']"),
    (["--config", "bogus=3"], "unknown or method-controlled SACD-λ-TM option(s) ['bogus']"),
    (["--config", "batch_size"], "expected key=value"),
    (["--config", "batch_size=0"], "batch_size=0; expected an integer >= 1"),
    (["--config", "env.bogus=1"], "unknown config key(s) ['bogus']"),
])
def test_bad_train_arguments_are_clean_errors(argv, text, tmp_path, capsys):
    assert main(["train", "--out", str(tmp_path / "x"), "--steps", "10", *argv]) == 2
    assert text in capsys.readouterr().err


def test_bad_algo_and_resume_misuse(runs, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "trpo", "--out", str(tmp_path)])
    assert exc.value.code == 2 and "invalid choice: 'trpo'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "--cost-limit", "0.05", "--risk", "50", "--out", str(tmp_path)])
    capsys.readouterr()
    assert main(["train", "--resume", str(runs["part"]), "--algo", "sacd"]) == 2
    assert "do not give ['algo']" in capsys.readouterr().err
    assert main(["train", "--out", str(runs["part"]), "--steps", "10"]) == 2
    assert "already holds checkpoint.pt" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path / "none")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["train", "--resume", str(runs["part"]), "--steps", "100"]) == 2
    assert "steps=100 is below the 2000 steps already trained" in capsys.readouterr().err


def test_parse_overrides_reads_literals():
    sacd, env = parse_overrides(["hidden_sizes=32,32", "lr_policy=3e-4", "max_grad_norm=None",
                                 "lambda_cost_estimate=batch", "env.controller=highway"])
    assert sacd == {"hidden_sizes": (32, 32), "lr_policy": 3e-4, "max_grad_norm": None,
                    "lambda_cost_estimate": "batch"}
    assert env == {"controller": "highway"}


def test_the_trainer_hands_each_finished_episode_to_the_multiplier(runs):
    """Every finished training episode's cost and eta reach the agent (the "episode" cost estimate
    reads them); the agent keeps the last episode_window of them, and they are the harness's own."""
    tr = runs["straight"]
    window = tr.agent.config.episode_window
    assert tr.episodes > 1 and len(tr.agent.lagrange.episodes) == min(tr.episodes, window)
    last = list(tr.recent)[-1]
    assert tr.agent.lagrange.episodes[-1] == pytest.approx((last["cost"], last["eta"]))
