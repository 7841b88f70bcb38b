"""Tests for mergestudy.claims.paper_claims: each verdict (holds, fails, undecided, no data) on constructed sweep
directories, the collisions-during-training claims from small logs, and `mergelab table --claims`."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from mergestudy.claims import paper_claims as K
from mergestudy.tables import results_table as R
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE as SEED_BASE

DENSITIES = ("high", "medium", "low")


def _report(k_success: int, n: int = 400, cost: float = 0.0, k_crash: int = 0, ttm: float = 5.5) -> dict:
    """An evaluation report as mergelab evaluate writes it: ``k_success`` successes and ``k_crash``
    collisions in ``n`` episodes (the collisions among the failures), per-episode cost ``cost``."""
    rows = [{"seed": SEED_BASE + i, "return": 1.0, "cost": cost + 0.001 * (i % 3), "success": i < k_success,
             "crashed": n - k_crash <= i, "merged": i < k_success, "time": 11.0 + 0.5 * (i % 3),
             "time_to_merge": ttm + 0.5 * (i % 2), "steps": 20, "interventions": 0} for i in range(n)]
    succ = [r for r in rows if r["success"]]
    return {"episodes": n, "seed_base": SEED_BASE, "per_episode": rows, "metrics": {
        "success_rate": 100.0 * k_success / n, "collision_rate": k_crash / n,
        "average_cost": float(np.mean([r["cost"] for r in rows])),
        "average_time": float(np.mean([r["time"] for r in succ])) if succ else None,
        "average_time_to_merge": float(np.mean([r["time_to_merge"] for r in succ])) if succ else None}}


def _write(root, part: str, specs: dict) -> None:
    """``{(method, seed): report}`` as ``root/part/<method>/seed<k>/`` with that report at every density."""
    for (method, k), rep in specs.items():
        d = root / part / method / f"seed{k}"
        d.mkdir(parents=True)
        (d / "policy.pt").write_bytes(b"weights")
        (d / "config.json").write_text(json.dumps({"method": method}))
        for dens in DENSITIES:
            (d / f"eval_{dens}.json").write_text(json.dumps(rep))


def _log(run_dir, rows: list[tuple[int, int]], total: bool = True) -> None:
    """A training log of (env_steps, collisions since step 0) rows, as crashes_total or as crash / episodes."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if total:
        lines = ["env_steps,episodes,crash,crashes_total"] + [f"{s},{10 * (i + 1)},0.5,{c}" for i, (s, c) in
                                                                enumerate(rows)]
    else:  # 10 episodes per row, crash = the fraction of them that collided
        prev, lines = 0, ["env_steps,episodes,crash"]
        for i, (s, c) in enumerate(rows):
            lines.append(f"{s},{10 * (i + 1)},{(c - prev) / 10}")
            prev = c
    (run_dir / "log.csv").write_text("\n".join(lines) + "\n")


def _by_id(claims: list[K.Claim]) -> dict[str, K.Claim]:
    ids = [c.id for c in claims]
    assert len(ids) == len(set(ids)), "claim ids repeat"
    return {c.id: c for c in claims}


@pytest.fixture
def campaign(tmp_path):
    """Three seeds each. SACD-λ-TM merges 389-391 of 400; PPO far worse (holds), SACD better, its interval
    separated (fails), Dueling DQN close with a wider spread (undecided), SACD-λ-M and the horizon shield absent
    (no data)."""
    _write(tmp_path, "results", {
        **{("sacd-lag-tm", k): _report(389 + k, cost=0.02) for k in range(3)},
        **{("ppo", k): _report(360 + k, cost=0.3, k_crash=30) for k in range(3)},
        **{("sacd", k): _report((400, 400, 399)[k], cost=0.02) for k in range(3)},
        **{("dueling-dqn", k): _report(384 + 4 * k, cost=0.02) for k in range(3)},
    })
    return tmp_path


def _checked(root):
    table, skipped = K.cached_table(root / "results")
    assert skipped == []
    return _by_id(K.check_claims(table, root / "results"))


