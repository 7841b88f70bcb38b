"""Tests for mergestudy.experiments.sweep and the sweep / table / plot commands, with tiny budgets.

One module-scoped sweep (2 methods x 2 seeds, 200 steps, small networks, one run
with a corrupt checkpoint) is shared by the tests below: it completes, one of its
runs is resumed from an interrupted checkpoint, the failing runs are reported
while the others finish, a second sweep skips everything, and `table` and `plot`
produce their files from it. The Ray backend is tested on a local Ray instance.
"""

from __future__ import annotations

import csv
import json
import os
import sys

import pytest

from mergelab.ui import cli
from mergestudy.experiments import sweep as S
from mergelab.training.trainer import TrainConfig, train

STEPS = 200
SMALL = {"hidden_sizes": (16, 16), "batch_size": 16, "learning_starts": 50}
EXTRA = ["--epoch-steps", "100", "--config", "hidden_sizes=16,16", "batch_size=16", "learning_starts=50"]
TRAIN = {"epoch_steps": 100, "agent": SMALL}
ALGOS = ["sacd", "sacd-lag"]
BOGUS = "no-such-method"
BROKEN = "sacd-lag/seed1"


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    # an interrupted run: 100 of the 200 steps, a checkpoint, no sweep marker
    train(TrainConfig(algo="sacd", seed=1, steps=100, epoch_steps=100, agent=SMALL), out / "sacd" / "seed1")
    # a run that dies: its checkpoint is corrupt (the sweep resumes it, the worker refuses it)
    broken = out / BROKEN
    broken.mkdir(parents=True)
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")
    (broken / "config.json").write_text(json.dumps({"method": "sacd-lag", "train": {"seed": 1, "density": "medium"}}))
    first = S.run_sweep(S.SweepConfig(algos=ALGOS, seeds="0-1", steps=STEPS, out=out, train=TRAIN), progress=True)
    first_status = json.loads(first.path.read_text())
    for name in ("checkpoint.pt", "config.json"):  # cleared away: the second sweep starts it afresh
        (broken / name).unlink()
    stamps = {n: {f: os.stat(os.path.join(r["dir"], f)).st_mtime_ns for f in ("policy.pt", S.MARKER, "log.csv")}
              for n, r in first.records.items() if r["status"] == "finished"}
    rc = cli.main(["sweep", "--algos", ",".join(ALGOS), "--seeds", "0-1", "--steps", str(STEPS), "--out", str(out),
                   "--no-progress", "--", *EXTRA])
    second = json.loads((out / S.SWEEP_STATUS_FILE).read_text())
    return {"out": out, "first": first, "first_status": first_status, "stamps": stamps, "rc": rc, "second": second}


def test_sweep_completes_every_run_in_its_own_directory(swept):
    first = swept["first"]
    assert sorted(first.finished) == sorted(f"{a}/seed{k}" for a in ALGOS for k in (0, 1) if f"{a}/seed{k}" != BROKEN)
    for name in first.finished:
        d = swept["out"] / name
        assert (d / "policy.pt").exists() and (d / "checkpoint.pt").exists()
        rows = _rows(d / "log.csv")
        assert [int(r["env_steps"]) for r in rows] == [100, 200]
        cfg = json.loads((d / "config.json").read_text())
        assert cfg["method"] == name.split("/")[0] and cfg["train"]["seed"] == int(name[-1])
        assert cfg["train"]["threads"] == 1 and cfg["agent"]["hidden_sizes"] == [16, 16]
        assert json.loads((d / S.MARKER).read_text())["env_steps"] == STEPS


def test_interrupted_run_is_resumed_not_restarted(swept):
    rec = swept["first"].records["sacd/seed1"]
    assert rec["action"] == "resumed" and json.loads(rec["command"][-1])["resume"] is True
    assert rec["command"][1:4] == ["-P", "-m", "mergestudy.experiments.worker"]  # the working directory is not importable
    assert all(r["action"] == "fresh" for n, r in swept["first"].records.items() if n not in ("sacd/seed1", BROKEN))
    segments = json.loads((swept["out"] / "sacd" / "seed1" / "config.json").read_text())["segments"]
    assert [s["from_step"] for s in segments] == [0, 100]


