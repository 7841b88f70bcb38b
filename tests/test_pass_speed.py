"""``mergelab bench pass``: runs with tiny options, writes its report, refuses bad options before any work."""

from __future__ import annotations

import json

import pytest

from mergelab.bench import pass_speed
from mergelab.ui.cli import main

TINY = ["--seeds", "1", "--cap", "600", "--every", "300", "--eval-episodes", "5", "--confirm-episodes", "5",
        "--config", "hidden_sizes=16,16", "batch_size=32", "learning_starts=200", "update_every=4",
        "buffer_size=5000"]


def test_the_bench_runs_with_tiny_options_and_writes_its_report(tmp_path, capsys):
    out = tmp_path / "sub" / "bench.json"
    assert main(["bench", "pass", *TINY, "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ratio median(async) / median(sync)" in text and "seed(s) missed the cap" in text
    report = json.loads(out.read_text())
    assert {"command", "commit", "date", "wall_time_s", "cores", "runs", "sync", "async", "ratio_run_wall_time",
            "settings"} <= set(report)
    assert report["command"].startswith("mergelab bench pass") and report["cores"] >= 1
    assert [(r["seed"], r["collect"]) for r in report["runs"]] == [(0, "sync"), (0, "async")]
    for r in report["runs"]:
        assert r["env_steps"] == 600 if not r["passed"] else r["env_steps_to_pass"] <= 600
        assert r["run_wall_time"] > 0 and r["checks"] == 2 and 1 <= r["evaluated_scenes"] <= 20
        assert r["evaluation_wall_time"] > 0
    for mode in ("sync", "async"):
        assert report[mode]["seeds"] == 1 and 0 <= report[mode]["missed_cap"] <= 1


def test_seeds_alternate_which_mode_runs_first():
    plan = pass_speed.configs(seeds=3, cap=100, every=50, eval_episodes=1, confirm_episodes=1,
                              agent={"hidden_sizes": (8,)})
    assert [(s, m) for s, m, _ in plan] == [(0, "sync"), (0, "async"), (1, "async"), (1, "sync"), (2, "sync"),
                                            (2, "async")]
    assert all(c.until_pass and c.steps == 100 and c.collect == m for _, m, c in plan)


def test_only_the_async_runs_take_the_levers():
    from mergelab.training.config import TrainConfig

    plan = pass_speed.configs(seeds=2, cap=100, every=50, eval_episodes=1, confirm_episodes=1,
                              agent={"hidden_sizes": (8,)}, async_agent={"batch_size": 64})
    for _, mode, c in plan:
        assert c.agent["hidden_sizes"] == (8,)
        assert c.agent.get("batch_size") == (64 if mode == "async" else None)
        assert c.pass_stop_early is (mode == "async")
    plan = pass_speed.configs(seeds=1, cap=100, every=50, eval_episodes=1, confirm_episodes=1, async_stop_early=False)
    assert not any(c.pass_stop_early for _, _, c in plan)
    plan = pass_speed.configs(seeds=1, cap=100, every=50, eval_episodes=1, confirm_episodes=1)
    assert {c.pass_chunk_episodes for _, _, c in plan} == {TrainConfig.pass_chunk_episodes}  # async as sync
    plan = pass_speed.configs(seeds=2, cap=100, every=50, eval_episodes=1, confirm_episodes=1, async_chunk_episodes=25)
    assert [(m, c.pass_chunk_episodes) for _, m, c in plan] == [("sync", 50), ("async", 25), ("async", 25),
                                                                 ("sync", 50)]


def test_a_missed_cap_counts_as_slower_than_every_pass():
    assert pass_speed.median_or_missed([10.0, None, 30.0]) == 30.0
    assert pass_speed.median_or_missed([10.0, None, None]) is None
    summary = pass_speed.summarise([
        {"collect": "sync", "passed": True, "env_steps_to_pass": 100, "wall_time_to_pass": 9.0, "run_wall_time": 10.0},
        {"collect": "async", "passed": True, "env_steps_to_pass": 200, "wall_time_to_pass": 5.0, "run_wall_time": 6.0}])
    assert summary["ratio_run_wall_time"] == pytest.approx(0.6) and summary["sync"]["missed_cap"] == 0


@pytest.mark.parametrize("argv, text", [
    (["--seeds", "0"], "--seeds 0"), (["--cap", "0"], "--cap 0"), (["--every", "-1"], "--every -1"),
    (["--eval-episodes", "0"], "--eval-episodes 0"), (["--confirm-episodes", "0"], "--confirm-episodes 0"),
    (["--block-steps", "0"], "--block-steps 0"), (["--verdict-lag", "0"], "--verdict-lag 0"),
    (["--async-chunk-episodes", "0"], "--async-chunk-episodes 0"), (["--threads", "0"], "--threads 0"),
    (["--config", "batch_size=0"], "batch_size=0"),
    (["--async-config", "batch_size=0"], "batch_size=0"), (["--async-config", "env.vehicles_count=3"], "--async-config"),
    (["--async-config", "update_precision=half"], "update_precision='half'; expected one of"),
    (["--json", "{dir}"], "--json"),
])
def test_bad_options_are_one_line_errors_before_any_run(argv, text, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(pass_speed, "run_once", lambda config: pytest.fail("a run started"))
    argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
    assert main(["bench", "pass", *argv]) == 2
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1


def test_lesson_06s_own_run_uses_the_levers_the_committed_benchmark_measured():
    """The cell that trains the learner's own run sets the async collection, the hyperparameters, the chunk
    size and the cap of the committed ``bench_pass.json``'s async runs, and leaves the checks' early stop at its
    default (on)."""
    import re
    from pathlib import Path

    from mergelab.training.config import TrainConfig

    root = Path(__file__).resolve().parents[1]
    bench = json.loads((root / "data" / "speed" / "bench_pass.json").read_text())
    nb = json.loads((root / "lessons" / "06_lagrangian_sacd.ipynb").read_text(encoding="utf-8"))
    (cell,) = [c for c in nb["cells"] if c["cell_type"] == "code" and "until_pass=True" in "".join(c["source"])]
    src = "".join(cell["source"])
    assert 'collect="async"' in src and "pass_stop_early" not in src
    m = re.search(r'agent=\{"batch_size": (\d+), "update_precision": PRECISION,', src)
    assert m and 'PRECISION = "bfloat16" if bfloat16_is_faster() else "float32"' in src
    assert {"batch_size": int(m.group(1)), "update_precision": "bfloat16"} == bench["settings"]["async_agent"]
    assert bench["settings"]["async_stop_early"] is True and bench["async"]["missed_cap"] == 0
    chunk = re.search(r"pass_chunk_episodes=(\d+)", src)
    default = TrainConfig.pass_chunk_episodes
    assert (int(chunk.group(1)) if chunk else default) == bench["settings"].get("async_chunk_episodes", default)
    cap = re.search(r"CAP = \d+ if FAST else ([\d_]+)", src)
    assert cap and int(cap.group(1)) == bench["settings"]["cap"]
