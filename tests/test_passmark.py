"""The pass mark: its scenes, its verdict, stopping at the first confirmed pass in either collection mode,
verdicts pending across an interrupt and at the cap, and the same verdicts in and out of process."""

from __future__ import annotations

import json
import os
import signal

import pytest
import torch

from mergelab.training import checkpoint as ckpt, passmark
from mergelab.training.async_offpolicy import AsyncOffPolicyTrainer
from mergelab.training.config import MAX_STEPS
from mergelab.training.evaluation import load_policy_file
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergelab.training.harness import EVAL_SEED_BASE, REPORT_SEEDS
from mergelab.training.seeds import PASS_SEED_BASE
from mergelab.training.passmark import (EvaluationPool, PassMark, check_seed_bases,
                                        chunks, evaluate_chunk)
from mergelab.training.trainer import TrainConfig, TrainingInterrupted, resume, train

SMALL = {"hidden_sizes": (16, 16), "batch_size": 32, "learning_starts": 200, "update_every": 4,
         "buffer_size": 5000}


class Lenient(PassMark):
    """A pass mark an untrained policy can meet, decided by the scenes' cost limits, so that the verdicts
    are known in advance: a check (5 scenes) passes when its mean eta is below 0.0575, a confirmation (3
    scenes) below 0.044. With config()'s scenes the first check passes and its confirmation fails, the
    second passes both."""

    def judge(self, rows, etas):
        verdict = super().judge(rows, etas)
        return {**verdict, "passed": verdict["eta"] < (0.0575 if len(rows) == 5 else 0.044)}


def config(**kw) -> TrainConfig:
    base = dict(algo="sacd-lag-tm", steps=1000, seed=3, epoch_steps=100, checkpoint_every=100, agent=SMALL,
                until_pass=True, pass_every=EVERY, pass_episodes=5, pass_confirm_episodes=3, pass_verdict_lag=LAG)
    return TrainConfig(**{**base, **kw})


EVERY, LAG = 250, 200
PASS_AT = 2 * EVERY
"""The step of the first check that the lenient mark passes with its confirmation (the second check)."""


def rows(n=100, success=95, crashed=1, cost=0.05):
    return [{"success": i < success, "crashed": i < crashed, "cost": cost, "merged": True, "time": 10.0,
             "time_to_merge": 5.0, "return": 1.0, "interventions": 0, "rho": 0.7} for i in range(n)]


def test_pass_seeds_are_disjoint_from_training_evaluation_and_report_seeds():
    assert PASS_SEED_BASE >= EVAL_SEED_BASE + MAX_STEPS  # beyond every evaluation during training
    assert PASS_SEED_BASE >= 2**32 and all(hi <= 2**32 for _, hi in REPORT_SEEDS)  # and every training seed
    assert FINAL_EVAL_SEED_BASE < 2**32
    first = [check_seed_bases(j, 100, 400) for j in range(4)]
    assert first[0] == (PASS_SEED_BASE, PASS_SEED_BASE + 100)
    assert all(b[0] == a[1] + 400 for a, b in zip(first, first[1:]))  # every check has scenes of its own
    assert chunks(PASS_SEED_BASE, 120, 50) == [(PASS_SEED_BASE, 50), (PASS_SEED_BASE + 50, 50),
                                               (PASS_SEED_BASE + 100, 20)]
    assert chunks(PASS_SEED_BASE, 60, 25) == [(PASS_SEED_BASE, 25), (PASS_SEED_BASE + 25, 25),
                                              (PASS_SEED_BASE + 50, 10)]


@pytest.mark.parametrize("case, passed", [
    (dict(), True), (dict(success=94), False), (dict(crashed=1), True), (dict(crashed=2), False),
    (dict(cost=0.0499), True), (dict(cost=0.0501), False),
])
def test_the_verdict_reads_success_collisions_and_cost_against_eta(case, passed):
    verdict = PassMark().judge(rows(**case), [0.05] * 100)
    assert verdict["passed"] is passed and verdict["episodes"] == 100 and verdict["eta"] == pytest.approx(0.05)


@pytest.fixture(scope="module")
def lenient():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(passmark, "PASS_MARK", Lenient())
        yield


