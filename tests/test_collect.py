"""``mergelab collect``: a campaign's finished runs copied into data/ (small files only, policy paths rewritten,
nothing overwritten) and data/runs.md regenerated from the committed runs."""

import json
import shutil
from pathlib import Path

import pytest

import mergelab
from mergestudy.experiments import collect as K
from mergestudy.experiments import sweep as S
from mergelab.ui import cli

ROOT = Path(mergelab.__file__).resolve().parents[1]
DATA = ROOT / "data"
DONE = "results/sacd-lag-tm/seed0"
"""A finished run of the fake campaign: a committed run with its marker, as the sweep leaves it."""
TRAINED = "results/sacd/seed1"
"""Trained (policy and marker) but not evaluated: the campaign still has to evaluate it."""
STARTED = "shield/horizon/seed0"
"""Interrupted: a checkpoint, no marker."""
SMALL = ["policy.pt", "config.json", "log.csv", "eval_log.csv", "eval_high.json", "eval_medium.json",
         "eval_low.json", "done.json"]


def _run(campaign: Path, rel: str, evals: bool = True, marker: bool = True) -> Path:
    """``data/<rel>`` copied to ``campaign/<rel>`` (policy first, so the evaluations are newer), with the big files
    a real run also holds and the evaluations' policy field as the campaign writes it (an absolute path)."""
    src, d = DATA / rel, campaign / rel
    d.mkdir(parents=True)
    for name in ("policy.pt", "config.json", "log.csv", "eval_log.csv"):
        shutil.copy(src / name, d / name)
    for dens in ("high", "medium", "low") if evals else ():
        rep = json.loads((src / f"eval_{dens}.json").read_text())
        (d / f"eval_{dens}.json").write_text(json.dumps({**rep, "policy": str(d / "policy.pt")}, indent=2) + "\n")
    (d / "checkpoint.pt").write_bytes(b"a replay buffer" * 100)
    (d / "train.out").write_text("50000 env steps\n")
    (d / "train.err").write_text("")
    if marker:
        cfg = json.loads((d / "config.json").read_text())
        (d / S.MARKER).write_text(json.dumps({"algo": cfg["method"], "seed": cfg["train"]["seed"],
                                              "env_steps": 50_000, "steps": 50_000}))
    return d


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("campaign")
    _run(out, DONE)
    _run(out, TRAINED, evals=False)
    _run(out, STARTED, evals=False, marker=False)
    return out


@pytest.fixture
def repo(tmp_path) -> Path:
    """A fresh repository whose data directory is ``repo/data``."""
    (tmp_path / ".git").mkdir()
    (tmp_path / "data").mkdir()
    return tmp_path


def _snapshot(d: Path) -> dict:
    return {p.relative_to(d).as_posix(): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(d.rglob("*"))
            if p.is_file()}


def test_only_finished_and_evaluated_runs_count(campaign):
    assert K.finished_runs(campaign) == [campaign / DONE]
    (campaign / TRAINED / "eval_medium.json").write_text("{}")  # an unreadable evaluation is still missing
    try:
        assert K.finished_runs(campaign) == [campaign / DONE]
    finally:
        (campaign / TRAINED / "eval_medium.json").unlink()


def test_collect_copies_the_small_files_with_the_policy_path_rewritten(campaign, repo):
    done = K.collect(campaign, repo / "data")
    assert [(c.run, c.action) for c in done] == [(DONE, "copied")]
    assert done[0].files == SMALL and not done[0].kept
    dst = repo / "data" / DONE
    assert sorted(p.name for p in dst.iterdir()) == sorted(SMALL)  # no checkpoint.pt, train.out, train.err
    assert not (repo / "data" / TRAINED).exists() and not (repo / "data" / STARTED).exists()
    for name in ("policy.pt", "config.json", "log.csv", "eval_log.csv", "done.json"):
        assert (dst / name).read_bytes() == (campaign / DONE / name).read_bytes()
    for dens in ("high", "medium", "low"):
        rep = json.loads((dst / f"eval_{dens}.json").read_text())
        assert rep["policy"] == f"data/{DONE}/policy.pt"
        # the rest as the campaign wrote it, and the file as the committed ones are written
        assert rep == {**json.loads((campaign / DONE / f"eval_{dens}.json").read_text()), "policy": rep["policy"]}
        assert (dst / f"eval_{dens}.json").read_bytes() == (DATA / DONE / f"eval_{dens}.json").read_bytes()
    assert not list(dst.glob(".*.tmp"))  # the atomic writes' temporary files are gone


def test_collect_is_idempotent_and_fills_in_missing_files(campaign, repo):
    K.collect(campaign, repo / "data")
    before = _snapshot(repo / "data")
    again = K.collect(campaign, repo / "data")
    assert [(c.run, c.action, c.files) for c in again] == [(DONE, "skipped", [])]
    assert _snapshot(repo / "data") == before  # nothing rewritten
    dst = repo / "data" / DONE
    (dst / "log.csv").unlink()
    (dst / "eval_low.json").unlink()
    (dst / "eval_high.json").write_text("{}")  # differs from the run's: kept, never overwritten
    third = K.collect(campaign, repo / "data")
    assert [(c.run, c.action) for c in third] == [(DONE, "copied")]
    assert third[0].files == ["log.csv", "eval_low.json"] and third[0].kept == ["eval_high.json"]
    assert (dst / "log.csv").read_bytes() == before[f"{DONE}/log.csv"][0]
    assert (dst / "eval_low.json").read_bytes() == before[f"{DONE}/eval_low.json"][0]
    assert (dst / "eval_high.json").read_text() == "{}"


