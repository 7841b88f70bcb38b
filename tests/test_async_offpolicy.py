"""The two-core collection: reproducible, the synchronous loop's counts, exact resume, Ctrl-C without
orphans, a failing actor reported, and its options refused before any work."""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import os
import signal

import numpy as np
import pytest
import torch

from mergelab.training import async_offpolicy, checkpoint as ckpt
from mergelab.training.actor import actor_main, initial_state
from mergelab.training.async_offpolicy import AsyncOffPolicyTrainer
from mergelab.training.offpolicy import OffPolicyTrainer
from mergelab.training.trainer import TrainConfig, TrainingInterrupted, resume, train
from mergelab.training.workers import Worker, WorkerFailed, to_numpy
from mergelab.ui.cli import main

SMALL = {"hidden_sizes": (16, 16), "batch_size": 32, "learning_starts": 200, "update_every": 4,
         "buffer_size": 5000}
SMALL_CLI = ["hidden_sizes=16,16", "batch_size=32", "learning_starts=200", "update_every=4", "buffer_size=5000"]
STEPS, BLOCK, STOP_AT = 700, 100, 250
"""A run of 7 blocks; the stops fall inside the third block (after learning has started)."""


def config(**kw) -> TrainConfig:
    base = dict(algo="sacd-lag-tm", steps=STEPS, seed=3, epoch_steps=100, checkpoint_every=350, agent=SMALL,
                collect="async", block_steps=BLOCK)
    return TrainConfig(**{**base, **kw})


def cli(out, *extra) -> list[str]:
    return ["train", "--algo", "sacd-lag-tm", "--steps", str(STEPS), "--seed", "3", "--epoch-steps", "100",
            "--checkpoint-every", "350", "--collect", "async", "--block-steps", str(BLOCK), "--out", str(out),
            "--quiet", *extra, "--config", *SMALL_CLI]


def log_rows(path, drop=("wall_time",)) -> list[list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if c not in drop]
    return [[r[i] for i in keep] for r in rows]


def weights(path) -> dict[str, torch.Tensor]:
    state = ckpt.load(path, ckpt.CHECKPOINT_KIND)
    return {f"{net}.{k}": v for net, sd in state["agent"]["networks"].items() for k, v in sd.items()}


def same_weights(a, b) -> bool:
    wa, wb = weights(a), weights(b)
    return wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