def test_each_verdict_on_constructed_runs(campaign):
    c = _checked(campaign)
    assert c["IV-success-ppo-medium"].verdict == "holds"
    assert c["IV-collision-ppo-high"].verdict == "holds" and c["IV-cost-ppo-low"].verdict == "holds"
    ppo = c["IV-success-ppo-medium"]
    assert "one-sided p < 0.0001 (Welch's t over seeds), and the intervals separate" in ppo.why
    assert ppo.p < 1e-4 and ppo.family and ppo.holm_verdict == "holds"
    assert c["IV-success-sacd-medium"].verdict == "fails"
    assert "other direction" in c["IV-success-sacd-medium"].why and c["IV-success-sacd-medium"].holm_verdict == "fails"
    und = c["IV-success-dueling-dqn-medium"]
    assert und.verdict == "undecided" and "3 seeds × 400 episodes against 3 seeds × 400 episodes" in und.why
    assert "97.5 [" in und.numbers and "97.0 [" in und.numbers  # means with intervals, from the files
    from scipy import stats

    tm, dqn = [100 * (389 + k) / 400 for k in range(3)], [100 * (384 + 4 * k) / 400 for k in range(3)]
    assert und.p == pytest.approx(stats.ttest_ind(tm, dqn, equal_var=False, alternative="greater").pvalue)
    assert f"one-sided p = {und.p:.2g}" in und.why
    assert c["IV-cost-dueling-dqn-medium"].verdict == "undecided"  # the same costs
    nod = c["VI-nstep-success-sacd-lag-m-high"]
    assert nod.verdict == "no data" and "results/sacd-lag-m/seed<k>/" in nod.why and nod.numbers == "—"
    assert c["V-success-lattice-low"].verdict == "no data" and "results/lattice/" in c["V-success-lattice-low"].why
    assert c["horizon-row-success"].verdict == "no data" and "shield/horizon/seed<k>/" in c["horizon-row-success"].why
    assert c["eta-cost-eta0.1-medium"].verdict == "no data" and c["dial-merge-risk90-medium"].verdict == "no data"
    assert {x.verdict for x in c.values()} == set(K.VERDICTS)


def test_the_papers_row_inside_or_outside_our_interval(tmp_path):
    _write(tmp_path, "results", {("sacd-lag-tm", k): _report(398, cost=0.02) for k in range(3)})
    c = _checked(tmp_path)
    assert c["row-success"].verdict == "holds"  # 99.5 % of 1200 episodes, the paper's 99.5 %
    assert c["row-cost"].verdict == "holds" and "paper 0.02" in c["row-cost"].numbers
    assert c["row-collision"].verdict == "fails"  # no collision in 1200 episodes: [0, 0.0032] excludes 0.005
    assert c["row-time"].verdict == "fails"  # 11.5 s on average, the paper's 11.46


def test_a_goal_needs_the_whole_interval(tmp_path):
    _write(tmp_path, "results", {("sacd-lag-tm", 0): _report(398)})
    _write(tmp_path, "shield", {("horizon", 0): _report(398)})  # 0 collisions in 400: up to 0.0095
    c = _checked(tmp_path)
    assert c["horizon-row-collision"].verdict == "undecided" and "straddles" in c["horizon-row-collision"].why
    assert c["horizon-row-success"].verdict == "undecided"
    _write(tmp_path, "shield", {("horizon", k): _report(1200 - 2, n=1200) for k in (1, 2)})
    c = _checked(tmp_path)
    assert c["horizon-row-collision"].verdict == "holds"  # 0 in 2800 episodes: up to 0.0014
    assert c["horizon-row-success"].verdict == "holds"
    _write(tmp_path, "shield", {("horizon", k): _report(300, k_crash=100) for k in (3, 4)})
    c = _checked(tmp_path)  # two seeds in five fail often: the interval over seeds straddles both goals
    assert c["horizon-row-collision"].verdict == "undecided" and c["horizon-row-success"].verdict == "undecided"
    import shutil

    shutil.rmtree(tmp_path / "shield" / "horizon")
    _write(tmp_path, "shield", {("horizon", k): _report(300 + k, k_crash=100) for k in range(3)})
    c = _checked(tmp_path)
    assert c["horizon-row-collision"].verdict == "fails" and c["horizon-row-success"].verdict == "fails"
    assert not c["horizon-row-success"].family and c["horizon-row-success"].holm_verdict is None  # mergelab's goal


