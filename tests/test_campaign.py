"""Tests for mergestudy.experiments.campaign and ``mergelab sweep --preset``.

The paper's campaign is checked as data (its groups, the seed-major order, that its
``results`` runs are the runs of the equivalent hand-typed sweep) and through
``--dry-run`` on a directory of fake runs; a tiny campaign (two runs of 300 steps, five
evaluation episodes at one density) runs end to end locally through the command line and
on a local Ray instance.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

from mergestudy.experiments import campaign as C
from mergestudy.experiments import campaign_plan as CR
from mergestudy.experiments import sweep as S
from mergestudy.experiments.worker import missing_evaluations
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE
from mergestudy.paper.tables import DENSITIES
from mergelab.ui import cli

HAND_RUN = ["sweep", "--algos", "sacd-lag,sacd,sacd-lag-m,ppo,sacd-lag-simple,dueling-dqn", "--seeds", "0-2",
            "--steps", "50000", "--out", "{out}/results", "--jobs", "2", "--no-progress", "--", "--eval-every",
            "2500", "--eval-episodes", "100"]
"""The sweep the campaign's ``results`` runs must be the runs of (so that its finished runs count)."""
SMALL = {"epoch_steps": 100, "agent": {"hidden_sizes": (32, 32), "batch_size": 32, "learning_starts": 100}}
TINY = C.Campaign("tiny", steps=300, densities=("medium",), eval_episodes=5, groups=(
    C.Group("results", ("sacd",), (0,), SMALL),
    C.Group("dial/risk10", ("sacd-lag",), (0,), {**SMALL, "risk": 10.0}, flat=True),
))
TINY_RUNS = ("results/sacd/seed0", "dial/risk10/seed0")


def _finish(d: Path, steps: int = 50_000, evals=(), episodes: int = 400) -> None:
    """Files of a run as a sweep leaves them finished (marker and policy), with evaluations ``evals``."""
    d.mkdir(parents=True, exist_ok=True)
    (d / "policy.pt").write_bytes(b"x")
    (d / S.MARKER).write_text(json.dumps({"env_steps": steps, "steps": steps}))
    (d / "config.json").write_text(json.dumps({"wall_time": 900.0, "eval_wall_time": 100.0}))
    for dens in evals:
        (d / f"eval_{dens}.json").write_text(json.dumps(
            {"seed_base": FINAL_EVAL_SEED_BASE, "episodes": episodes, "per_episode": [{}] * episodes,
             "wall_time_s": 50.0}))


