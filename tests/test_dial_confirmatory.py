"""The preregistered risk-dial analysis (mergestudy.studies.dial_confirmatory, `mergelab confirm`), on
synthetic runs whose answer is known: per-run means computed here by hand, the tests by scipy."""

from __future__ import annotations

import json
import numpy as np
import pytest
from scipy import stats

from mergelab.ui import cli
from mergestudy.studies import dial_confirmatory as DC

TIGHT = {"tight_merge": 0.1, "merge_headway": 1.0}


def _rows(rng, n, ttm, cost, fail=0.05, headway=(0.6, 1.6)):
    rows = []
    for i in range(n):
        ok = rng.random() > fail
        rows.append({"seed": 105000 + i, "cost": float(cost * rng.random()) if ok else 0.3, "success": ok,
                     "crashed": not ok, "time_to_merge": float(ttm + 0.2 * rng.standard_normal()) if ok else None,
                     "merge_headway": float(rng.uniform(*headway)) if ok else None})
    return rows


def _write(root, risk, seed, rows, cost=TIGHT):
    d = root / f"risk{risk}" / f"seed{seed}"
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"train": {"env": {"cost": cost, "reward": {"waiting": -0.25}}}}))
    (d / "eval_medium.json").write_text(json.dumps({"per_episode": rows}))


def _by_hand(rows):
    """A run's time to merge and cost as trained, computed without the library."""
    cost = [r["cost"] + (0.1 * max(0.0, 1.0 - r["merge_headway"] / 1.0) if r["merge_headway"] is not None else 0)
            for r in rows]
    ok = [r["success"] and c < 0.5 for r, c in zip(rows, cost)]
    return float(np.mean([r["time_to_merge"] for r, k in zip(rows, ok) if k])), float(np.mean(cost))


def _campaign(tmp_path, shift_time, shift_cost, seeds=(5, 6, 7, 8, 9), n=200, skip=()):
    rng = np.random.default_rng(0)
    truth = {10: {}, 90: {}}
    for s in seeds:
        base = 6.0 + 0.1 * rng.standard_normal()   # the seed's own level, shared by its two runs
        for risk in (10, 90):
            if (risk, s) in skip:
                continue
            up = risk == 90
            rows = _rows(rng, n, base + (shift_time if up else 0.0), 0.02 + (shift_cost if up else 0.0))
            _write(tmp_path, risk, s, rows)
            truth[risk][s] = _by_hand(rows)
    return truth


def test_a_clear_dial_is_confirmed_and_the_numbers_are_scipys(tmp_path):
    truth = _campaign(tmp_path, shift_time=-0.3, shift_cost=0.04)
    result = DC.analyse(tmp_path)
    assert result["seeds"] == [5, 6, 7, 8, 9] and result["seeds_missing_a_level"] == []
    h1, h2 = result["tests"]
    t10, t90 = ([truth[r][s][0] for s in range(5, 10)] for r in (10, 90))
    c10, c90 = ([truth[r][s][1] for s in range(5, 10)] for r in (10, 90))
    assert h1["differences"] == pytest.approx(np.subtract(t90, t10).tolist())
    assert h1["p"] == pytest.approx(stats.ttest_rel(t90, t10, alternative="less").pvalue)
    assert h2["p"] == pytest.approx(stats.ttest_rel(c90, c10, alternative="greater").pvalue)
    lo, hi = stats.t.interval(0.95, 4, loc=np.mean(np.subtract(c90, c10)), scale=stats.sem(np.subtract(c90, c10)))
    assert h2["interval"] == pytest.approx([lo, hi])
    # Holm over two: the smaller p doubled, the larger kept (or raised to the smaller's adjusted value)
    small, large = sorted([h1, h2], key=lambda t: t["p"])
    assert small["p_holm"] == pytest.approx(min(1, 2 * small["p"]))
    assert large["p_holm"] == pytest.approx(max(large["p"], small["p_holm"]))
    assert h1["confirmed"] and h2["confirmed"]