def test_a_stale_evaluation_is_left_out(tmp_path):
    _write(tmp_path, "results", {("sacd-lag-tm", 0): _report(398), ("ppo", 0): _report(300)})
    old = (tmp_path / "results" / "ppo" / "seed0" / "policy.pt").stat().st_mtime - 100
    for d in DENSITIES:
        os.utime(tmp_path / "results" / "ppo" / "seed0" / f"eval_{d}.json", (old, old))
    table, skipped = K.cached_table(tmp_path / "results")
    assert [r.method for r in skipped] == ["ppo"] and [r["method"] for r in table["methods"]] == ["sacd-lag-tm"]
    assert _by_id(K.check_claims(table, tmp_path / "results"))["IV-success-ppo-high"].verdict == "no data"


def test_collisions_during_training(tmp_path):
    (tmp_path / "results").mkdir()
    for k, n in enumerate((100, 110, 120)):  # SACD-λ, no shield; seed 0 trained longer (cut at the budget)
        _log(tmp_path / "results" / "sacd-lag" / f"seed{k}", [(25000, n // 2), (50000, n)] + ([(75000, 999)] if k == 0
                                                                                             else []))
    for k, n in enumerate((150, 160, 170)):  # the paper's shield: more collisions, counted from crash x episodes
        _log(tmp_path / "results" / "sacd-lag-tm" / f"seed{k}", [(25000, n // 2), (50000, n)], total=False)
    assert K.training_collisions(sorted((tmp_path / "results" / "sacd-lag-tm").iterdir())) == \
        {"seed0": 150.0, "seed1": 160.0, "seed2": 170.0}
    table = R.results_table([], {})
    c = _by_id(K.check_claims(table, tmp_path / "results"))
    assert c["train-mpc"].verdict == "fails" and c["train-mpc-ratio"].verdict == "fails"
    assert c["train-mpc"].where == "training, first 50 000 env steps"
    assert "SACD-λ (no shield) 110.0 [" in c["train-mpc"].numbers and "100, 110, 120" in c["train-mpc"].numbers
    assert c["train-horizon"].verdict == "no data" and "shield/horizon/seed<k>/log.csv" in c["train-horizon"].why

    for k, n in enumerate((5, 6, 7)):
        _log(tmp_path / "shield" / "horizon" / f"seed{k}", [(25000, 2), (50000, n)])
    c = _by_id(K.check_claims(table, tmp_path / "results"))
    assert c["train-horizon"].verdict == "holds" and c["train-horizon-ratio"].verdict == "holds"
    assert c["train-horizon-ratio"].numbers.startswith("ratio 0.05 [")

    for k, n in enumerate((20, 30, 40)):  # fewer than without a shield, but not 5 times fewer
        _log(tmp_path / "shield" / "horizon" / f"seed{k}", [(50000, n)])
    c = _by_id(K.check_claims(table, tmp_path / "results"))
    assert c["train-horizon"].verdict == "holds" and c["train-horizon-ratio"].verdict == "undecided"

    for k in (1, 2):
        (tmp_path / "shield" / "horizon" / f"seed{k}" / "log.csv").unlink()
    c = _by_id(K.check_claims(table, tmp_path / "results"))
    assert c["train-horizon"].verdict == "undecided" and "1 against 3 seeds" in c["train-horizon"].why


def test_markdown_and_json(campaign):
    claims = K.check_claims(K.cached_table(campaign / "results")[0], campaign / "results")
    md = K.claims_markdown(claims)
    counts = K.claims_json(claims)["counts"]
    assert sum(counts.values()) == len(claims) and all(counts[v] > 0 for v in K.VERDICTS)
    assert f"{len(claims)} checks, read per check: {counts['holds']} holds, {counts['fails']} fails" in md
    fam = K.family_summary(claims)
    assert fam["checks"] == sum(c.family for c in claims) and fam["tested"] == sum(c.family and c.p is not None
                                                                                   for c in claims)
    assert f"{fam['holds']} hold per check and {fam['holds_holm']} after Holm's correction over those" in md
    assert K.claims_json(claims)["family"] == fam and sum(K.claims_json(claims)["counts_holm"].values()) == fam["checks"]
    assert "| p (one-sided) | Holm p | after Holm |" in md
    assert md.count("| **") == len(claims) and "**§VIII-A, Table IV; §IX**" in md
    short = K.claims_markdown(claims, detail=False, confidence=0.9)
    assert "- success % of SACD-λ-TM > PPO: high **holds**; medium **holds**; low **holds**" in short
    assert "the 90 % Student t interval over seeds" in short and "| check |" not in short
    for text in (md, short):
        assert "SPEC" not in text and "issue" not in text.lower()


def test_holm_reads_the_family_of_the_papers_claims_together():
    head = dict(source="s", words="w", compare="c", where="medium density", numbers="n", why="y")
    claims = [K.Claim(id="a", verdict="holds", p=0.01, family=True, **head),
              K.Claim(id="b", verdict="holds", p=0.04, family=True, **head),
              K.Claim(id="c", verdict="undecided", p=0.03, family=True, **head),
              K.Claim(id="d", verdict="holds", p=0.005, family=True, **head),
              K.Claim(id="e", verdict="fails", p=0.9, family=True, **head),
              K.Claim(id="ours", verdict="holds", p=0.001, family=False, **head),  # a reference of our own
              K.Claim(id="nodata", verdict="no data", family=True, **head)]
    out = {c.id: c for c in K.with_holm(claims)}
    # Holm over the five family p-values: 0.005, 0.01, 0.03, 0.04, 0.9 -> 0.025, 0.04, 0.09, 0.09, 0.9
    assert [out[k].holm_p for k in "abcde"] == pytest.approx([0.04, 0.09, 0.09, 0.025, 0.9])
    assert [out[k].holm_verdict for k in "abcde"] == ["holds", "undecided", "undecided", "holds", "fails"]
    assert out["ours"].holm_p is None and out["ours"].holm_verdict is None  # outside the family
    assert out["nodata"].holm_verdict == "no data" and out["nodata"].holm_p is None
    fam = K.family_summary(list(out.values()))
    assert fam == {"checks": 6, "tested": 5, "holds": 3, "holds_holm": 2, "fails": 1, "claims": 1,
                   "claims_any_holm": 1, "claims_all_holm": 0}
    short = K.claims_markdown(list(out.values()), detail=False)
    assert "medium **holds** (Holm: undecided)" in short and "3 hold per check and 2 after Holm's correction" in short


def test_the_command_writes_claims(campaign, capsys):
    from mergelab.ui import cli

    out = campaign / "results"
    assert cli.main(["table", str(out), "--claims", str(campaign / "nowhere"), "--jobs", "1"]) == 2
    assert "--claims" in capsys.readouterr().err and not (out / "table.json").exists()
    assert not (out / "claims.md").exists()
    assert cli.main(["table", str(out), "--jobs", "1"]) == 0
    assert not (out / "claims.md").exists()
    capsys.readouterr()
    assert cli.main(["table", str(out), "--jobs", "1", "--claims"]) == 0
    printed = capsys.readouterr().out
    md = (out / "claims.md").read_text()
    assert "### The paper's claims, checked" in printed and "| **holds** |" not in printed  # the short list
    assert "| success % of SACD-λ-TM > PPO | high density | **holds** |" in md
    short, rest = md.split("#### Every check, with its numbers")  # the list first, then every check's numbers
    assert short.strip() in printed and "| check |" in rest and md.count("### The paper's claims, checked") == 1
    saved = json.loads((out / "claims.json").read_text())
    assert saved["counts"]["fails"] >= 1 and {c["id"] for c in saved["claims"]} >= {"IV-success-ppo-high", "row-time"}


def test_claims_match_an_evaluation_to_its_policy_by_metadata_not_file_times(tmp_path):
    """A fresh clone gives every file the time of the checkout, so a committed policy may look newer than its
    report; the claims keep the report whose training metadata matches, and drop one of another training."""
    import shutil

    src = Path(__file__).parents[1] / "data" / "results" / "sacd-lag-tm" / "seed1"
    run_dir = tmp_path / "shield" / "horizon" / "seed0"
    run_dir.mkdir(parents=True)
    for name in ["policy.pt"] + [f"eval_{d}.json" for d in DENSITIES]:
        shutil.copy(src / name, run_dir / name)
    os.utime(run_dir / "policy.pt", (2e9, 2e9))  # the policy looks newer than every report
    runs = R.discover_runs(tmp_path / "shield")
    assert len(K.fresh_reports(runs)) == len(DENSITIES)
    rep = json.loads((run_dir / "eval_medium.json").read_text())
    rep["policy_meta"]["date"] = "2020-01-01T00:00:00+00:00"  # the report of another training
    (run_dir / "eval_medium.json").write_text(json.dumps(rep))
    os.utime(run_dir / "eval_medium.json", (3e9, 3e9))
    assert sorted(k[2] for k in K.fresh_reports(runs)) == sorted(d for d in DENSITIES if d != "medium")


# ---------------------------------------------------------------- the sigma and generalisation studies
def _train_log(run_dir, ret: float, cost: float, success: list[float], steps: int = 50000) -> None:
    """A trained run: a training log (return and cost flat at ``ret`` / ``cost``) and an eval log of
    ``success`` (%)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "policy.pt").write_bytes(b"weights")
    rows = [f"{s},{s // 100},{ret},{cost}" for s in range(1000, steps + 1, 1000)]
    (run_dir / "log.csv").write_text("env_steps,episodes,return,cost\n" + "\n".join(rows) + "\n")
    pts = np.linspace(2500, steps, len(success))
    (run_dir / "eval_log.csv").write_text("env_steps,success_rate\n" + "\n".join(
        f"{int(s)},{v}" for s, v in zip(pts, success)) + "\n")


def test_sigma_claims_from_the_training_logs(tmp_path):
    from mergestudy.claims.study_claims import check_study_claims

    base = {"sigma5": tmp_path / "results" / "sacd-lag-tm", "sigma1": tmp_path / "sensitivity" / "sigma1",
            "sigma10": tmp_path / "sensitivity" / "sigma10"}
    for k in range(3):  # sigma 5 best and steady; sigma 1 slow; sigma 10 fast and spread
        _train_log(base["sigma5"] / f"seed{k}", 16.0 + 0.01 * k, 0.010 + 0.001 * k, [80, 90, 95])
        _train_log(base["sigma1"] / f"seed{k}", 15.0 + 0.01 * k, 0.050 + 0.001 * k, [40, 50, 60])
        _train_log(base["sigma10"] / f"seed{k}", (12.0, 13.0, 11.0)[k], 0.011 + 0.001 * k, [95, 97, 99 - k])
    c = _by_id(check_study_claims({"methods": []}, tmp_path))
    assert c["sigma-faster-sigma1"].verdict == "holds" and c["sigma-faster-sigma10"].verdict == "holds"
    assert c["sigma-best-return-sigma1"].verdict == "holds" and c["sigma-best-return-sigma10"].verdict == "holds"
    assert c["sigma-best-cost-sigma1"].verdict == "holds"
    assert c["sigma-best-cost-sigma10"].verdict == "undecided"  # 0.011 against 0.010 on 3 seeds each
    assert c["sigma-spread-sigma10"].verdict == "holds" and "ratio 10000.00" in c["sigma-spread-sigma10"].numbers
    assert "16.01 [" in c["sigma-best-return-sigma1"].numbers and "3 seeds" in c["sigma-best-return-sigma1"].numbers
    assert c["sigma-eval-cost-sigma1-medium"].verdict == "no data"  # nothing evaluated
    # sigma 1 learns faster than the main runs: the claim now fails; a longer run is cut at the common budget
    _train_log(base["sigma1"] / "seed0", 15.0, 0.05, [99, 99, 99], steps=60000)
    for k in (1, 2):
        _train_log(base["sigma1"] / f"seed{k}", 15.0, 0.05, [99, 100, 99])
    c = _by_id(check_study_claims({"methods": []}, tmp_path))
    assert c["sigma-faster-sigma1"].verdict == "fails" and "first 50 000 env steps" in c["sigma-faster-sigma1"].where
    # without the sigma 10 runs: no data, never a verdict
    import shutil

    shutil.rmtree(base["sigma10"])
    c = _by_id(check_study_claims({"methods": []}, tmp_path))
    assert c["sigma-spread-sigma10"].verdict == "no data" and c["sigma-faster-sigma10"].verdict == "no data"


def test_variance_ratio_interval():
    from scipy import stats

    from mergelab.core.intervals import variance_ratio_interval

    a, b = [1.0, 3.0, 2.0, 5.0], [1.0, 1.5, 2.0, 1.2, 1.1]
    r, lo, hi = variance_ratio_interval(a, b)
    assert r == pytest.approx(np.var(a, ddof=1) / np.var(b, ddof=1))
    assert lo == pytest.approx(r / stats.f.ppf(0.975, 3, 4)) and hi == pytest.approx(r / stats.f.ppf(0.025, 3, 4))
    assert lo < r < hi
    with pytest.raises(ValueError, match="at least 2"):
        variance_ratio_interval([1.0], b)
    with pytest.raises(ValueError, match="no spread"):
        variance_ratio_interval(a, [2.0, 2.0])


def _write_by_density(root, part: str, method: str, seeds, successes: dict) -> None:
    """``root/part/method/seed<k>/`` with a report of ``successes[density]`` successes out of 400 per density (a
    number for every seed, or a list with one per seed)."""
    for i, k in enumerate(seeds):
        d = root / part / method / f"seed{k}"
        d.mkdir(parents=True)
        (d / "policy.pt").write_bytes(b"weights")
        (d / "config.json").write_text(json.dumps({"method": method}))
        for dens, n in successes.items():
            (d / f"eval_{dens}.json").write_text(json.dumps(_report(n[i] if isinstance(n, list) else n)))


def test_generalisation_claims(tmp_path):
    from mergestudy.claims.study_claims import check_study_claims

    _write_by_density(tmp_path, "results", "sacd-lag-tm", range(3), {"low": 396, "medium": 396, "high": 396})
    _write_by_density(tmp_path, "generalisation", "train-low", range(3),
                      {"low": [398, 397, 399], "medium": [393, 398, 389], "high": [360, 362, 358]})
    table, _ = K.cached_table(tmp_path / "results")
    c = _by_id(check_study_claims(table, tmp_path))
    assert c["gen-low-high"].verdict == "holds" and c["gen-low-medium"].verdict == "undecided"
    from scipy import stats

    low, medium = [100 * v / 400 for v in (398, 397, 399)], [100 * v / 400 for v in (393, 398, 389)]
    assert c["gen-low-medium"].test == "paired t over seeds"  # the same policies at two densities
    assert c["gen-low-medium"].p == pytest.approx(stats.ttest_rel(low, medium, alternative="greater").pvalue)
    assert c["gen-low-paper"].verdict == "holds" and "paper 99.5" in c["gen-low-paper"].numbers  # 99.5 % over seeds
    assert c["gen-medium-success-train-low-high"].verdict == "holds"  # 99.0 % against 90.0 %
    assert c["gen-medium-success-train-low-low"].verdict == "undecided"
    assert c["gen-medium-success-train-high-medium"].verdict == "no data"
    assert "generalisation/train-high/seed<k>/" in c["gen-medium-success-train-high-medium"].why
    _write_by_density(tmp_path, "generalisation", "train-high", range(3), {"low": 400, "medium": 400, "high": 400})
    c = _by_id(check_study_claims(table, tmp_path))
    assert c["gen-medium-success-train-high-medium"].verdict == "fails"  # trained at high merges every time
    low_dir = tmp_path / "generalisation" / "train-low"
    for k in range(3):  # 90 % at low: the paper's 99.5 % lies outside
        (low_dir / f"seed{k}" / "eval_low.json").write_text(json.dumps(_report(360)))
    c = _by_id(check_study_claims(table, tmp_path))
    assert c["gen-low-paper"].verdict == "fails" and c["gen-low-high"].verdict == "undecided"


def test_the_studies_join_the_claims(campaign):
    c = _checked(campaign)
    assert {"sigma-faster-sigma10", "sigma-eval-cost-sigma1-medium", "gen-low-paper",
            "gen-medium-success-train-high-high"} <= set(c)
    assert c["gen-low-paper"].verdict == "no data" and c["sigma-spread-sigma10"].verdict == "no data"


# ---------------------------------------------------------------- the studies' tables and how evaluations fail
def test_failure_kinds_and_their_breakdown():
    from mergestudy.studies.sigma_and_generalisation import failure_breakdown, failure_kind, failure_text

    def row(success=False, crashed=False, time=12.0, cost=0.0, interventions=0):
        return {"success": success, "crashed": crashed, "time": time, "cost": cost, "interventions": interventions}

    assert failure_kind(row(success=True), 30.0) is None
    assert failure_kind(row(crashed=True, time=30.0), 30.0) == "crash"  # a collision first
    assert failure_kind(row(time=30.0, cost=0.7), 30.0) == "timeout"  # the whole episode, no goal
    assert failure_kind(row(cost=0.5), 30.0) == "cost" and failure_kind(row(cost=0.2), 30.0) == "other"
    rows = {0: [row(time=30.0, interventions=40), row(time=30.0, interventions=44), row(success=True, interventions=4)],
            2: [row(cost=0.5, interventions=2), row(crashed=True, interventions=1), row(success=True, interventions=2)]}
    b = failure_breakdown(rows, 30.0)
    assert (b["episodes"], b["failures"], b["success_replacements"]) == (6, 4, 3.0)
    assert b["kinds"]["timeout"] == {"count": 2, "by_seed": {0: 2}, "replacements": 42.0}
    assert b["kinds"]["cost"]["by_seed"] == {2: 1} and b["kinds"]["other"]["replacements"] is None
    assert failure_text(b) == ("4 of 6 episodes fail: 2 timeouts (seed 0: 2; 42.0 replacements per episode); 1 cost "
                               "failure (seed 2: 1; 2.0 replacements per episode); 1 crash (seed 2: 1; 1.0 replacements "
                               "per episode); a successful episode has 3.0 replacements")


def test_the_generalisation_table_is_the_claims_cells(tmp_path):
    from mergestudy.studies.sigma_and_generalisation import generalisation_grid_table, write_study_tables

    _write_by_density(tmp_path, "results", "sacd-lag-tm", range(3), {"low": 396, "medium": 396, "high": 396})
    _write_by_density(tmp_path, "generalisation", "train-low", range(3),
                      {"low": [398, 397, 399], "medium": [393, 398, 389], "high": [360, 362, 358]})
    table, _ = K.cached_table(tmp_path / "results")
    grid = generalisation_grid_table(table, tmp_path)
    low = next(r for r in grid["rows"] if r["train"] == "low")
    assert low["seeds"] == [0, 1, 2] and low["per_seed"][2]["high"] == pytest.approx(89.5)
    cell = low["cells"]["high"]
    assert cell["mean"] == pytest.approx(90.0) and cell["per_seed"] == pytest.approx([90.0, 90.5, 89.5])
    from mergestudy.stats import seed_interval

    assert (cell["lo"], cell["hi"]) == pytest.approx(seed_interval([90.0, 90.5, 89.5], bounds=(0, 100)))
    assert low["failures"]["high"]["failures"] == 120  # 40 + 38 + 42 failed episodes, none a collision here
    paths = write_study_tables(table, tmp_path)
    assert set(paths) == {"generalisation_md", "generalisation_json"}  # no sensitivity/ runs: no σ table
    md = paths["generalisation_md"].read_text()
    assert "| low | 3 | 99.5 [" in md and "seed 2 99.75 / 97.25 / 89.50" in md