def test_a_different_committed_policy_is_a_conflict_and_left_untouched(campaign, repo):
    dst = repo / "data" / DONE
    dst.mkdir(parents=True)
    (dst / "policy.pt").write_bytes(b"another run's policy")
    (dst / "log.csv").write_text("env_steps\n1\n")
    before = _snapshot(repo / "data")
    done = K.collect(campaign, repo / "data")
    assert [(c.run, c.action, c.files) for c in done] == [(DONE, "conflict", [])]
    assert "policy.pt" in done[0].reason and "differs" in done[0].reason
    assert _snapshot(repo / "data") == before
    assert sorted(p.name for p in dst.iterdir()) == ["log.csv", "policy.pt"]


def test_dry_run_writes_nothing(campaign, repo):
    done = K.collect(campaign, repo / "data", dry_run=True)
    assert [(c.run, c.action, c.files) for c in done] == [(DONE, "copied", SMALL)]
    assert list((repo / "data").iterdir()) == []


def test_runs_md_is_reproduced_from_the_committed_runs():
    committed = (DATA / K.RUNS_FILE).read_text()
    assert K.runs_table(DATA) == committed
    listed = [line.split("`")[1] for line in committed.splitlines() if line.startswith("| `")]
    assert listed == [d.relative_to(DATA).as_posix() for d in K.table_runs(DATA)]
    assert "results/sacd-lag-tm/seed0" in listed and "dial-time/dial-tight/risk10/seed0" in listed
    assert not any(r.startswith("risk/") for r in listed)


def test_cli_collects_prints_a_line_per_run_and_writes_runs_md(campaign, repo, capsys):
    into = repo / "data"
    assert cli.main(["collect", str(campaign), "--into", str(into), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert f"would copy  {DONE}" in out and "1 copied, 0 skipped, 0 conflicts" in out and "dry run" in out
    assert list(into.iterdir()) == []
    assert cli.main(["collect", str(campaign), "--into", str(into)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"copied      {DONE}  wrote 8 files") and len(lines) == 2
    assert "1 finished run in" in lines[1] and "1 copied, 0 skipped, 0 conflicts" in lines[1]
    runs_md = (into / K.RUNS_FILE).read_text()
    assert runs_md.startswith(K.RUNS_HEADER)
    row = next(line for line in (DATA / K.RUNS_FILE).read_text().splitlines() if line.startswith(f"| `{DONE}`"))
    assert runs_md == K.RUNS_HEADER + row + "\n"  # the same row as the committed table's
    assert cli.main(["collect", str(campaign), "--into", str(into)]) == 0
    assert "0 copied, 1 skipped, 0 conflicts" in capsys.readouterr().out


@pytest.mark.parametrize("which, what", [("campaign", "missing"), ("campaign", "file"), ("into", "missing"),
                                         ("into", "file")])
def test_cli_bad_directories_are_one_line_errors_before_any_work(campaign, repo, tmp_path, capsys, which, what):
    bad = tmp_path / "nope"
    if what == "file":
        bad.write_text("x")
    camp, into = (bad, repo / "data") if which == "campaign" else (campaign, bad)
    assert cli.main(["collect", str(camp), "--into", str(into)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("mergelab collect: error: ")
    assert ("CAMPAIGN_DIR" if which == "campaign" else "--into") in err and str(bad) in err
    assert ("no such directory" if what == "missing" else "a directory, not a file") in err
    assert list((repo / "data").iterdir()) == []


def test_a_resumed_run_lists_every_segment(tmp_path):
    d = tmp_path / "results" / "sacd" / "seed3"
    d.mkdir(parents=True)
    (d / "policy.pt").write_bytes(b"x")
    segs = [{"command": f"mergelab sweep part{i}", "commit": c * 40, "date": date, "cores": 2}
            for i, (c, date) in enumerate([("a", "2026-12-17T01:02:59+00:00"), ("b", "2026-12-17T03:00:00+00:00"),
                                            ("c", "2026-12-17T05:00:00+01:00")])]
    (d / "config.json").write_text(json.dumps({"segments": segs, "commit": "c" * 40, "wall_time": 99.5,
                                               "eval_wall_time": 10.4, "cores": 2}))
    for dens, wall, eps in (("high", 30.2, 400), ("medium", 300.4, 2000), ("low", 30.0, 400)):
        (d / f"eval_{dens}.json").write_text(json.dumps({"wall_time_s": wall, "episodes": eps}))
    assert K.table_runs(tmp_path) == [d]
    assert K.runs_table(tmp_path) == K.RUNS_HEADER + (
        "| `results/sacd/seed3` | `mergelab sweep part0 ; mergelab sweep part1 ; mergelab sweep part2` | "
        "ccccccc, bbbbbbb, aaaaaaa | 2026-12-17 01:02 | 100 s + 10 s during training | 361 s (3 × 400 episodes) "
        "| 2 |\n")
    (d / "eval_low.json").unlink()  # evaluated at two densities: listed with those two
    assert "| 331 s (2 × 400 episodes) |" in K.runs_table(tmp_path)
    for dens in ("high", "medium"):
        (d / f"eval_{dens}.json").unlink()  # no final evaluation: not a run of the table
    assert K.table_runs(tmp_path) == []


def test_a_conditioned_runs_further_risks_are_collected_with_the_policy_rewritten(tmp_path, repo):
    out = tmp_path / "c"
    d = _run(out, DONE)
    rep = json.loads((d / "eval_medium.json").read_text())
    (d / "eval_r90_medium.json").write_text(json.dumps({**rep, "risk": 90.0}))
    done = K.collect(out, repo / "data")
    assert done[0].files == [*SMALL[:-1], "eval_r90_medium.json", "done.json"]
    got = json.loads((repo / "data" / DONE / "eval_r90_medium.json").read_text())
    assert (got["risk"], got["policy"]) == (90.0, f"data/{DONE}/policy.pt")