def test_no_dial_is_not_confirmed(tmp_path):
    _campaign(tmp_path, shift_time=0.0, shift_cost=0.0)
    result = DC.analyse(tmp_path)
    assert not any(t["confirmed"] for t in result["tests"])
    assert all(t["reading"].startswith("not confirmed") for t in result["tests"])


def test_the_wrong_direction_is_not_confirmed(tmp_path):
    """A one-sided test: a dial that makes the aggressive user slower is not evidence for H1."""
    _campaign(tmp_path, shift_time=+0.3, shift_cost=0.04)
    h1, h2 = DC.analyse(tmp_path)["tests"]
    assert not h1["confirmed"] and h1["p"] > 0.5 and h2["confirmed"]


def test_a_seed_missing_a_level_is_left_out_and_said(tmp_path):
    _campaign(tmp_path, shift_time=-0.3, shift_cost=0.04, skip={(90, 7)})
    result = DC.analyse(tmp_path)
    assert result["seeds"] == [5, 6, 8, 9] and result["seeds_missing_a_level"] == [7]
    assert len(result["tests"][0]["differences"]) == 4
    assert "Seeds left out" in DC.report(result) and "[7]" in DC.report(result)


def test_fewer_than_two_paired_seeds_is_refused(tmp_path):
    _campaign(tmp_path, shift_time=-0.3, shift_cost=0.04, seeds=(5,))
    with pytest.raises(ValueError, match="1 seed"):
        DC.analyse(tmp_path)


def test_cost_as_trained_adds_the_tight_merge_term(tmp_path):
    """The cost H2 tests is the paper's cost plus c_h; the paper's cost is reported beside it."""
    _campaign(tmp_path, shift_time=-0.3, shift_cost=0.04)
    runs = DC.analyse(tmp_path)["runs"]
    assert all(r["cost"] > r["paper_cost"] for r in runs)
    level = DC.analyse(tmp_path)["per_level"][0]
    lo, hi = level["success_rate"]["interval"]
    assert 0.0 <= lo <= level["success_rate"]["mean"] <= hi <= 100.0