# ---------------------------------------------------------------- the paper's campaign as data
def test_paper_groups_are_the_experiments():
    groups = {g.name: g for g in C.PAPER.groups}
    tm = ("sacd-lag-tm",)
    during = {"eval_every": 2500, "eval_episodes": 100}
    episode = {"lambda_cost_estimate": "episode"}  # the dial and the binding study: episode-cost multiplier
    tight = {"cost": {"tight_merge": 0.1, "merge_headway": 1.0}}  # the dial again, with the tight-merge cost
    expected = {"results": (C.PAPER_METHODS, 5, {}, "medium"),
                "sensitivity/sigma1": (tm, 5, {"env": {"sigma": 1}}, "medium"),
                "sensitivity/sigma10": (tm, 5, {"env": {"sigma": 10}}, "medium"),
                "generalisation/train-low": (tm, 3, {}, "low"), "generalisation/train-high": (tm, 3, {}, "high"),
                **{f"sensitivity/eta{e}": (tm, 3, {"cost_limit": e}, "medium") for e in (0.1, 0.05, 0.01, 0.001)},
                **{f"binding/eta{e}": (tm, 3, {"cost_limit": e, "agent": episode}, "medium")
                   for e in (0.1, 0.05, 0.01, 0.001)},
                **{f"dial/risk{r}": (tm, 3, {"risk": float(r), "agent": episode}, "medium") for r in (10, 50, 90)},
                "dial/conditioned": (tm, 3, {"risk_conditioned": True, "agent": episode}, "medium"),
                **{f"dial-tight/risk{r}": (tm, 3, {"risk": float(r), "agent": episode, "env": tight}, "medium")
                   for r in (10, 50, 90)},
                "dial-tight/conditioned": (tm, 3, {"risk_conditioned": True, "agent": episode, "env": tight},
                                           "medium"),
                "shield/horizon": (tm, 3, {"shield": "horizon"}, "medium"),
                "shield/sacd-lag-m-proposed": (("sacd-lag-m",), 3, {"agent": {"stored_action": "proposed"}},
                                               "medium")}
    assert list(groups) == list(expected)  # results first
    for name, (methods, n_seeds, train, density) in expected.items():
        g = groups[name]
        assert (g.methods, g.seeds, g.train, g.density) == (methods, tuple(range(n_seeds)), {**during, **train},
                                                            density), name
        assert g.flat == (name != "results")
    assert set(C.PAPER_METHODS) == {"dueling-dqn", "sacd", "ppo", "sacd-lag", "sacd-lag-m", "sacd-lag-tm",
                                    "sacd-lag-simple"}
    assert groups["dial/conditioned"].eval_risk == 50.0 and groups["results"].eval_risk is None
    # the dial is evaluated on 1000 episodes per density, the conditioned policy at all three users
    for name, g in groups.items():
        dial = name.startswith(("dial/", "dial-tight/"))
        want = (1000 if dial else None, (10.0, 90.0) if dial and name.endswith("/conditioned") else ())
        assert (g.eval_episodes, g.extra_risks) == want, name
    ev = C.PAPER.evaluation(groups["dial/conditioned"])
    assert (ev["episodes"], ev["risk"], ev["extra_risks"]) == (1000, 50.0, [10.0, 90.0])
    assert C.PAPER.evaluation(groups["results"])["episodes"] == 400
    assert (C.PAPER.steps, C.PAPER.densities, C.PAPER.eval_episodes) == (50_000, ("high", "medium", "low"), 400)
    assert C.PAPER.seed_base == FINAL_EVAL_SEED_BASE  # the seeds `mergelab evaluate` uses by default


def test_paper_runs_are_seed_major_with_results_first(tmp_path):
    specs = [s for _, s in C.PAPER.specs(tmp_path)]
    assert len(specs) == 7 * 5 + 2 * 5 + 2 * 3 + 4 * 3 + 4 * 3 + 4 * 3 + 4 * 3 + 3 + 3
    seeds = [s.seed for s in specs]
    assert seeds == sorted(seeds)  # every run of seed k before any of seed k + 1
    for k in range(5):
        names = [s.name for s in specs if s.seed == k]
        assert names[:7] == [f"results/{m}/seed{k}" for m in C.PAPER_METHODS]
    assert len({s.name for s in specs}) == len(specs) == len({s.out for s in specs})
    by_name = {s.name: s for s in specs}
    assert by_name["sensitivity/sigma1/seed4"].out == str(tmp_path.resolve() / "sensitivity" / "sigma1" / "seed4")
    assert by_name["results/ppo/seed0"].out == str(tmp_path.resolve() / "results" / "ppo" / "seed0")
    tm = by_name["generalisation/train-high/seed2"]
    assert (tm.algo, tm.density, tm.steps) == ("sacd-lag-tm", "high", 50_000)
    assert tm.evaluation == {"densities": ["high", "medium", "low"], "episodes": 400, "seed_base": 100_000,
                             "risk": None}
    # --only and --seeds pick groups and seeds, the order stays seed-major
    picked = [s.name for _, s in C.PAPER.specs(tmp_path, only=["dial", "shield/horizon"], seeds=[2, 0])]
    assert picked == [f"{g}/seed{k}" for k in (0, 2) for g in ("dial/risk10", "dial/risk50", "dial/risk90",
                                                              "dial/conditioned", "shield/horizon")]
    assert [s.name for _, s in C.PAPER.specs(tmp_path, only=["sensitivity/sigma*"], seeds=[0])] == \
        ["sensitivity/sigma1/seed0", "sensitivity/sigma10/seed0"]


