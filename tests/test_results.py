"""Tests for the paper's numbers (mergestudy.paper.tables), the table and curve aggregation of
mergestudy.tables.results_table, mergestudy.tables.curves and the pictures of mergestudy.figures.sweep_figures, on small synthetic run directories."""

from __future__ import annotations

import csv
import io
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from mergestudy.paper import tables as P
from mergestudy.figures import sweep_figures as PR
from mergestudy.tables import curves as C
from mergestudy.tables import results_table as R
PAPER = Path(__file__).resolve().parents[2] / "shared" / "paper" / "paper.tex"
TEX_NAMES = {"Dueling DQN": "dueling-dqn", "SACD": "sacd", "PPO": "ppo", "Lattice": "lattice",
             "SACD-$\\lambda$": "sacd-lag", "SACD-$\\lambda$-M": "sacd-lag-m",
             "SACD-\\boldsymbol{$\\lambda$}-TM (ours)": "sacd-lag-tm"}


def _tex_rows(tex: str, label: str) -> dict[str, list[float]]:
    """The numbers of each method row of the table with ``\\label{label}``, as printed."""
    start = tex.index(f"\\label{{{label}}}")
    body = tex[start: tex.index("\\end{tabular}", start)]
    body = body.split("\\bottomrule", 2)[2]  # after the two header rules
    rows = {}
    for chunk in body.split("\\\\"):
        chunk = re.sub(r"\\textbf\{((?:[^{}]|\{[^{}]*\})*)\}", r"\1", chunk).replace("\\hline", "")
        chunk = re.sub(r"\\bottomrule\[[^\]]*\]|^\s*\[[^\]]*\]", "", chunk)  # rules, the rule width left by the split
        cells = [c.strip() for c in chunk.split("&")]
        if len(cells) > 1:
            rows[cells[0].strip()] = [float(c) for c in cells[1:]]
    return rows


@pytest.mark.skipif(not PAPER.exists(), reason=f"the paper's LaTeX is not at {PAPER}")
def test_transcription_matches_the_papers_latex():
    tex = PAPER.read_text()
    for label, table in P.PAPER_TABLES.items():
        rows = _tex_rows(tex, label)
        assert len(rows) == len(table.rows), label
        for name, numbers in rows.items():
            row = next(r for r in table.rows if r.method == TEX_NAMES[name])
            metrics = [m for m in P.METRICS if row.values[m]["high"] is not None]
            ours = [row.values[m][d] for m in metrics for d in P.DENSITIES]
            assert ours == numbers, (label, name)


def test_paper_values_and_lookup():
    assert [P.paper_value("sacd-lag-tm", m, "medium") for m in P.METRICS] == [99.5, 0.005, 0.02, 11.46]  # SPEC §7
    assert P.paper_row("lattice").value("average_cost", "low") is None
    assert P.paper_row("lattice").value("average_time", "low") == 9.93
    assert P.paper_row("sacd-lag-tm").table == "table:rl"  # the fullest row first
    assert P.paper_row("sacd-lag-tm", "table:lattice and ours").values["average_cost"]["high"] is None
    assert P.paper_row("sacd-lag-simple") is None and P.paper_value("sacd-lag-simple", "success_rate", "low") is None
    assert P.paper_methods() == ["dueling-dqn", "sacd", "ppo", "sacd-lag-tm", "lattice", "sacd-lag", "sacd-lag-m"]
    assert [t.number for t in P.PAPER_TABLES.values()] == ["IV", "V", "VI"]
    with pytest.raises(ValueError, match="metric='reward'"):
        P.paper_value("sacd", "reward", "low")
    with pytest.raises(ValueError, match="density='dense'"):
        P.paper_value("sacd", "success_rate", "dense")
    with pytest.raises(ValueError, match="table='table:x'"):
        P.paper_row("sacd", "table:x")


def test_t_interval_is_scipys_and_ignores_missing_seeds():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 4))
    x[0, 3] = np.nan
    mean, lo, hi, n = C.t_interval(x)
    assert list(n) == [5, 5, 5, 4]
    for j in range(4):
        col = x[:, j][~np.isnan(x[:, j])]
        a, b = stats.t.interval(0.95, len(col) - 1, loc=col.mean(), scale=stats.sem(col))
        assert (lo[j], mean[j], hi[j]) == pytest.approx((a, col.mean(), b))
    m1, l1, h1, n1 = C.t_interval(np.array([[1.0, np.nan], [np.nan, np.nan]]))
    assert m1[0] == 1.0 and np.isnan(l1[0]) and np.isnan(h1[0]) and list(n1) == [1, 0]
    with pytest.raises(ValueError, match="confidence"):
        C.t_interval(x, confidence=95)