@pytest.fixture(scope="module")
def passed(lenient, tmp_path_factory):
    """A sync and an async run that stop at their first confirmed pass."""
    root = tmp_path_factory.mktemp("pass")
    return {collect: (root / collect, train(config(collect=collect), root / collect, quiet=True))
            for collect in ("sync", "async")}


@pytest.mark.parametrize("collect, stops_at", [("sync", PASS_AT), ("async", PASS_AT + LAG)])
def test_a_run_stops_at_its_first_confirmed_pass(collect, stops_at, passed):
    out, result = passed[collect]
    p = result.pass_mark
    assert p["passed"] and p["env_steps_to_pass"] == PASS_AT and p["stopped_at"] == stops_at
    assert result.env_steps == stops_at and p["wall_time_to_pass"] > 0
    first, second = p["checks"]
    assert (first["env_steps"], second["env_steps"]) == (EVERY, PASS_AT)
    assert first["check"]["passed"] and not first["confirm"]["passed"] and not first["passed"]  # confirmed or not
    assert second["passed"] and second["confirm"]["episodes"] == 3 and p["pass_mark"]["check_episodes"] == 5
    assert json.loads((out / "pass.json").read_text()) == ckpt.nan_to_none(json.loads(json.dumps(p)))
    policy = load_policy_file(out / "pass_policy.pt")
    assert policy.meta["env_steps"] == PASS_AT and policy.method == "sacd-lag-tm"
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["pass_seeds"].startswith(f"check j (the policy of step {EVERY} (j + 1)): 8589934592 + 8 j + i")
    if collect == "sync":  # it stopped at the pass: the passing policy is the run's last one
        assert torch.equal(torch.load(out / "pass_policy.pt")["policy"]["state_dict"]["body.0.weight"],
                           torch.load(out / "policy.pt")["policy"]["state_dict"]["body.0.weight"])


def test_both_modes_write_the_same_files(passed):
    names = {c: sorted(p.name for p in passed[c][0].iterdir()) for c in passed}
    assert names["sync"] == names["async"] and {"pass.json", "pass_policy.pt"} <= set(names["sync"])


def test_a_passed_run_resumed_trains_no_further(passed, tmp_path):
    import shutil

    out = tmp_path / "r"
    shutil.copytree(passed["sync"][0], out)
    again = resume(out, steps=3000, quiet=True)
    assert again.env_steps == PASS_AT and again.pass_mark["env_steps_to_pass"] == PASS_AT


def test_a_verdict_pending_at_the_cap_is_read_at_the_cap(lenient, tmp_path):
    result = train(config(collect="async", steps=PASS_AT + 100), tmp_path / "r", quiet=True)
    p = result.pass_mark
    assert result.env_steps == PASS_AT + 100 and p["passed"] and p["env_steps_to_pass"] == PASS_AT
    assert p["stopped_at"] == PASS_AT + 100
    assert p["pending"] == []


def test_a_pending_verdict_survives_an_interrupt_and_the_resumed_run_is_the_same(lenient, tmp_path, monkeypatch):
    straight = train(config(collect="async"), tmp_path / "straight", quiet=True)
    real = AsyncOffPolicyTrainer.step

    def step(self):
        real(self)
        if self.env_steps == EVERY + 50:  # the check of step EVERY is pending (due at EVERY + LAG)
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", step)
    out = tmp_path / "part"
    with pytest.raises(TrainingInterrupted):
        train(config(collect="async"), out, quiet=True)
    state = ckpt.load(out / "checkpoint.pt")
    assert [c["env_steps"] for c in json.loads(state["pass_mark"]["json"])["pending"]] == [EVERY]
    monkeypatch.setattr(AsyncOffPolicyTrainer, "step", real)
    resumed = resume(out, quiet=True)
    strip = lambda checks: [{k: v for k, v in c.items() if "wall_time" not in k}  # noqa: E731
                            | {p: {k: v for k, v in c[p].items() if k != "wall_time"} if c[p] else None
                               for p in ("check", "confirm")} for c in checks]
    assert strip(resumed.pass_mark["checks"]) == strip(straight.pass_mark["checks"])
    assert resumed.env_steps == straight.env_steps == PASS_AT + LAG
    drop = lambda log: [[v for k, v in r.items() if k != "wall_time" and v == v] for r in log]  # noqa: E731
    assert drop(resumed.log) == drop(straight.log)