def test_a_run_that_dies_is_reported_and_the_others_finish(swept):
    first = swept["first"]
    assert first.failed == [BROKEN]
    status = swept["first_status"]
    bad = status["runs"][BROKEN]
    assert bad["status"] == "failed" and bad["returncode"] == 2
    assert "not a readable mergelab file" in bad["stderr_tail"] and "Traceback" not in bad["stderr_tail"]
    assert status["summary"]["finished"] == 3 and status["summary"]["failed"] == 1


def test_second_sweep_skips_finished_runs(swept):
    assert swept["rc"] == 0
    runs = swept["second"]["runs"]
    assert sorted(runs) == sorted([*swept["stamps"], BROKEN]) and runs[BROKEN]["action"] == "fresh"
    for name, stamp in swept["stamps"].items():
        assert runs[name]["status"] == "finished" and runs[name]["action"] == "skipped"
        assert runs[name]["launches"] == 1  # launched once, by the first sweep
        d = swept["out"] / name
        assert {f: os.stat(d / f).st_mtime_ns for f in stamp} == stamp


def test_table_and_plot_from_the_sweep(swept, capsys):
    out = swept["out"]
    assert cli.main(["table", str(out), "--episodes", "2", "--jobs", "1"]) == 0
    printed = capsys.readouterr().out
    for name in ("table.md", "table.csv", "table.json"):
        assert (out / name).stat().st_size > 0
    table = json.loads((out / "table.json").read_text())
    assert [m["method"] for m in table["methods"]] == ["sacd", "sacd-lag"]  # the failed method has no policy
    sacd = table["methods"][0]
    assert sacd["seeds"] == [0, 1] and sacd["paper_table"].startswith("Table IV")
    cell = sacd["cells"]["success_rate"]["medium"]
    assert cell["n"] == 2 and cell["paper"] == 97.5
    for k in (0, 1):  # the table's means are the means of the cached evaluations
        assert (out / "sacd" / f"seed{k}" / "eval_high.json").exists()
    costs = [json.loads((out / "sacd" / f"seed{k}" / "eval_low.json").read_text())["metrics"]["average_cost"]
             for k in (0, 1)]
    assert sacd["cells"]["average_cost"]["low"]["mean"] == pytest.approx(sum(costs) / 2)
    assert "| SACD | ours (2 seeds) |" in printed and "| SACD | paper, Table IV | 94.5 | 97.5 | 99.2 |" in printed
    rows = _rows(out / "table.csv")
    assert [(r["method"], r["source"]) for r in rows][:2] == [("sacd", "ours"), ("sacd", "Table IV (table:rl)")]
    # a second table reads the cached evaluations instead of evaluating again
    before = (out / "sacd" / "seed0" / "eval_medium.json").stat().st_mtime_ns
    assert cli.main(["table", str(out), "--episodes", "2", "--densities", "medium", "--jobs", "1"]) == 0
    assert (out / "sacd" / "seed0" / "eval_medium.json").stat().st_mtime_ns == before

    assert cli.main(["plot", str(out)]) == 0
    for name in ("training_curves.png", "cost_histogram.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_ray_backend_runs_the_same_function(tmp_path, local_ray):
    result = S.run_sweep(S.SweepConfig(algos=["sacd"], seeds=[0], steps=100, out=tmp_path, backend="ray",
                                       train={"epoch_steps": 50, "agent": SMALL}), progress=False)
    listening = {n["NodeManagerAddress"] for n in local_ray.nodes()}
    assert result.finished == ["sacd/seed0"] and result.failed == []
    assert listening == {"127.0.0.1"}  # the local instance's nodes listen on the loopback address only
    rec = result.records["sacd/seed0"]
    assert rec["returncode"] == 0 and rec["command"][0] == sys.executable
    assert [int(r["env_steps"]) for r in _rows(tmp_path / "sacd" / "seed0" / "log.csv")] == [50, 100]
    assert json.loads(result.path.read_text())["backend"] == "ray"


def test_ray_backend_without_ray_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ValueError, match=r"mergelab\[ray\]"):
        S.run_sweep(S.SweepConfig(algos=["sacd"], seeds=[0], steps=10, out=tmp_path, backend="ray"),
                    progress=False)