def test_moving_average():
    y = np.array([1.0, np.nan, 3.0, 5.0])
    assert np.allclose(C.moving_average(y, 2), [1.0, 1.0, 3.0, 4.0])
    assert np.array_equal(C.moving_average(y, 1), y, equal_nan=True)
    with pytest.raises(ValueError, match="window=0"):
        C.moving_average(y, 0)


# ---------------------------------------------------------------- synthetic sweep directory
def _report(success: list[bool], cost: list[float], time: float, crashed=None) -> dict:
    n = len(success)
    crashed = crashed or [False] * n
    rows = [{"seed": i, "return": 1.0, "cost": c, "success": s, "crashed": k, "time": time}
            for i, (s, c, k) in enumerate(zip(success, cost, crashed))]
    return {"episodes": n, "seed_base": 100_000, "metrics": {
        "success_rate": 100.0 * sum(success) / n, "collision_rate": sum(crashed) / n,
        "average_cost": float(np.mean(cost)), "average_time": time if any(success) else None}, "per_episode": rows}


def _log(path: Path, steps: list[int], ret: list[float]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_steps", "return", "cost", "crash"])
        for s, r in zip(steps, ret):
            w.writerow([s, r if r is not None else "nan", 0.1, 0.5])


@pytest.fixture
def sweep_dir(tmp_path):
    """sacd-lag-tm (seeds 0, 1) and sacd (seed 0) with logs and evaluations; a 'gap' agent evaluation."""
    specs = {("sacd-lag-tm", 0): ([True, True], [0.0, 0.2], 11.0, [10, 20, 30], [1.0, 2.0, 3.0]),
             ("sacd-lag-tm", 1): ([True, False], [0.0, 1.0], 12.0, [10, 20], [3.0, None]),
             ("sacd", 0): ([False, False], [2.0, 3.0], 0.0, [10, 20], [0.0, 0.0])}
    for (m, k), (succ, cost, t, steps, ret) in specs.items():
        d = tmp_path / m / f"seed{k}"
        d.mkdir(parents=True)
        (d / "policy.pt").write_bytes(b"weights")
        (d / "config.json").write_text(json.dumps({"method": m, "label": {"sacd": "SACD"}.get(m, "SACD-λ-TM")}))
        _log(d / "log.csv", steps, ret)
        for dens in P.DENSITIES:
            (d / f"eval_{dens}.json").write_text(json.dumps(_report(succ, cost, t)))
    (tmp_path / "gap").mkdir()
    (tmp_path / "gap" / "eval_medium.json").write_text(json.dumps({**_report([True], [0.0], 10.0), "agent": "gap"}))
    (tmp_path / "notes").mkdir()  # neither runs nor agents
    return tmp_path


def test_discover_runs_in_table_order_with_agents(sweep_dir):
    runs = R.discover_runs(sweep_dir)
    assert [(r.method, r.seed) for r in runs] == [("sacd", 0), ("sacd-lag-tm", 0), ("sacd-lag-tm", 1), ("gap", None)]
    assert runs[1].label == "SACD-λ-TM" and runs[-1].agent
    with pytest.raises(FileNotFoundError, match="does not exist"):
        R.discover_runs(sweep_dir / "missing")


def test_cached_evaluation_is_invalidated_by_a_newer_policy(sweep_dir):
    run = R.discover_runs(sweep_dir)[0]
    assert R.cached_evaluation(run, "medium", 2, 100_000) is not None
    assert R.cached_evaluation(run, "medium", 3, 100_000) is None  # other episode count
    assert R.cached_evaluation(run, "medium", 2, 7) is None  # other scenes
    later = os.stat(R.eval_path(run, "medium")).st_mtime + 10
    os.utime(run.path / "policy.pt", (later, later))
    assert R.cached_evaluation(run, "medium", 2, 100_000) is None


def test_results_table_intervals_and_paper_numbers(sweep_dir):
    from mergestudy.stats import seed_interval

    runs = R.discover_runs(sweep_dir)
    reports = R.load_evaluations(runs)
    table = R.results_table(runs, reports)
    tm = next(m for m in table["methods"] if m["method"] == "sacd-lag-tm")
    sr = tm["cells"]["success_rate"]["high"]
    assert sr["mean"] == 75.0 and sr["n"] == sr["n_seeds"] == 2 and sr["n_episodes"] == 4
    assert sr["per_seed"] == [100.0, 50.0] and sr["interval"] == R.OVER_SEEDS
    assert (sr["lo"], sr["hi"]) == pytest.approx(seed_interval([50.0, 100.0], bounds=(0, 100))) and sr["lo"] == 0.0
    assert sr["paper"] == 99.0 and not sr["paper_outside"] and "std" not in sr  # two seeds this far apart: [0, 100]
    cost = tm["cells"]["average_cost"]["low"]
    assert cost["mean"] == pytest.approx((0.1 + 0.5) / 2) and cost["interval"] == R.OVER_SEEDS
    assert (cost["lo"], cost["hi"]) == pytest.approx(seed_interval([0.1, 0.5], bounds=(0, None)))  # t, 1 df
    sacd = next(m for m in table["methods"] if m["method"] == "sacd")
    t = sacd["cells"]["average_time"]["medium"]
    assert t["mean"] is None and t["n"] == 0 and t["paper"] == 11.33  # no successful episode: no time
    assert not t["paper_outside"] and t["interval"] is None
    c1 = sacd["cells"]["average_cost"]["low"]  # one seed: an interval over its episodes
    assert c1["interval"] == R.OVER_EPISODES and (c1["lo"], c1["hi"]) == pytest.approx((2.0, 3.0))
    gap = next(m for m in table["methods"] if m["method"] == "gap")
    assert gap["paper_table"] is None and gap["cells"]["success_rate"]["medium"]["mean"] == 100.0
    assert gap["cells"]["success_rate"]["high"]["n"] == 0

    md = R.table_markdown(table)
    assert "| SACD-λ-TM | ours (2 seeds) | 75.0 [0.0, 100.0] |" in md  # the paper's 99.0 lies inside
    assert "| SACD-λ-TM | paper, Table IV | 99.0 | 99.5 | 99.3 | 0.003 |" in md
    assert md.index("| SACD |") < md.index("| SACD-λ-TM |") < md.index("| gap |")
    rows = list(csv.DictReader(io.StringIO(R.table_csv(table))))
    ours = next(r for r in rows if r["method"] == "sacd-lag-tm" and r["source"] == "ours")
    assert float(ours["success_rate_high"]) == 75.0 and ours["seeds"] == "0 1"
    assert float(ours["success_rate_high_lo"]) == pytest.approx(sr["lo"])
    assert next(r for r in rows if r["method"] == "sacd" and r["source"] != "ours")["average_time_low"] == "10.82"
    paths = R.write_table(sweep_dir, table)
    assert json.loads(paths["json"].read_text())["methods"][0]["method"] == "sacd"


def test_training_curves_over_seeds(sweep_dir):
    runs = R.discover_runs(sweep_dir)
    curves = C.training_curves(runs)
    assert list(curves) == ["sacd", "sacd-lag-tm"]  # agents have no training
    tm = curves["sacd-lag-tm"]
    assert list(tm["env_steps"]) == [10, 20, 30] and tm["seeds"] == [0, 1]
    assert np.allclose(tm["return"]["mean"], [2.0, 2.0, 3.0])  # seed 1: nan at 20, no row at 30
    assert list(tm["return"]["n"]) == [2, 1, 1]
    assert tm["return"]["upper"][0] > 2.0 > tm["return"]["lower"][0] and np.isnan(tm["return"]["lower"][1])
    smooth = C.training_curves(runs, smooth=2)["sacd-lag-tm"]["return"]["mean"]
    assert np.allclose(smooth, [2.0, 2.25, 2.5])  # seed 0: 1, 1.5, 2.5; seed 1: 3, 3
    with pytest.raises(ValueError, match="column='q_loss'"):
        C.training_curves(runs, columns=["q_loss"])


def test_episode_costs_pool_seeds(sweep_dir):
    runs = R.discover_runs(sweep_dir)
    costs = R.episode_costs(runs, R.load_evaluations(runs), "medium")
    assert list(costs) == ["sacd", "sacd-lag-tm", "gap"]
    assert sorted(costs["sacd-lag-tm"]) == [0.0, 0.0, 0.2, 1.0]


def test_plot_sweep_writes_both_figures(sweep_dir):
    paths = PR.plot_sweep(sweep_dir, smooth=2)
    for key in ("training_curves", "cost_histogram"):
        assert paths[key] == sweep_dir / f"{key}.png"
        assert paths[key].read_bytes()[:4] == b"\x89PNG"
    assert not list(sweep_dir.glob(".*.tmp"))
    assert PR.plot_sweep(sweep_dir, density="high")["cost_histogram"] is not None
    for m in ("sacd", "sacd-lag-tm", "gap"):  # no evaluations: no histogram, curves still drawn
        for f in (sweep_dir / m).rglob("eval_*.json"):
            f.unlink()
    paths = PR.plot_sweep(sweep_dir)
    assert paths["cost_histogram"] is None and paths["training_curves"] is not None


def test_plot_functions_draw_what_they_are_given(sweep_dir):
    import matplotlib.pyplot as plt

    runs = R.discover_runs(sweep_dir)
    fig = PR.plot_training_curves(C.training_curves(runs))
    assert len(fig.axes) == 3 and [ax.get_title() for ax in fig.axes] == ["average reward", "average cost",
                                                                           "crash ratio"]
    assert len(fig.axes[0].lines) == 2
    plt.close(fig)
    fig = PR.plot_cost_histogram({"a": np.array([0.0, 0.6, 0.7, 0.1])}, {"a": "A"})
    assert fig.axes[0].get_legend().get_texts()[0].get_text() == "A: 50 % > 0.5"
    plt.close(fig)


def test_plot_and_table_refuse_an_empty_directory(tmp_path):
    from mergelab.ui import cli

    with pytest.raises(ValueError, match="no runs"):
        PR.plot_sweep(tmp_path)
    assert cli.main(["table", str(tmp_path)]) == 2


def test_table_of_some_methods_is_written_beside_the_full_table(sweep_dir, capsys):
    """--methods restricts the table to those runs (read from cache) and --stem names its files, so the
    headline row on more episodes never replaces table.md; bad combinations are refused up front."""
    from mergelab.ui import cli

    argv = ["table", str(sweep_dir), "--episodes", "2", "--densities", "medium", "--jobs", "1"]
    assert cli.main([*argv, "--methods", "sacd-lag-tm", "--stem", "row"]) == 0  # headline.md is --claims's
    doc = json.loads((sweep_dir / "row.json").read_text())
    assert [m["method"] for m in doc["methods"]] == ["sacd-lag-tm"]
    assert not (sweep_dir / "table.md").exists()
    capsys.readouterr()
    for extra, text in ((["--methods", "sacd-lag-tm"], "--stem"), (["--methods", "ppo", "--stem", "h"], "no runs of ppo"),
                        (["--methods", "sacd-lag-tm", "--stem", "h", "--claims"], "--claims"),
                        (["--stem", "../x"], "--stem")):
        assert cli.main([*argv, *extra]) == 2
        assert text in capsys.readouterr().err
    assert not (sweep_dir / "h.md").exists()


def test_a_cached_evaluation_is_matched_to_its_policy_by_metadata_not_file_times(tmp_path):
    import shutil

    src = Path(__file__).parents[1] / "data/results/sacd-lag-tm/seed1"
    for name in ("policy.pt", "eval_high.json"):
        shutil.copy(src / name, tmp_path / name)
    os.utime(tmp_path / "policy.pt", (2e9, 2e9))  # a fresh clone: the policy may look newer than its report
    run = R.Run("sacd-lag-tm", 1, tmp_path, "SACD-λ-TM")
    assert R.cached_evaluation(run, "high", 400, 100_000) is not None
    rep = json.loads((tmp_path / "eval_high.json").read_text())
    rep["policy_meta"]["date"] = "2020-01-01T00:00:00+00:00"  # the report of another training of this run
    (tmp_path / "eval_high.json").write_text(json.dumps(rep))
    os.utime(tmp_path / "eval_high.json", (3e9, 3e9))  # however new the report's file
    assert R.cached_evaluation(run, "high", 400, 100_000) is None