def test_results_runs_are_the_hand_typed_sweeps_runs(tmp_path):
    """The results group's runs train exactly what the equivalent `mergelab sweep` trains, so the runs that
    sweep finished are finished for the campaign (and the interrupted ones resume)."""
    args = cli.build_parser().parse_args([a.format(out=tmp_path) for a in HAND_RUN])
    from mergestudy.commands.sweep import method_fields, train_fields

    hand = S.SweepConfig(algos=args.algos, seeds=args.seeds, steps=args.steps, out=args.out, density=args.density,
                         train=train_fields(args.extra, "--"), method_train=method_fields(args.method_extra)).runs()
    ours = {(s.algo, s.seed): s for g, s in C.PAPER.specs(tmp_path) if g.name == "results"}
    assert len(hand) == 18
    for h in hand:
        s = ours[(h.algo, h.seed)]
        assert s.config() == h.config() and s.out == h.out and s.steps == h.steps
    # a run that sweep finished, one it left with a checkpoint, one it has not started
    done, part = Path(hand[0].out), Path(hand[1].out)
    _finish(done, evals=DENSITIES)
    part.mkdir(parents=True)
    (part / "checkpoint.pt").write_bytes(b"x")
    states = {(h.algo, h.seed): S.run_state(h.out, h.steps) for h in hand[:3]}
    assert list(states.values()) == ["finished", "resume", "new"]
    assert [S.spec_state(ours[k]) for k in states] == ["finished", "resume", "new"]


def test_dry_run_reports_finished_runs_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "campaign"
    _finish(out / "results" / "sacd-lag-tm" / "seed0", evals=DENSITIES)
    _finish(out / "results" / "sacd" / "seed1", evals=["medium"])  # trained, two evaluations missing
    _finish(out / "dial" / "risk10" / "seed2", evals=DENSITIES, episodes=100)  # evaluations too short
    (out / "results" / "ppo" / "seed0").mkdir(parents=True)
    (out / "results" / "ppo" / "seed0" / "checkpoint.pt").write_bytes(b"x")
    before = sorted(str(p) for p in out.rglob("*"))
    assert cli.main(["sweep", "--preset", "paper", "--out", str(out), "--dry-run", "--jobs", "2"]) == 0
    text = capsys.readouterr().out
    lines = {ln.split()[1]: ln.split()[2] for ln in text.splitlines() if ln[:6].strip().isdigit()}
    assert len(lines) == 105 and list(lines)[:2] == ["results/dueling-dqn/seed0", "results/sacd/seed0"]
    assert lines["results/sacd-lag-tm/seed0"] == "finished"
    assert lines["results/sacd/seed1"] == "evaluate" and "evaluations to make: high, low" in text
    assert lines["dial/risk10/seed2"] == "evaluate"
    assert lines["results/ppo/seed0"] == "resume" and lines["results/sacd/seed0"] == "new"
    assert "total: 105 runs: 1 finished, 2 evaluate, 1 resume" in text and "core-hours to go" in text
    if C.NEEDS["shield-follows-env-sigma"]() is None:  # the shield takes the environment's sigma
        assert lines["sensitivity/sigma1/seed0"] == "new"
    else:  # the sigma runs wait for the shield to take the environment's sigma
        assert lines["sensitivity/sigma1/seed0"] == "blocked" and "blocked sensitivity/sigma1:" in text
    assert sorted(str(p) for p in out.rglob("*")) == before and not (out / C.CAMPAIGN_STATUS_FILE).exists()


def test_estimate_counts_spent_and_remaining_core_hours(tmp_path):
    _finish(tmp_path / "results" / "sacd" / "seed0", evals=DENSITIES)
    p = C.plan(C.PAPER, tmp_path, only=["results"], seeds=[0])
    est = CR.estimate(p)
    assert est["spent_core_hours"] == pytest.approx((900 + 100 + 3 * 50) / 3600)
    assert est["steps_per_core_s"] == pytest.approx(50_000 / 1000) and est["trained_runs"] == 1
    assert est["eval_measured"] and est["episodes_per_core_s"] == pytest.approx(3 * 400 / 150)
    # six new runs: 50 000 steps at the measured rate and three 400-episode evaluations each
    assert est["todo_core_hours"] == pytest.approx(6 * (1000 + 3 * 50) / 3600)


