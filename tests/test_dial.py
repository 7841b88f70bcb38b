"""The risk dial's table, goals, reports, command and figures (mergestudy.studies.risk_dial), on synthetic run directories."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mergestudy.studies import risk_dial as D
from mergestudy.studies import eta_sensitivity as E
from mergestudy import stats as S
from mergestudy.stats import wilson_interval
from mergelab.ui import cli

N = 50
"""Episodes per synthetic evaluation."""
FAST = 2000
"""Bootstrap resamples in the tests that call the library directly."""


def _rows(costs, ttms, successes=None) -> list[dict]:
    successes = [True] * len(costs) if successes is None else successes
    return [{"seed": 100000 + i, "return": 1.0, "cost": float(c), "success": bool(s), "crashed": not s,
             "merged": bool(s), "time": 11.0, "time_to_merge": float(t) if s else None, "steps": 22}
            for i, (c, t, s) in enumerate(zip(costs, ttms, successes))]


def _report(path: Path, rows: list[dict], risk: float = 50.0) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"episodes": len(rows), "seed_base": 100000, "risk": risk, "density": "medium",
                                "metrics": {}, "per_episode": rows}))


def _noise(seed: int, scale: float) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, scale, N)


def _dial(root: Path, cost: dict, ttm: dict, noise_cost: float = 0.002, noise_ttm: float = 0.05,
          kinds=("per-level", "conditioned"), successes: dict | None = None) -> Path:
    """``dial/risk<r>/seed<k>`` and ``dial/conditioned/seed<k>`` (seeds 0-2) with mean cost ``cost[r]`` and
    time to merge ``ttm[r]`` plus episode noise (the same scenes' noise for every level of a seed)."""
    for k in range(3):
        base_c, base_t = _noise(k, noise_cost), _noise(10 + k, noise_ttm)
        for r in D.DIAL_RISKS:
            if r not in cost:
                continue
            rows = _rows(np.abs(cost[r] + base_c), ttm[r] + base_t, (successes or {}).get(r))
            if "per-level" in kinds:
                _report(root / "dial" / f"risk{r}" / f"seed{k}" / "eval_medium.json", rows, r)
            if "conditioned" in kinds:
                name = "eval_medium.json" if r == 50 else f"eval_r{r}_medium.json"
                _report(root / "dial" / "conditioned" / f"seed{k}" / name, rows, r)
    return root


def _goal(goals: list[dict], kind: str, gid: str) -> dict:
    return next(g for g in goals if g["kind"] == kind and g["id"].startswith(gid))


# ---------------------------------------------------------------- the cells
def test_a_cell_is_a_t_interval_over_seeds_and_one_seed_is_its_episodes_noise():
    from mergestudy.studies.dial_cells import mean_cell, rate_cell
    from mergestudy.studies.dial_records import episode_arrays

    rng = np.random.default_rng(0)
    seeds = [episode_arrays(_rows(m + rng.normal(0, 0.01, 200), 6.0 + rng.normal(0, 0.1, 200),
                                  [i % 50 != 0 for i in range(200)])) for m in (0.0, 0.05, 0.10)]
    cell = mean_cell(seeds, "cost", 0.95, FAST, 0)
    per_seed = [float(np.mean(a["cost"])) for a in seeds]
    assert cell["interval"] == S.OVER_SEEDS and cell["per_seed"] == pytest.approx(per_seed)
    assert (cell["lo"], cell["hi"]) == pytest.approx(S.seed_interval(per_seed, bounds=(0, None)))
    assert cell["lo"] < 0.02 and cell["hi"] > 0.08  # the spread between seeds is in the interval
    one = mean_cell(seeds[:1], "cost", 0.95, FAST, 0)  # one seed: its episodes only
    assert one["interval"] == S.ONE_SEED and one["hi"] - one["lo"] < 0.1 * (cell["hi"] - cell["lo"])
    assert (one["lo"], one["hi"]) == S.bootstrap_mean_interval(seeds[0]["cost"], resamples=FAST)
    ttm = mean_cell(seeds, "time_to_merge", 0.95, FAST, 0)  # over successful episodes only
    assert ttm["n_episodes"] == 3 * 196
    rate = rate_cell(seeds, 0.95)
    assert rate["interval"] == S.OVER_SEEDS and rate["mean"] == pytest.approx(98.0) and rate["hi"] == 98.0
    assert rate_cell(seeds[:1], 0.95)["interval"] == S.ONE_SEED_WILSON


# ---------------------------------------------------------------- the dial's table and goals
RISING = {10: 0.01, 50: 0.03, 90: 0.06}
FALLING_TTM = {10: 7.0, 50: 6.0, 90: 5.0}


def test_goals_hold_when_the_dial_orders_cost_and_time(tmp_path):
    table = D.dial_table(_dial(tmp_path, RISING, FALLING_TTM), resamples=FAST)
    assert table["missing"] == []
    lv = table["kinds"]["per-level"]["levels"][0]
    assert lv["risk"] == 10 and lv["seeds"] == [0, 1, 2] and lv["episodes"] == [N] * 3
    assert lv["cost"]["interval"] == S.OVER_SEEDS and lv["cost"]["lo"] < lv["cost"]["mean"] < lv["cost"]["hi"]
    goals = D.dial_goals(table)
    assert len(goals) == 8
    for kind in D.KINDS:
        assert [g["verdict"] for g in goals if g["kind"] == kind] == ["holds"] * 4, kind
        assert _goal(goals, kind, "a")["difference_excludes_zero"] is True
        assert _goal(goals, kind, "b")["difference_excludes_zero"] is True
        d = table["kinds"][kind]["differences"]
        assert d["cost"]["mean"] == pytest.approx(-0.05, abs=0.002) and d["cost"]["direction"] == "claimed"
        assert d["time_to_merge"]["mean"] == pytest.approx(-2.0, abs=0.01)  # 90 − 10: claimed negative
    assert table["kinds"]["conditioned"]["differences"]["cost"]["paired"] is True
    assert table["kinds"]["per-level"]["differences"]["cost"]["paired"] is False


def test_goals_fail_when_the_dial_runs_backwards(tmp_path):
    cost = {10: 0.06, 50: 0.03, 90: 0.01}
    ttm = {10: 5.0, 50: 6.0, 90: 7.0}
    goals = D.dial_goals(D.dial_table(_dial(tmp_path, cost, ttm), resamples=FAST))
    for kind in D.KINDS:
        assert [g["verdict"] for g in goals if g["kind"] == kind][:3] == ["fails"] * 3
        assert _goal(goals, kind, "a")["difference_excludes_zero"] is False
        assert "not in the claimed order" in _goal(goals, kind, "a")["reading"]


def test_overlapping_intervals_are_undecided(tmp_path):
    # per level: the means are in order, but by far less than the episode noise
    cost = {10: 0.050, 50: 0.0502, 90: 0.0504}
    ttm = {10: 6.004, 50: 6.002, 90: 6.000}
    table = D.dial_table(_dial(tmp_path, cost, ttm, noise_cost=0.02, noise_ttm=1.0, kinds=("per-level",)),
                         resamples=FAST)
    goals = D.dial_goals(table)
    a, c = _goal(goals, "per-level", "a"), _goal(goals, "per-level", "c")
    assert a["verdict"] == "holds" and a["difference_excludes_zero"] is False  # ordered means, interval holds 0
    assert "contains 0" in a["reading"]
    assert c["verdict"] == "undecided"
    assert _goal(goals, "conditioned", "c")["verdict"] == "no data"
    # would more seeds decide it? the test's power for the smallest effect of interest at this spread
    lv = {x["risk"]: x for x in table["kinds"]["per-level"]["levels"]}
    for name, (metric, ra, rb, _) in D.DIFFERENCES.items():
        d = table["kinds"]["per-level"]["differences"][name]
        power = S.power_statement(lv[ra][metric]["per_seed"], lv[rb][metric]["per_seed"], S.SMALLEST_EFFECTS[name])
        assert d["power"] == power and power["seeds"] == 3 and 0 < power["power"] <= 1, (name, power)
        assert d["p"] == pytest.approx(S.welch_test(lv[ra][metric]["per_seed"], lv[rb][metric]["per_seed"], "less").p)
        assert (f"on 3 training seeds per level has a power of {100 * power['power']:.0f} % to detect it"
                in c["reading"])


def test_power_falls_with_the_spread_between_seeds_and_needs_two_seeds(tmp_path):
    cost = {10: 0.05, 50: 0.06, 90: 0.07}
    powers = []
    for spread in (0.0, 0.01):
        root = _dial(tmp_path / str(spread), cost, FALLING_TTM, noise_cost=0.02, kinds=("per-level",))
        for k, offset in enumerate((-spread, 0.0, spread)):  # the seeds of a level differ by ``spread``
            for r in D.DIAL_RISKS:
                path = root / "dial" / f"risk{r}" / f"seed{k}" / "eval_medium.json"
                rep = json.loads(path.read_text())
                for row in rep["per_episode"]:
                    row["cost"] = max(0.0, row["cost"] + offset)
                path.write_text(json.dumps(rep))
        powers.append(D.dial_table(root, resamples=FAST)["kinds"]["per-level"]["differences"]["cost"]["power"])
    assert powers[0]["power"] > powers[1]["power"] and powers[0]["seeds_for_80"] < powers[1]["seeds_for_80"], powers
    one = _dial(tmp_path / "one", cost, FALLING_TTM, kinds=("per-level",))
    for k in (1, 2):
        for r in D.DIAL_RISKS:
            (one / "dial" / f"risk{r}" / f"seed{k}" / "eval_medium.json").unlink()
    d = D.dial_table(one, resamples=FAST)["kinds"]["per-level"]["differences"]["cost"]
    assert "power" not in d and d["p"] is None  # one seed per level: no spread between seeds to measure
    assert d["interval"] == S.ONE_SEED and d["lo"] < d["mean"] < d["hi"]  # its episodes' noise only


def test_paired_differences_are_much_narrower_than_independent_ones(tmp_path):
    # a constant per-episode shift between levels, on noisy scenes: pairing removes the scenes' noise
    cost = {10: 0.05, 50: 0.075, 90: 0.10}
    table = D.dial_table(_dial(tmp_path, cost, FALLING_TTM, noise_cost=0.02, noise_ttm=1.0), resamples=FAST)
    paired = table["kinds"]["conditioned"]["differences"]["cost"]
    independent = table["kinds"]["per-level"]["differences"]["cost"]
    assert paired["paired"] and not independent["paired"]
    assert paired["mean"] == pytest.approx(independent["mean"], abs=1e-3)
    assert paired["hi"] - paired["lo"] < 0.1 * (independent["hi"] - independent["lo"])
    assert paired["n_episodes"] == 3 * N and paired["n_seeds"] == 3


def test_success_is_a_mean_over_seeds_and_goal_d_reads_the_point_estimate(tmp_path):
    ok = [True] * N
    few = [i >= 2 for i in range(N)]  # 48 of 50 = 96 %
    one = [i >= 1 for i in range(N)]  # 49 of 50 = 98 %
    _dial(tmp_path, RISING, FALLING_TTM, successes={10: ok, 50: one, 90: ok}, kinds=("per-level",))
    for k, rows in ((1, ok), (2, few)):  # the seeds of risk 50 differ: 98, 100 and 96 %
        path = tmp_path / "dial" / "risk50" / f"seed{k}" / "eval_medium.json"
        rep = json.loads(path.read_text())
        for row, good in zip(rep["per_episode"], rows):
            row["success"] = good
        path.write_text(json.dumps(rep))
    table = D.dial_table(tmp_path, resamples=FAST)
    s = table["kinds"]["per-level"]["levels"][1]["success"]
    assert (s["k"], s["n"]) == (147, 150) and s["mean"] == pytest.approx(98.0) and s["per_seed"] == [98.0, 100.0, 96.0]
    assert (s["lo"], s["hi"]) == pytest.approx(S.seed_interval([98.0, 100.0, 96.0], bounds=(0, 100)))
    assert s["lo"] < 97 and s["lo"] < wilson_interval(147, 150)[0] * 100  # wider than episodes pooled over seeds
    d = _goal(D.dial_goals(table), "per-level", "d")
    assert d["verdict"] == "holds" and d["lower_ok"] is False  # 98 % point, lower bound below 97
    _dial(tmp_path, RISING, FALLING_TTM, successes={10: ok, 50: few, 90: ok}, kinds=("per-level",))
    d = _goal(D.dial_goals(D.dial_table(tmp_path, resamples=FAST)), "per-level", "d")
    assert d["verdict"] == "fails" and "risk 50" in d["reading"]
    # failed episodes have no time to merge and are left out of its mean
    merge = D.dial_table(tmp_path, resamples=FAST)["kinds"]["per-level"]["levels"][1]["time_to_merge"]
    assert merge["n_episodes"] == 3 * 48


def test_missing_groups_are_named_not_fatal(tmp_path):
    _dial(tmp_path, {10: 0.01, 90: 0.05}, FALLING_TTM, kinds=("per-level",))
    table = D.dial_table(tmp_path, resamples=FAST)
    assert table["kinds"]["per-level"]["levels"][1] is None
    assert "dial/risk50/seed<k>/eval_medium.json" in table["missing"]
    assert "dial/conditioned/seed<k>/eval_r10_medium.json" in table["missing"]
    goals = D.dial_goals(table)
    a = _goal(goals, "per-level", "a")
    assert a["verdict"] == "no data" and "dial/risk50" in a["reading"]
    assert _goal(goals, "per-level", "c")["verdict"] == "holds"  # 10 and 90 are there
    assert all(g["verdict"] == "no data" for g in goals if g["kind"] == "conditioned")
    with pytest.raises(ValueError, match=f"no dial runs under {tmp_path / 'empty'}"):
        D.dial_table(tmp_path / "empty")
    with pytest.raises(ValueError, match="density"):
        D.dial_table(tmp_path, density="0.7")


# ---------------------------------------------------------------- the cost limit eta
def _eta(root: Path, variant: str, costs: dict, lambdas=(0.5, 1.5, 1.0)) -> None:
    for eta, c in costs.items():
        for k in range(3):
            d = root / variant / f"eta{eta:g}" / f"seed{k}"
            _report(d / "eval_medium.json", _rows(np.abs(c + _noise(k, c / 10)), 6.0 + _noise(20 + k, 0.1)))
            d.joinpath("config.json").write_text(json.dumps({"train": {"cost_limit": eta}}))
            d.joinpath("log.csv").write_text("env_steps,lambda,cost,eta\n1000,9.0,0.1,0.05\n"
                                             f"2000,{lambdas[k]},0.1,0.05\n")


def test_eta_table_cost_ratio_lambda_and_monotonicity(tmp_path):
    _eta(tmp_path, "sensitivity", {0.001: 0.0005, 0.01: 0.004, 0.05: 0.02, 0.1: 0.05})
    _eta(tmp_path, "binding", {0.001: 0.01, 0.01: 0.004, 0.1: 0.05})
    table = E.eta_table(tmp_path, resamples=FAST)
    sens, bind = table["variants"]
    assert [r["eta"] for r in sens["rows"]] == [0.001, 0.01, 0.05, 0.1] and sens["missing"] == []
    row = sens["rows"][2]
    assert row["group"] == "sensitivity/eta0.05" and row["seeds"] == [0, 1, 2] and row["cost_limit"] == [0.05]
    assert row["ratio"]["mean"] == pytest.approx(row["cost"]["mean"] / 0.05)
    assert row["ratio"]["lo"] == pytest.approx(row["cost"]["lo"] / 0.05)
    assert row["final_lambda"]["mean"] == pytest.approx(1.0) and row["final_lambda"]["per_seed"] == [0.5, 1.5, 1.0]
    assert row["success"]["mean"] == 100.0
    assert bind["missing"] == ["binding/eta0.05/seed<k>/eval_medium.json"]
    goals = E.eta_goals(table)
    assert [g["verdict"] for g in goals] == ["holds", "fails"]
    assert [r["eta"] for r in goals[0]["ratios"]] == [0.001, 0.01, 0.05, 0.1]
    assert goals[0]["ratios"][0]["ratio"] == pytest.approx(sens["rows"][0]["cost"]["mean"] / 0.001)
    assert "missing: binding/eta0.05" in goals[1]["reading"]
    _eta(tmp_path, "binding", {0.001: 0.001})  # rising over the three there, 0.05 still missing
    assert [g["verdict"] for g in E.eta_goals(E.eta_table(tmp_path, resamples=FAST))] == ["holds", "no data"]
    empty = E.eta_goals(E.eta_table(tmp_path / "nothing", resamples=FAST))
    assert [g["verdict"] for g in empty] == ["no data", "no data"]


# ---------------------------------------------------------------- reports, command, figures
def test_report_files(tmp_path):
    _dial(tmp_path, RISING, FALLING_TTM, kinds=("per-level",))
    paths = {**{f"dial_{k}": v for k, v in D.write_dial_report(tmp_path, resamples=FAST).items()},
             **{f"eta_{k}": v for k, v in E.write_eta_report(tmp_path, resamples=FAST).items()}}
    assert paths["dial_md"] == tmp_path / "dial" / "dial.md" and paths["eta_md"] == tmp_path / "sensitivity" / "eta.md"
    md = paths["dial_md"].read_text()
    assert "| per-level | 10 | 0 1 2 | 50 per seed |" in md and "**holds**" in md
    missing = next(line for line in md.splitlines() if line.startswith("Missing (no evaluation found): "))
    assert "dial/conditioned/seed<k>/eval_medium.json" in missing and "dial/risk" not in missing
    js = json.loads(paths["dial_json"].read_text())
    assert {"kinds", "goals", "command", "date", "commit"} <= set(js) and len(js["goals"]) == 8
    eta = json.loads(paths["eta_json"].read_text())
    assert len(eta["missing"]) == 8 and "Missing" in paths["eta_md"].read_text()
    assert not list(tmp_path.glob("*/.*.tmp"))
    with pytest.raises(ValueError, match="no dial runs"):
        D.write_dial_report(tmp_path / "none", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def _refused(argv: list[str], capsys, text: str) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and text in err, err


def test_command(tmp_path, capsys):
    _dial(tmp_path, RISING, FALLING_TTM)
    _eta(tmp_path, "sensitivity", {0.01: 0.004, 0.1: 0.05})
    _refused(["dial", str(tmp_path / "nope")], capsys, "ROOT")
    _refused(["dial", str(tmp_path), "--density", "dense"], capsys, "--density 'dense'")
    _refused(["dial", str(tmp_path), "--confidence", "1.5"], capsys, "--confidence 1.5")
    _refused(["dial", str(tmp_path), "--frontier", "5", "--gap-jitter", "0.95"], capsys, "--gap-jitter 0.95")
    _refused(["dial", str(tmp_path), "--gap-jitter", "0.5"], capsys, "only with --frontier")
    (tmp_path / "afile").write_text("")
    _refused(["dial", str(tmp_path), "--out", str(tmp_path / "afile")], capsys, "--out")
    (tmp_path / "bare").mkdir()
    _refused(["dial", str(tmp_path / "bare")], capsys, "no dial runs under")
    assert not (tmp_path / "bare" / "dial").exists()
    assert cli.main(["dial", str(tmp_path), "--out", str(tmp_path / "rep")]) == 0
    out = capsys.readouterr().out
    assert "### The risk dial at medium density" in out and "### Achieved cost against the cost limit" in out
    assert {p.name for p in (tmp_path / "rep").iterdir()} == {"dial.md", "dial.json", "eta.md", "eta.json"}
    assert json.loads((tmp_path / "rep" / "dial.json").read_text())["command"].startswith("mergelab dial")


def test_a_root_of_dial_tight_runs_alone_gets_their_report_and_says_their_reward(tmp_path, capsys):
    import shutil

    _dial(tmp_path / "src", RISING, FALLING_TTM)
    root = tmp_path / "time"
    shutil.copytree(tmp_path / "src" / "dial", root / "dial-tight")
    for config in (root / "dial-tight").glob("*/seed*"):
        (config / "config.json").write_text(json.dumps({"train": {"env": {"reward": {"waiting": -0.25}}}}))
    table = D.dial_table(root, "medium", group="dial-tight")
    assert table["reward"] == [{"waiting": -0.25}]
    assert "Reward: the paper's, with waiting = -0.25" in D.dial_markdown(table, D.dial_goals(table))
    assert D.dial_table(tmp_path / "src", "medium")["reward"] == [{}]  # the paper's reward says nothing
    assert "Reward:" not in D.dial_markdown(D.dial_table(tmp_path / "src", "medium"), [])
    readme = tmp_path / "README.md"
    readme.write_text("<!-- generated by x: dial/dial.md -->\n<!-- end of dial/dial.md -->\n"
                      "<!-- generated by x: sensitivity/eta.md -->\n<!-- end of sensitivity/eta.md -->\n")
    _refused(["dial", str(root), "--readme", str(readme)], capsys, "holds no dial/ runs")
    assert not (root / "dial-tight" / "dial.md").exists()
    assert cli.main(["dial", str(root)]) == 0
    assert sorted(p.name for p in root.rglob("*.md")) == ["dial.md"] and (root / "dial-tight" / "dial.md").exists()
    assert not (root / "dial").exists() and not (root / "sensitivity").exists()
    assert "and a reward changed from the paper's" in capsys.readouterr().out


def test_building_the_parser_imports_no_torch():
    code = ("import sys; from mergelab.ui.cli import build_parser; build_parser('dial'); "
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         check=False)
    assert out.stdout.strip() == "False", out.stderr


def test_figures_are_drawn(tmp_path):
    import matplotlib.pyplot as plt

    from mergestudy.figures import dial_figures as P

    _dial(tmp_path, RISING, FALLING_TTM)
    table = D.dial_table(tmp_path, resamples=FAST)
    fig = P.plot_dial_pareto(table, 0.95)
    ax = fig.axes[0]
    assert sorted(t.get_text() for t in ax.texts) == ["10 %", "10 %", "50 %", "50 %", "90 %", "90 %"]
    assert "medium density" in ax.get_title() and "50 episodes" in ax.get_title()
    assert len(ax.get_legend().get_texts()) == 2
    plt.close(fig)
    drawn = P.dial_figures(tmp_path)
    assert drawn["dial_pareto"] == tmp_path / "figures" / "dial_pareto.png" and drawn["eta_cost"] is None
    assert drawn["dial_tight_pareto"] is None and not (tmp_path / "figures" / "dial_tight_pareto.png").exists()
    assert drawn["dial_pareto"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _eta(tmp_path, "sensitivity", {0.001: 0.0005, 0.01: 0.004, 0.1: 0.05})
    _eta(tmp_path, "binding", {0.001: 0.002, 0.1: 0.03})
    fig = P.plot_eta(E.eta_table(tmp_path, resamples=FAST))
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert any("cost = η" in t.get_text() for t in ax.get_legend().get_texts())
    plt.close(fig)
    assert P.dial_figures(tmp_path)["eta_cost"].stat().st_size > 1000


def test_constants_match_the_campaign():
    from mergestudy.experiments import campaign

    assert D.DIAL_RISKS == campaign.DIAL_RISKS and E.ETAS == campaign.ETAS


def test_plot_all_draws_the_dial_and_eta_figures_once_their_runs_exist(tmp_path):
    from mergestudy.figures import campaign_figures as K

    _dial(tmp_path, RISING, FALLING_TTM)
    _eta(tmp_path, "sensitivity", {0.001: 0.0005, 0.01: 0.004, 0.1: 0.05})
    drawn = {d.name: d for d in K.plot_campaign(tmp_path)}
    for name in ("dial_pareto", "eta_cost"):
        assert drawn[name].path == tmp_path / "figures" / f"{name}.png", name
        assert drawn[name].path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert drawn["dial_tight_pareto"].path is None  # no dial-tight runs here
    import shutil

    shutil.copytree(tmp_path / "dial", tmp_path / "dial-tight")  # the same files as a dial-tight group
    drawn = {d.name: d for d in K.plot_campaign(tmp_path)}
    assert drawn["dial_tight_pareto"].path == tmp_path / "figures" / "dial_tight_pareto.png"


def test_a_report_of_another_training_of_the_run_is_left_out(tmp_path):
    import shutil

    src = Path(__file__).resolve().parents[1] / "data" / "dial" / "risk10" / "seed0"
    d = tmp_path / "dial" / "risk10" / "seed0"
    d.mkdir(parents=True)
    shutil.copy(src / "policy.pt", d / "policy.pt")
    rep = json.loads((src / "eval_medium.json").read_text())
    (d / "eval_medium.json").write_text(json.dumps(rep))
    assert D.dial_table(tmp_path, resamples=FAST)["kinds"]["per-level"]["levels"][0]["seeds"] == [0]
    rep["policy_meta"]["date"] = "2020-01-01T00:00:00+00:00"  # made from an earlier policy in this directory
    (d / "eval_medium.json").write_text(json.dumps(rep))
    with pytest.raises(ValueError, match="no dial runs"):
        D.dial_table(tmp_path, resamples=FAST)


def _results_cell(mean, lo, hi):
    return {"mean": mean, "lo": lo, "hi": hi}


def test_the_users_limits_are_drawn_beside_every_method_and_say_which_they_bind():
    """The mean limit of a user over a preset's traffic, and the figure that sets it beside each method's cost:
    a method whose whole cost interval lies left of every limit is the one no user's limit binds."""
    import matplotlib.pyplot as plt

    from mergelab.core import fuzzy
    from mergelab.sim.density import mean_cost_limit
    from mergestudy.figures import dial_figures as P

    assert mean_cost_limit(50, 0.75) == pytest.approx(float(fuzzy.cost_limit(0.75, 50)))
    low = np.linspace(0.5, 0.7, 501)
    assert mean_cost_limit(90, "low") == pytest.approx(float(fuzzy.cost_limit(low, 90).mean()))
    assert mean_cost_limit(10) < mean_cost_limit(50) < mean_cost_limit(90)  # medium: the whole range
    for bad, text in [((150,), "risk"), ((50, "dense"), "density='dense'"), ((50, "medium", 1), "points=1")]:
        with pytest.raises(ValueError, match=text):
            mean_cost_limit(*bad)

    cells = lambda c, t: {"average_cost": {"medium": c}, "average_time_to_merge": {"medium": t}}  # noqa: E731
    table = {"densities": ["medium"], "methods": [
        {"method": "safe", "label": "Safe", "seeds": [0, 1], "cells": cells(_results_cell(0.004, 0.002, 0.01),
                                                                         _results_cell(5.7, 5.6, 5.8))},
        {"method": "bold", "label": "Bold", "seeds": [0], "cells": cells(_results_cell(0.05, 0.03, 0.08),
                                                                      _results_cell(5.3, 5.2, 5.4))},
        {"method": "empty", "label": "Empty", "seeds": [], "cells": cells(_results_cell(None, None, None),
                                                                       _results_cell(None, None, None))}]}
    users = {"conservative": 10, "aggressive": 90}
    fig, info = P.plot_limits_beside_methods(table, users)
    assert [m["method"] for m in info["methods"]] == ["safe", "bold"]
    assert [m["below_every_limit"] for m in info["methods"]] == [True, False]
    assert info["limits"] == {name: pytest.approx(mean_cost_limit(r)) for name, r in users.items()}
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    assert sorted(t.get_text() for t in ax.get_legend().get_texts()) == ["Bold (1 seed)", "Safe (2 seeds)"]
    assert sorted(t.get_text().strip() for t in ax.texts) == ["η aggressive", "η conservative"]
    plt.close(fig)
    with pytest.raises(ValueError, match="density='high'"):
        P.plot_limits_beside_methods(table, users, "high")
    with pytest.raises(ValueError, match="users is empty"):
        P.plot_limits_beside_methods(table, {})


def test_a_quantity_in_the_eta_report_and_in_the_claims_has_one_interval():
    """η = 0.001's cost is a cell of the results table (the claims read it) and a row of eta.md: both are the
    t interval over the same per-seed means, computed by one function, and the committed files agree."""
    from mergestudy.claims import paper_claims as K

    root = Path(__file__).resolve().parents[1] / "data"
    table, _ = K.cached_table(root / "sensitivity")
    cell = next(r for r in table["methods"] if r["method"] == "eta0.001")["cells"]["average_cost"]["medium"]
    row = next(r for r in E.eta_table(root)["variants"][0]["rows"] if r["eta"] == 0.001)["cost"]
    assert sorted(cell["per_seed"]) == pytest.approx(sorted(row["per_seed"]))
    assert (cell["mean"], cell["lo"], cell["hi"]) == pytest.approx((row["mean"], row["lo"], row["hi"]))
    text = f"{row['mean']:.3f} [{row['lo']:.3f}, {row['hi']:.3f}]"
    assert f"| sensitivity | 0.001 | 0 1 2 | 400 per seed | {text} |" in (root / "sensitivity" / "eta.md").read_text()
    claim = next(c for c in json.loads((root / "results" / "claims.json").read_text())["claims"]
                 if c["id"] == "eta-cost-eta0.1-medium")
    assert claim["numbers"].startswith(f"η = 0.001 {text}")