# ---------------------------------------------------------------- small pieces, no training
def test_parse_seeds():
    assert S.parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert S.parse_seeds("0,2,7") == [0, 2, 7]
    assert S.parse_seeds(" 0-1 , 9") == [0, 1, 9]
    for bad in ("", "4-2", "a", "-1", "0-2,1", "1.5"):
        with pytest.raises(ValueError, match="seeds"):
            S.parse_seeds(bad)


@pytest.mark.parametrize("kwargs, match", [
    ({"steps": 0}, "steps=0"),
    ({"jobs": 0}, "jobs=0"),
    ({"backend": "slurm"}, "backend='slurm'"),
    ({"address": "ray://x:10001"}, "address"),
    ({"algos": "sacd,sacd"}, "repeats"),
    ({"seeds": [0, -1]}, "seeds"),
    ({"train": {"seed": 3}}, "set by the sweep"),
    ({"method_train": {"sacd": {"steps": 9}}}, "set by the sweep"),
    ({"density": "dense"}, "density='dense'"),
])
def test_sweep_config_rejects_bad_input(tmp_path, kwargs, match):
    base = {"algos": ["sacd"], "seeds": [0], "steps": 10, "out": tmp_path}
    with pytest.raises(ValueError, match=match):
        S.SweepConfig(**{**base, **kwargs})


def test_run_state_and_commands(tmp_path):
    spec = S.SweepConfig(algos=["sacd"], seeds=[3], steps=50, out=tmp_path, train={"risk": 20}).runs()[0]
    assert spec.out == str(tmp_path.resolve() / "sacd" / "seed3")
    assert S.run_state(spec.out, 50) == "new"
    cmd = S.train_command(spec, resume=False)
    doc = json.loads(cmd[-1])
    assert cmd[1:4] == ["-P", "-m", "mergestudy.experiments.worker"] and doc["resume"] is False
    assert doc["config"] == {"algo": "sacd", "seed": 3, "steps": 50, "density": "medium", "threads": 1, "risk": 20}
    assert json.loads(S.train_command(spec, resume=True)[-1])["resume"] is True
    d = tmp_path / "sacd" / "seed3"
    d.mkdir(parents=True)
    (d / "checkpoint.pt").write_bytes(b"x")
    assert S.run_state(d, 50) == "resume"
    (d / "policy.pt").write_bytes(b"x")
    (d / S.MARKER).write_text(json.dumps({"env_steps": 50}))
    assert S.run_state(d, 50) == "finished"
    assert S.run_state(d, 80) == "resume"  # asked for more steps: continue it


def test_resume_of_another_run_is_refused_without_starting_it(tmp_path):
    spec = S.SweepConfig(algos=["sacd"], seeds=[0], steps=50, out=tmp_path).runs()[0]
    d = tmp_path / "sacd" / "seed0"
    d.mkdir(parents=True)
    (d / "checkpoint.pt").write_bytes(b"x")
    (d / "config.json").write_text(json.dumps({"method": "sacd-lag", "train": {"seed": 0, "density": "medium"}}))
    from dataclasses import asdict

    rec = S.execute_run(asdict(spec))
    assert rec["status"] == "failed" and rec["command"] is None and "sacd-lag" in rec["stderr_tail"]