def test_missing_evaluations_follow_seeds_length_age_and_risk(tmp_path):
    ev = {"densities": ["medium", "high"], "episodes": 400, "seed_base": FINAL_EVAL_SEED_BASE, "risk": None}
    assert missing_evaluations(tmp_path, ev) == ["medium", "high"]  # no policy
    _finish(tmp_path, evals=["medium"])
    assert missing_evaluations(tmp_path, ev) == ["high"]
    assert missing_evaluations(tmp_path, {**ev, "seed_base": 7}) == ["medium", "high"]
    assert missing_evaluations(tmp_path, {**ev, "risk": 50.0}) == ["medium", "high"]  # made at no risk
    os.utime(tmp_path / "policy.pt", (1e10, 1e10))  # a newer policy: the evaluation is stale
    assert missing_evaluations(tmp_path, ev) == ["medium", "high"]


def test_extra_risks_are_their_own_files_and_must_match_their_risk(tmp_path):
    from mergestudy.experiments.worker import evaluation_targets

    ev = {"densities": ["medium"], "episodes": 10, "seed_base": FINAL_EVAL_SEED_BASE, "risk": 50.0,
          "extra_risks": [10.0, 90.0]}
    assert evaluation_targets(ev) == [("medium", "medium", 50.0), ("r10_medium", "medium", 10.0),
                                      ("r90_medium", "medium", 90.0)]
    _finish(tmp_path, evals=[], episodes=10)
    assert missing_evaluations(tmp_path, ev) == ["medium", "r10_medium", "r90_medium"]
    for name, risk in (("medium", 50.0), ("r10_medium", 10.0), ("r90_medium", 50.0)):  # the last: wrong risk
        (tmp_path / f"eval_{name}.json").write_text(json.dumps(
            {"seed_base": FINAL_EVAL_SEED_BASE, "episodes": 10, "per_episode": [{}] * 10, "risk": risk}))
    assert missing_evaluations(tmp_path, ev) == ["r90_medium"]
    assert missing_evaluations(tmp_path, {**ev, "episodes": 20}) == ["medium", "r10_medium", "r90_medium"]


def test_a_group_refuses_extra_risks_without_a_conditioned_policy_and_bad_episode_counts():
    with pytest.raises(ValueError, match="extra_risks are for a risk-conditioned group"):
        C.Group("dial/x", ("sacd-lag-tm",), (0,), {}, flat=True, extra_risks=(10.0,))
    with pytest.raises(ValueError, match="eval_episodes=0"):
        C.Group("dial/x", ("sacd-lag-tm",), (0,), {}, flat=True, eval_episodes=0)