class RecordingWorker(Worker):
    """A worker that remembers its process ids, to check that none outlives its run."""

    pids: list[int] = []

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        RecordingWorker.pids.append(self.pid)


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two async runs with one seed, the sync run of the same config, and an async run stopped mid-block
    at 350 steps and resumed to 700."""
    root = tmp_path_factory.mktemp("async")
    first = train(config(), root / "a", quiet=True)
    second = train(config(), root / "b", quiet=True)
    sync = train(config(collect="sync"), root / "sync", quiet=True)
    train(config(steps=350), root / "part", quiet=True)
    resumed = resume(root / "part", steps=STEPS, quiet=True)
    return {"root": root, "a": first, "b": second, "sync": sync, "resumed": resumed}


def test_two_async_runs_with_one_seed_write_the_same_log_and_weights(runs):
    a, b = runs["root"] / "a", runs["root"] / "b"
    assert log_rows(a / "log.csv") == log_rows(b / "log.csv")
    assert same_weights(a / "checkpoint.pt", b / "checkpoint.pt")
    sa, sb = ckpt.load(a / "checkpoint.pt"), ckpt.load(b / "checkpoint.pt")
    assert torch.equal(sa["buffer"]["actions"], sb["buffer"]["actions"])
    assert torch.equal(sa["buffer"]["obs"], sb["buffer"]["obs"])


def test_async_collects_the_steps_and_does_the_updates_of_sync(runs):
    a, s = runs["a"], runs["sync"]
    assert a.env_steps == s.env_steps == STEPS
    assert [r["env_steps"] for r in a.log] == [r["env_steps"] for r in s.log]
    assert [r["updates"] for r in a.log] == [r["updates"] for r in s.log]
    assert a.log[-1]["updates"] == (STEPS - 200) // 4 + 1
    # the warm-up's random actions and the first update are the synchronous ones, bit for bit
    async_log, sync_log = log_rows(runs["root"] / "a" / "log.csv"), log_rows(runs["root"] / "sync" / "log.csv")
    assert async_log[:3] == sync_log[:3]  # header, steps 100 and 200
    assert async_log != sync_log  # after that the data lag one block


def test_resume_after_a_stop_mid_block_continues_identically(runs):
    part, a = runs["root"] / "part", runs["root"] / "a"
    state = ckpt.load(part / "checkpoint.pt")
    assert state["counters"]["env_steps"] == STEPS
    assert log_rows(part / "log.csv") == log_rows(a / "log.csv")
    assert same_weights(part / "checkpoint.pt", a / "checkpoint.pt")
    segments = json.loads((part / "config.json").read_text())["segments"]
    assert [(s["from_step"], s["to_step"]) for s in segments] == [(0, 350), (350, STEPS)]


def test_the_run_directory_holds_a_sync_runs_files_and_says_how_it_collected(runs):
    a, s = runs["root"] / "a", runs["root"] / "sync"
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in s.iterdir())
    cfg = json.loads((a / "config.json").read_text())
    assert cfg["train"]["collect"] == "async" and cfg["train"]["block_steps"] == BLOCK
    assert cfg["collection"].startswith("async: an actor process collects block k")
    assert json.loads((s / "config.json").read_text())["collection"].startswith("sync:")


def test_a_mid_block_checkpoint_holds_the_rest_of_the_block(tmp_path):
    trainer = AsyncOffPolicyTrainer(config(steps=STOP_AT), tmp_path / "r")
    trainer.run()
    state = ckpt.load(tmp_path / "r" / "checkpoint.pt")["collector"]
    rest = json.loads(state["rest"])
    assert len(rest["raw"]) == 3 * BLOCK - STOP_AT and state["blocks"] == 3
    assert tuple(state["rest_obs"].shape) == (3 * BLOCK - STOP_AT, trainer.agent.obs_dim)
    assert json.loads(state["actor"])["env_steps"] == 3 * BLOCK


def test_ctrl_c_leaves_a_resumable_checkpoint_and_no_actor(runs, tmp_path, monkeypatch, capsys):
    real = AsyncOffPolicyTrainer.step

    def step(self):
        real(self)
        if self.env_steps == STOP_AT:
            os.kill(os.getpid(), signal.SIGINT)  # what a user's Ctrl-C (or a kernel interrupt) delivers

    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", step)
    monkeypatch.setattr(async_offpolicy, "Worker", RecordingWorker)
    RecordingWorker.pids = []
    out = tmp_path / "run"
    code = main(cli(out))
    err = capsys.readouterr().err
    assert code == 130 and f"mergelab train --resume {out}" in err and "Traceback" not in err
    assert ckpt.load(out / "checkpoint.pt")["counters"]["env_steps"] == STOP_AT
    assert RecordingWorker.pids and all(gone(pid) for pid in RecordingWorker.pids)
    assert not [p for p in mp.active_children() if p.name == "actor"]
    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", real)
    assert main(["train", "--resume", str(out), "--quiet"]) == 0
    assert log_rows(out / "log.csv") == log_rows(runs["root"] / "a" / "log.csv")
    assert same_weights(out / "checkpoint.pt", runs["root"] / "a" / "checkpoint.pt")


def test_a_second_ctrl_c_stops_at_once_ends_the_actor_and_keeps_the_last_checkpoint(tmp_path, monkeypatch):
    real = AsyncOffPolicyTrainer.step

    def step(self):
        real(self)
        if self.env_steps == STOP_AT:
            raise KeyboardInterrupt  # what the harness raises on a second Ctrl-C

    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", step)
    monkeypatch.setattr(async_offpolicy, "Worker", RecordingWorker)
    RecordingWorker.pids = []
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        train(config(checkpoint_every=200), out, quiet=True)
    assert RecordingWorker.pids and all(gone(pid) for pid in RecordingWorker.pids)
    assert ckpt.load(out / "checkpoint.pt")["counters"]["env_steps"] == 200
    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", real)
    assert resume(out, steps=300, quiet=True).env_steps == 300


def test_an_interrupt_without_output_directory_still_names_it(monkeypatch):
    trainer = AsyncOffPolicyTrainer(config(steps=150))
    trainer._stop_requested = True
    with pytest.raises(TrainingInterrupted, match="nothing saved"):
        trainer.run()


def test_a_failing_actor_is_reported_with_its_traceback():
    state = initial_state(np.random.default_rng(0), 0)
    state["raw"] = [1] * 1000  # longer than any episode: the replay ends early
    with Worker(actor_main, config(), to_numpy(state), name="actor") as actor:
        actor.send(("collect", 10, None))
        with pytest.raises(WorkerFailed, match="(?s)the actor process failed.*ended early"):
            actor.recv()


def test_the_sync_trainer_refuses_an_async_configuration():
    with pytest.raises(ValueError, match="collect='async' is run by another trainer than OffPolicyTrainer"):
        OffPolicyTrainer(config())


@pytest.mark.parametrize("argv, text", [
    (["--collect", "bogus"], "invalid choice: 'bogus'"),
    (["--block-steps", "0"], "block_steps=0; expected an integer >= 1"),
    (["--block-steps", "-5"], "block_steps=-5; expected an integer >= 1"),
    (["--algo", "dueling-dqn", "--collect", "async"], "collect='async' needs a SACD method"),
    (["--algo", "ppo", "--collect", "async"], "collect='async' needs a SACD method"),
    (["--pass-every", "0"], "pass_every=0; expected an integer >= 1"),
    (["--pass-episodes", "0"], "pass_episodes=0; expected an integer >= 1"),
    (["--pass-confirm-episodes", "-1"], "pass_confirm_episodes=-1; expected an integer >= 1"),
    (["--pass-verdict-lag", "0"], "pass_verdict_lag=0; expected an integer >= 1"),
    (["--pass-chunk-episodes", "0"], "pass_chunk_episodes=0; expected an integer >= 1"),
    (["--pass-every", str(10**30)], "pass_every=" + str(10**30)),
])
def test_bad_collection_and_pass_options_are_one_line_errors_before_any_work(argv, text, tmp_path, capsys,
                                                                             monkeypatch):
    from mergelab.training import trainer as T

    monkeypatch.setattr(T, "make_trainer", lambda *a, **k: pytest.fail("work started"))
    out = tmp_path / "x"
    code = None
    try:
        code = main(["train", "--out", str(out), "--steps", "10", *argv])
    except SystemExit as exc:  # argparse's own refusal of a choice
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and text in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_resume_refuses_a_new_collection_mode(runs, capsys):
    assert main(["train", "--resume", str(runs["root"] / "a"), "--collect", "sync"]) == 2
    assert "do not give ['collect']" in capsys.readouterr().err
    assert main(["train", "--resume", str(runs["root"] / "a"), "--until-pass"]) == 2
    assert "do not give ['until-pass']" in capsys.readouterr().err