def test_the_evaluation_processes_give_the_verdicts_of_the_loop(tmp_path):
    from mergelab.agents import SACD, SACDConfig

    policy = SACD(45, 5, SACDConfig(hidden_sizes=(16, 16)), seed=1).policy_state()
    spec = {"density": "medium", "shield": "mpc", "env": None, "conditioning": None}
    here = evaluate_chunk(policy, spec, PASS_SEED_BASE, 2)
    pool = EvaluationPool()
    try:
        pool.submit(("k",), policy, spec, PASS_SEED_BASE, 2)
        assert pool.wait([("k",)], interrupted=lambda: False)
        there, wall = pool.results[("k",)]
    finally:
        pool.close()
    assert there == here and wall > 0


def test_a_pass_is_ruled_out_exactly_when_no_completion_of_the_scenes_could_pass():
    """Over every prefix of up to 6 of 8 scenes (each a success, a plain failure or a collision), ruled_out
    holds if and only if every completion of the prefix fails the success or the collision rate."""
    import itertools

    mark = PassMark(success_rate=75.0, collision_rate=0.125)  # of 8 scenes: at most 2 failures, 1 collision
    outcomes = {"s": (True, False), "f": (False, False), "c": (False, True)}

    def scene(o):
        return {"success": outcomes[o][0], "crashed": outcomes[o][1]}

    def fails(seq):
        n = len(seq)
        return 100.0 * seq.count("s") / n < mark.success_rate or seq.count("c") / n > mark.collision_rate

    for k in range(7):
        for prefix in itertools.product("sfc", repeat=k):
            completions = itertools.product("sfc", repeat=8 - k)
            every_completion_fails = all(fails(prefix + rest) for rest in completions)
            assert mark.ruled_out([scene(o) for o in prefix], 8) is every_completion_fails, prefix
    with pytest.raises(ValueError, match="9 rows of 8 planned episodes"):
        mark.ruled_out([scene("s")] * 9, 8)


def test_the_chunk_size_changes_no_scene_of_a_check(tmp_path):
    """Each chunk runs in a fresh environment and each scene depends on its seed only, so checks evaluated in
    chunks of 2 and of 5 scenes read the same metrics (the chunk size only sets where a check can stop)."""
    checks = {}
    for size in (2, 5):
        run = train(config(steps=2 * EVERY, pass_stop_early=False, pass_chunk_episodes=size), tmp_path / str(size),
                    quiet=True)
        checks[size] = [{part: {k: v for k, v in c[part].items() if k != "wall_time"} if c[part] else None
                         for part in ("check", "confirm")} for c in run.pass_mark["checks"]]
        assert json.loads((tmp_path / str(size) / "pass.json").read_text())["pass_mark"]["chunk_episodes"] == size
    assert len(checks[2]) == 2 and checks[2] == checks[5]


@pytest.mark.parametrize("collect", ["sync", "async"])
def test_stopping_a_check_early_gives_the_verdicts_of_every_scene(collect, tmp_path, monkeypatch):
    """Checks of 6 scenes and confirmations of 4 in chunks of 2: a check stops at the first chunk whose
    failures rule a pass out, and the run reaches the same verdicts at the same steps as with every scene."""
    runs = {early: train(config(collect=collect, pass_episodes=6, pass_confirm_episodes=4, pass_stop_early=early,
                                pass_chunk_episodes=2, steps=750), tmp_path / str(early), quiet=True)
            for early in (True, False)}
    checks = {early: r.pass_mark["checks"] for early, r in runs.items()}
    assert [c["passed"] for c in checks[True]] == [c["passed"] for c in checks[False]]
    assert runs[True].env_steps == runs[False].env_steps == 750 and len(checks[True]) == 3
    for early, every in zip(checks[True], checks[False]):
        assert every["check"]["episodes"] == every["check"]["planned_episodes"] == 6
        assert early["check"]["planned_episodes"] == 6 and early["check"]["episodes"] in (2, 4, 6)
        if early["check"]["episodes"] < 6:  # stopped early: failed, and already failed on its first scenes
            assert not early["check"]["passed"] and not every["check"]["passed"]
    assert any(c["check"]["episodes"] < 6 for c in checks[True])  # an untrained policy fails at once