def test_cli_refuses_unknown_method_before_starting_anything(tmp_path, capsys):
    rc = cli.main(["sweep", "--algos", f"sacd,{BOGUS}", "--seeds", "0", "--steps", "10", "--out", str(tmp_path)])
    assert rc == 2
    assert BOGUS in capsys.readouterr().err
    assert not (tmp_path / "sacd").exists()
    # bad train options, abbreviations and the sweep's own options are refused before any run starts
    for extra, text in ((["--", "--ou", "elsewhere"], "unrecognised"), (["--", "--out", "x"], "set by the sweep"),
                        (["--", "--risk", "150"], "risk=150.0"), (["--", "--config", "bogus=1"], "bogus")):
        rc = cli.main(["sweep", "--algos", "sacd", "--seeds", "0", "--steps", "10", "--out", str(tmp_path), *extra])
        err = capsys.readouterr().err
        assert rc == 2 and text in err and "Traceback" not in err, (extra, err)
    assert not (tmp_path / "sacd").exists()


def test_per_method_arguments_and_merged_config(tmp_path):
    cfg = S.SweepConfig(algos=["sacd", "ppo"], seeds=[0], steps=10, out=tmp_path,
                        train={"epoch_steps": 5, "agent": {"hidden_sizes": (16, 16), "batch_size": 16}},
                        method_train={"sacd": {"agent": {"learning_starts": 50, "batch_size": 32}},
                                      "ppo": {"agent": {"n_steps": 64}}})
    sacd, ppo = cfg.runs()
    assert sacd.train == {"epoch_steps": 5, "agent": {"hidden_sizes": (16, 16), "batch_size": 32, "learning_starts": 50}}
    assert ppo.train == {"epoch_steps": 5, "agent": {"hidden_sizes": (16, 16), "batch_size": 16, "n_steps": 64}}
    with pytest.raises(ValueError, match="not among algos"):
        S.SweepConfig(algos=["sacd"], seeds=[0], steps=10, out=tmp_path, method_train={"ppo": {}})
    args = cli.build_parser().parse_args(["sweep", "--algos", "sacd,ppo", "--steps", "10", "--out", str(tmp_path),
                                          "--for", "ppo", "--config n_steps=64", "--for", "ppo", "--risk 20",
                                          "--", "--epoch-steps", "5"])
    from mergestudy.commands.sweep import method_fields, train_fields

    assert method_fields(args.method_extra) == {"ppo": {"agent": {"n_steps": 64}, "risk": 20.0}}
    assert train_fields(args.extra, "--") == {"epoch_steps": 5}


def test_sweep_children_do_not_import_modules_from_the_working_directory(tmp_path, monkeypatch):
    """A module planted where the sweep is started (here tqdm.py, which training imports) is never run."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tqdm.py").write_text("open('HIJACKED', 'w').close()\nraise SystemExit('hijacked')\n")
    result = S.run_sweep(S.SweepConfig(algos=["sacd"], seeds=[0], steps=20, out=tmp_path / "s",
                                       train={"epoch_steps": 10, "agent": {**SMALL, "learning_starts": 5}}),
                         progress=False)
    assert result.finished == ["sacd/seed0"] and not (tmp_path / "HIJACKED").exists()


def test_a_background_sweep_stops_in_order_on_sigterm(tmp_path):
    """Started as a non-interactive shell starts a background job (SIGINT ignored), ``kill`` still stops the
    sweep in order: the run writes a checkpoint, the status says interrupted, the exit code is 130."""
    import signal
    import subprocess
    import time

    out = tmp_path / "sweep"
    cmd = [sys.executable, "-c", "import sys; from mergelab.ui.cli import main; sys.exit(main(sys.argv[1:]))",
           "sweep", "--algos", "sacd", "--seeds", "0", "--steps", "100000", "--out", str(out), "--jobs", "1",
           "--no-progress", "--", *EXTRA]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    log = out / "sacd" / "seed0" / "log.csv"
    deadline = time.monotonic() + 120
    while not (log.exists() and len(log.read_text().splitlines()) >= 2) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert log.exists(), "the run did not start"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert (out / "sacd" / "seed0" / "checkpoint.pt").exists()
    status = json.loads((out / "sweep.json").read_text())
    assert status["runs"]["sacd/seed0"]["status"] == "interrupted"