def test_the_command_writes_its_report_and_refuses_a_missing_level(tmp_path, capsys):
    _campaign(tmp_path, shift_time=-0.3, shift_cost=0.04)
    assert cli.main(["confirm", str(tmp_path)]) == 0
    assert (tmp_path / "result.md").read_text() == capsys.readouterr().out
    assert json.loads((tmp_path / "result.json").read_text())["tests"][0]["hypothesis"] == "H1"
    empty = tmp_path / "empty"
    (empty / "risk10").mkdir(parents=True)
    assert cli.main(["confirm", str(empty)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "risk90" in err, err
    assert not (empty / "result.md").exists()
    assert cli.main(["confirm", str(tmp_path / "nope")]) == 2
    assert "DIR" in capsys.readouterr().err


@pytest.mark.parametrize("shift_time, shift_cost, h1, h2", [(-0.3, 0.04, True, True), (0.0, 0.04, False, True),
                                                              (-0.3, 0.0, True, False), (0.0, 0.0, False, False)])
def test_the_summary_gives_each_outcome_and_the_preregistered_reading_of_the_pair(tmp_path, shift_time, shift_cost,
                                                                                    h1, h2):
    _campaign(tmp_path, shift_time=shift_time, shift_cost=shift_cost)
    result = DC.analyse(tmp_path)
    assert [t["confirmed"] for t in result["tests"]] == [h1, h2]
    text = DC.summary(result)
    for t, ok in zip(result["tests"], (h1, h2)):
        line = next(x for x in text.splitlines() if x.startswith(f"- **{t['hypothesis']}**"))
        assert ("**confirmed**" in line) == ok and ("**not confirmed**" in line) == (not ok)
        assert f"p = {DC._p(t['p'])}" in line and f"after Holm {DC._p(t['p_holm'])}" in line
    assert text.rstrip().endswith(DC.OUTCOMES[(h1, h2)] + ".")
    assert len(set(DC.OUTCOMES.values())) == 4


def test_the_command_fills_the_blocks_of_each_readme_file_and_keeps_every_other_byte(tmp_path, capsys):
    runs = tmp_path / "runs"
    _campaign(runs, shift_time=-0.3, shift_cost=0.04)
    doc, readme = tmp_path / "results.md", tmp_path / "README.md"
    doc.write_text("# Results\n\nbefore\n<!-- generated by `mergelab confirm`: confirmatory/result.md -->\nold\n"
                   "<!-- end of confirmatory/result.md -->\nafter\n")
    readme.write_text("top\n<!-- generated by `mergelab confirm`: confirmatory/summary.md -->\n"
                      "<!-- end of confirmatory/summary.md -->\nbottom\n")
    assert cli.main(["confirm", str(runs), "--readme", str(doc), "--readme", str(readme)]) == 0
    capsys.readouterr()
    text = doc.read_text()
    assert text.startswith("# Results\n\nbefore\n") and text.endswith("after\n") and "old" not in text
    assert "### The preregistered test" not in text and "| H1:" in text
    assert (runs / "summary.md").read_text().strip() in readme.read_text()
    assert readme.read_text().startswith("top\n") and readme.read_text().endswith("bottom\n")
    # a file with none of the blocks is refused before anything is written
    other = tmp_path / "other.md"
    other.write_text("no blocks\n")
    (runs / "result.md").unlink()
    assert cli.main(["confirm", str(runs), "--readme", str(other)]) == 2
    assert "--readme" in capsys.readouterr().err and not (runs / "result.md").exists()


# ---------------------------------------------------------------- the committed result and the documents that quote it
def test_the_committed_result_is_the_analysis_of_the_committed_runs_and_the_documents_quote_it():
    from pathlib import Path

    from mergestudy.reports.markdown_blocks import block, report_body

    root = Path(__file__).resolve().parents[1]
    runs = root / "data" / "dial-time" / "confirmatory"
    result = DC.analyse(runs)
    assert result["seeds"] == [5, 6, 7, 8, 9] and not result["seeds_missing_a_level"]
    assert (runs / "result.md").read_text() == DC.report(result)
    assert (runs / "summary.md").read_text() == DC.summary(result)
    for doc, name, body in [("README.md", "confirmatory/summary.md", DC.summary(result)),
                            ("docs/results.md", "confirmatory/summary.md", DC.summary(result)),
                            ("docs/results.md", "confirmatory/result.md", report_body(DC.report(result)))]:
        assert block((root / doc).read_text(), name).strip() == body.strip(), (doc, name)


def test_the_results_documents_reading_of_the_confirmatory_test_holds_on_the_committed_runs():
    """What docs/results.md's 'Reading the confirmatory test' says in words: neither hypothesis confirmed; the
    per-seed time differences point both ways; seed 9's risk-90 % run has the lowest success and the highest
    cost as trained of the ten runs and carries most of the mean cost difference; the other four seeds' cost
    differences are smaller and of both signs."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    assert "**Reading the confirmatory test.** Neither side" in (root / "docs" / "results.md").read_text()
    result = DC.analyse(root / "data" / "dial-time" / "confirmatory")
    h1, h2 = result["tests"]
    assert not h1["confirmed"] and not h2["confirmed"]
    assert min(h1["differences"]) < 0 < max(h1["differences"])
    runs = result["runs"]
    worst = min(runs, key=lambda r: r["success_rate"])
    assert (worst["risk"], worst["seed"]) == (90, 9) == next(
        (r["risk"], r["seed"]) for r in [max(runs, key=lambda r: r["cost"])])
    cost = dict(zip(result["seeds"], h2["differences"]))
    assert cost[9] > 0.5 * sum(cost.values())
    others = [cost[s] for s in result["seeds"] if s != 9]
    assert min(others) < 0 < max(others) and max(map(abs, others)) < cost[9]