@pytest.mark.parametrize("argv, text", [
    (["--algos", "sacd"], "--algos"),
    (["--steps", "10"], "--steps"),
    (["--density", "high"], "--density"),
    (["--", "--risk", "10"], "train arguments"),
    (["--for", "ppo", "--config n_steps=64"], "--for"),
    (["--only", "results,nope"], "--only 'nope'"),
    (["--only", "results,results"], "repeats"),
    (["--seeds", "7"], "--seeds 7"),
    (["--seeds", "2-1"], "seeds='2-1'"),
    (["--jobs", "0"], "--jobs 0"),
    (["--address", "ray://x:10001"], "--address"),
])
def test_bad_arguments_exit_2_with_one_line(tmp_path, capsys, argv, text):
    out = tmp_path / "c"
    rc = cli.main(["sweep", "--preset", "paper", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert rc == 2 and text in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_bad_directories_and_options_without_a_preset(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    (tmp_path / "sweep").mkdir()
    (tmp_path / "sweep" / S.SWEEP_STATUS_FILE).write_text("{}")
    for argv, text in ((["--preset", "paper", "--out", str(tmp_path / "file")], "is a file"),
                       (["--preset", "paper", "--out", str(tmp_path / "sweep")], "holds a sweep"),
                       (["--out", str(tmp_path / "x"), "--only", "results"], "--only"),
                       (["--out", str(tmp_path / "x"), "--steps", "10"], "--algos is required")):
        rc = cli.main(["sweep", *argv])
        err = capsys.readouterr().err
        assert rc == 2 and text in err and len(err.strip().splitlines()) == 1, (argv, err)
    assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as exc:  # an unknown preset is refused by the parser
        cli.main(["sweep", "--preset", "nope", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2 and "nope" in capsys.readouterr().err
    bad = C.Campaign("bad", steps=10, groups=(C.Group("results", ("sacd",), (0,), {"agent": {"bogus": 1}}),))
    with pytest.raises(ValueError, match=r"run results/sacd/seed0: .*bogus"):
        C.plan(bad, tmp_path / "x")
    with pytest.raises(ValueError, match="flat"):
        C.Group("g", ("sacd", "ppo"), (0,), flat=True)
    with pytest.raises(ValueError, match="set by the campaign"):
        C.Group("g", ("sacd",), (0,), {"seed": 1})


# ---------------------------------------------------------------- tiny campaigns, really run
def _check_tiny(out: Path, records: dict) -> None:
    assert sorted(records) == sorted(TINY_RUNS)
    for name in TINY_RUNS:
        d = out / name
        rep = json.loads((d / "eval_medium.json").read_text())
        assert (d / "policy.pt").exists() and (d / S.MARKER).exists() and not (d / "eval_high.json").exists()
        assert rep["episodes"] == len(rep["per_episode"]) == 5 and rep["seed_base"] == FINAL_EVAL_SEED_BASE
        assert rep["density"] == "medium" and set(rep["metrics"]) >= {"success_rate", "average_cost"}
        assert records[name]["status"] == "finished" and records[name]["evaluated"] == ["medium"]
    cfg = json.loads((out / "dial" / "risk10" / "seed0" / "config.json").read_text())
    assert cfg["method"] == "sacd-lag" and cfg["train"]["risk"] == 10.0 and cfg["train"]["steps"] == 300
    status = json.loads((out / C.CAMPAIGN_STATUS_FILE).read_text())
    assert status["summary"]["finished"] == 2 and status["compute"]["finished_runs"] == 2
    spent = sum(status["runs"][n]["train_core_s"] + status["runs"][n]["eval_core_s"] for n in TINY_RUNS)
    assert spent > 0 and status["compute"]["core_hours"] == pytest.approx(spent / 3600)
    assert all(status["runs"][n]["wall_time_s"] > 0 for n in TINY_RUNS)


def test_tiny_campaign_end_to_end_and_resumed(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(C.CAMPAIGN_PRESETS, "tiny", TINY)
    out = tmp_path / "c"
    argv = ["sweep", "--preset", "tiny", "--out", str(out), "--jobs", "2", "--no-progress"]
    assert cli.main(argv) == 0
    status = json.loads((out / C.CAMPAIGN_STATUS_FILE).read_text())
    _check_tiny(out, status["runs"])
    assert "campaign: 2/2 runs finished (0 already were)" in capsys.readouterr().out
    # an evaluation removed: the same command makes only it again, training is skipped
    (out / "results" / "sacd" / "seed0" / "eval_medium.json").unlink()
    stamp = (out / "dial" / "risk10" / "seed0" / "eval_medium.json").stat().st_mtime_ns
    assert cli.main(argv) == 0
    runs = json.loads((out / C.CAMPAIGN_STATUS_FILE).read_text())["runs"]
    assert runs["results/sacd/seed0"]["action"] == "evaluated" and runs["results/sacd/seed0"]["evaluated"] == ["medium"]
    assert runs["dial/risk10/seed0"]["action"] == "skipped"
    assert (out / "dial" / "risk10" / "seed0" / "eval_medium.json").stat().st_mtime_ns == stamp
    assert (out / "results" / "sacd" / "seed0" / "eval_medium.json").exists()
    assert cli.main([*argv, "--dry-run"]) == 0
    assert "total: 2 runs: 2 finished" in capsys.readouterr().out


def test_tiny_campaign_on_ray(tmp_path, local_ray):
    p = C.plan(TINY, tmp_path, backend="ray")
    result = CR.run_campaign(p, backend="ray", progress=False)
    listening = {n["NodeManagerAddress"] for n in local_ray.nodes()}
    assert listening == {"127.0.0.1"} and result.failed == []
    _check_tiny(tmp_path, result.records)
    status = json.loads((tmp_path / C.CAMPAIGN_STATUS_FILE).read_text())
    assert status["backend"] == "ray" and status["runs"]["results/sacd/seed0"]["command"][0] == sys.executable


def test_help_lists_the_campaign(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["sweep", "--help"])
    text = capsys.readouterr().out
    assert exc.value.code == 0 and "--preset paper: 105 runs of 50000 env steps" in text
    for g in C.PAPER.groups:
        assert (f"{g.name}/seed<k>" if g.flat else f"{g.name}/<method>/seed<k>") in text


def test_evaluate_run_writes_each_extra_risk_at_its_risk(tmp_path):
    import shutil

    from mergestudy.experiments.worker import evaluate_run

    shutil.copy(Path(__file__).parents[1] / "data/risk/risk-conditioned/policy.pt", tmp_path / "policy.pt")
    ev = {"densities": ["medium"], "episodes": 2, "seed_base": FINAL_EVAL_SEED_BASE, "risk": 50.0,
          "extra_risks": [90.0]}
    assert evaluate_run(tmp_path, ev) == ["medium", "r90_medium"]
    reps = {n: json.loads((tmp_path / f"eval_{n}.json").read_text()) for n in ("medium", "r90_medium")}
    assert {n: (r["risk"], r["episodes"], r["density"]) for n, r in reps.items()} == \
        {"medium": (50.0, 2, "medium"), "r90_medium": (90.0, 2, "medium")}
    assert evaluate_run(tmp_path, ev) == []  # nothing left to make


def test_a_conditioned_group_is_evaluated_at_every_risk_end_to_end(tmp_path, monkeypatch, capsys):
    tiny = C.Campaign("tinydial", steps=300, densities=("medium",), eval_episodes=3, groups=(
        C.Group("dial/conditioned", ("sacd-lag",), (0,), {**SMALL, "risk_conditioned": True}, flat=True,
                eval_risk=50.0, extra_risks=(10.0, 90.0)),))
    monkeypatch.setitem(C.CAMPAIGN_PRESETS, "tinydial", tiny)
    out = tmp_path / "c"
    argv = ["sweep", "--preset", "tinydial", "--out", str(out), "--jobs", "1", "--no-progress"]
    assert cli.main(argv) == 0
    run = out / "dial" / "conditioned" / "seed0"
    risks = {n: json.loads((run / f"eval_{n}.json").read_text())["risk"] for n in ("medium", "r10_medium", "r90_medium")}
    assert risks == {"medium": 50.0, "r10_medium": 10.0, "r90_medium": 90.0}
    assert json.loads((out / C.CAMPAIGN_STATUS_FILE).read_text())["runs"]["dial/conditioned/seed0"]["status"] == "finished"
    (run / "eval_r90_medium.json").unlink()  # one report lost: only it is made again
    stamp = (run / "eval_r10_medium.json").stat().st_mtime_ns
    assert cli.main(argv) == 0
    rec = json.loads((out / C.CAMPAIGN_STATUS_FILE).read_text())["runs"]["dial/conditioned/seed0"]
    assert rec["status"] == "finished" and rec["evaluated"] == ["r90_medium"]
    assert (run / "eval_r90_medium.json").exists() and (run / "eval_r10_medium.json").stat().st_mtime_ns == stamp
