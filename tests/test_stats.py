"""Tests for the intervals of mergestudy.stats and the table cells, markers and separability that
mergestudy.tables.results_table builds from them, on small synthetic evaluation reports (no policy is evaluated)."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest
from scipy.stats import binomtest

from mergestudy.tables import results_table as R
from mergestudy import stats as S

SEED_BASE = 100_000


# ---------------------------------------------------------------- Wilson
@pytest.mark.parametrize("k, n, lo, hi", [
    (81, 263, 0.2553, 0.3662), (15, 148, 0.0624, 0.1605), (0, 20, 0.0, 0.1611), (1, 29, 0.0061, 0.1718),
])
def test_wilson_matches_newcombes_published_intervals(k, n, lo, hi):
    # Newcombe (1998), "Two-sided confidence intervals for the single proportion", Table I, method 3
    assert S.wilson_interval(k, n) == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_at_the_counts_of_a_400_episode_evaluation():
    lo, hi = S.wilson_interval(2, 400)
    assert (round(lo, 3), round(hi, 3)) == (0.001, 0.018)
    ref = binomtest(2, 400).proportion_ci(0.95, method="wilson")
    assert (lo, hi) == pytest.approx((ref.low, ref.high), rel=1e-9)
    lo0, hi0 = S.wilson_interval(0, 400)
    assert lo0 == 0.0 and 0.0 < hi0 < 0.01  # no collision seen still allows about 1 %
    lo1, hi1 = S.wilson_interval(400, 400)
    assert hi1 == 1.0 and 0.99 < lo1 < 1.0
    for k in (0, 1, 7, 200, 399, 400):
        a, b = S.wilson_interval(k, 400)
        assert 0.0 <= a <= k / 400 <= b <= 1.0
    narrow, wide = S.wilson_interval(10, 100, 0.8), S.wilson_interval(10, 100, 0.99)
    assert wide[0] < narrow[0] and narrow[1] < wide[1]
    assert S.wilson_interval(10, 2000)[1] - S.wilson_interval(10, 2000)[0] < hi - lo  # more episodes: narrower


@pytest.mark.parametrize("args, match", [((5, 4), "successes=5"), ((-1, 4), "successes=-1"), ((0, 0), "n=0"),
                                         ((1.5, 4), "successes=1.5"), ((True, 4), "successes=True")])
def test_wilson_refuses_bad_counts(args, match):
    with pytest.raises(ValueError, match=match):
        S.wilson_interval(*args)


@pytest.mark.parametrize("c", [0, 1, 95, -0.5, float("nan"), True])
def test_confidence_must_lie_strictly_between_0_and_1(c):
    with pytest.raises(ValueError, match="confidence="):
        S.wilson_interval(1, 10, c)
    with pytest.raises(ValueError, match="confidence="):
        S.bootstrap_mean_interval([1.0, 2.0], c)


# ---------------------------------------------------------------- bootstrap
def test_bootstrap_is_deterministic_contains_the_mean_and_shrinks_with_more_values():
    rng = np.random.default_rng(1)
    x = rng.normal(10.0, 2.0, size=400)
    a = S.bootstrap_mean_interval(x, seed=3)
    assert a == S.bootstrap_mean_interval(x, seed=3)
    assert a != S.bootstrap_mean_interval(x, seed=4)
    assert a[0] < x.mean() < a[1]
    # large n: the percentile bootstrap agrees with the normal interval mean ± 1.96 s / sqrt(n)
    half = 1.959964 * x.std(ddof=1) / np.sqrt(len(x))
    assert (a[1] - a[0]) / 2 == pytest.approx(half, rel=0.1)
    few = S.bootstrap_mean_interval(x[:20])
    assert few[1] - few[0] > 2.5 * (a[1] - a[0])  # 20 values: about sqrt(20) times wider
    lo90, hi90 = S.bootstrap_mean_interval(x, confidence=0.9, seed=3)
    assert a[0] < lo90 and hi90 < a[1]


def test_bootstrap_edge_cases():
    assert S.bootstrap_mean_interval([0.1, 0.5]) == pytest.approx((0.1, 0.5))  # means of 2 draws: 0.1, 0.3, 0.5
    assert S.bootstrap_mean_interval([2.0, 2.0, 2.0]) == (2.0, 2.0)
    big = np.arange(3000, dtype=float)  # more draws than one chunk
    lo, hi = S.bootstrap_mean_interval(big, resamples=700)
    assert lo < big.mean() < hi
    with pytest.raises(ValueError, match="needs at least 2"):
        S.bootstrap_mean_interval([1.0])
    with pytest.raises(ValueError, match="finite"):
        S.bootstrap_mean_interval([1.0, float("nan")])
    with pytest.raises(ValueError, match="resamples=0"):
        S.bootstrap_mean_interval([1.0, 2.0], resamples=0)


def test_separated():
    assert S.separated((0.0, 0.01), (0.02, 0.05)) and S.separated((0.02, 0.05), (0.0, 0.01))
    assert not S.separated((0.0, 0.03), (0.02, 0.05))
    assert not S.separated((0.0, 0.02), (0.02, 0.05))  # touching ends overlap
    assert not S.separated(None, (0.0, 1.0)) and not S.separated((None, None), (0.0, 1.0))


# ---------------------------------------------------------------- table cells from synthetic reports
def _report(success, cost, time=11.0, ttm=5.5, crashed=None) -> dict:
    """An evaluation report as mergelab evaluate writes it, per-episode rows and their metrics."""
    n = len(success)
    crashed = list(crashed) if crashed is not None else [False] * n
    rows = [{"seed": SEED_BASE + i, "return": 1.0, "cost": float(c), "success": bool(s), "crashed": bool(k),
             "merged": bool(s), "time": time + 0.5 * (i % 3), "time_to_merge": ttm + 0.5 * (i % 2), "steps": 20,
             "interventions": 0} for i, (s, c, k) in enumerate(zip(success, cost, crashed))]
    succ = [r for r in rows if r["success"]]
    return {"episodes": n, "seed_base": SEED_BASE, "per_episode": rows, "metrics": {
        "success_rate": 100.0 * len(succ) / n, "collision_rate": sum(crashed) / n,
        "average_cost": float(np.mean(cost)),
        "average_time": float(np.mean([r["time"] for r in succ])) if succ else None,
        "average_time_to_merge": float(np.mean([r["time_to_merge"] for r in succ])) if succ else None}}


def _sweep(tmp_path, specs: dict) -> tuple[list, dict]:
    """Write ``{(method, seed): {density: report}}`` as a sweep directory; return its runs and reports."""
    for (method, k), by_density in specs.items():
        d = tmp_path / method / f"seed{k}"
        d.mkdir(parents=True)
        (d / "policy.pt").write_bytes(b"weights")
        (d / "config.json").write_text(json.dumps({"method": method, "label": method.upper()}))
        for dens, rep in by_density.items():
            (d / f"eval_{dens}.json").write_text(json.dumps(rep))
    runs = R.discover_runs(tmp_path)
    return runs, R.load_evaluations(runs)


def _n(k_success: int, n: int) -> list[bool]:
    return [True] * k_success + [False] * (n - k_success)


def test_cells_pool_rates_bootstrap_means_and_fall_back_to_episodes(tmp_path):
    rng = np.random.default_rng(0)
    specs = {("sacd-lag-tm", k): {"medium": _report(_n(398 - k, 400), rng.exponential(0.02, 400),
                                                    crashed=_n(k, 400))} for k in range(3)}
    specs[("sacd", 0)] = {"medium": _report(_n(390, 400), np.full(400, 0.1), ttm=6.0)}
    runs, reports = _sweep(tmp_path, specs)
    table = R.results_table(runs, reports, ["medium"])
    assert table["metrics"][-1] == "average_time_to_merge" and table["confidence"] == 0.95
    tm, sacd = (next(r for r in table["methods"] if r["method"] == m) for m in ("sacd-lag-tm", "sacd"))

    sr = tm["cells"]["success_rate"]["medium"]
    assert sr["interval"] == R.WILSON and sr["n_seeds"] == 3 and sr["n_episodes"] == 1200
    assert sr["mean"] == pytest.approx(100 * (398 + 397 + 396) / 1200)  # pooled = mean over seeds here
    assert (sr["lo"], sr["hi"]) == pytest.approx(tuple(100 * v for v in S.wilson_interval(1191, 1200)))
    assert sr["seeds_lo"] <= sr["mean"] <= sr["seeds_hi"]
    col = tm["cells"]["collision_rate"]["medium"]
    assert col["mean"] == pytest.approx(3 / 1200) and (col["lo"], col["hi"]) == S.wilson_interval(3, 1200)

    cost = tm["cells"]["average_cost"]["medium"]
    per_seed = [reports[("sacd-lag-tm", k, "medium")]["metrics"]["average_cost"] for k in range(3)]
    assert cost["interval"] == R.OVER_SEEDS and cost["mean"] == pytest.approx(np.mean(per_seed))
    assert (cost["lo"], cost["hi"]) == S.bootstrap_mean_interval(per_seed)
    ttm = tm["cells"]["average_time_to_merge"]["medium"]
    assert ttm["interval"] == R.OVER_SEEDS and 5.5 < ttm["mean"] < 6.0 and ttm["paper"] is None

    # one seed: the interval is over that seed's episodes (successful ones for the times)
    t1 = sacd["cells"]["average_time_to_merge"]["medium"]
    ep = [r["time_to_merge"] for r in reports[("sacd", 0, "medium")]["per_episode"] if r["success"]]
    assert t1["interval"] == R.OVER_EPISODES and t1["n_episodes"] == 390 and t1["n_seeds"] == 1
    assert (t1["lo"], t1["hi"]) == S.bootstrap_mean_interval(ep) and t1["lo"] < 6.25 < t1["hi"]
    assert sacd["cells"]["average_cost"]["medium"]["lo"] == sacd["cells"]["average_cost"]["medium"]["hi"] == 0.1
    assert "seeds_lo" not in sacd["cells"]["success_rate"]["medium"]
    assert R.results_table(runs, reports, ["medium"]) == table  # the bootstrap is seeded
    with pytest.raises(ValueError, match="confidence=1.5"):
        R.results_table(runs, reports, ["medium"], confidence=1.5)

    rows = S.separability(table, "sacd", "sacd-lag-tm")
    by = {r["metric"]: r for r in rows}
    assert [r["density"] for r in rows] == ["medium"] * len(table["metrics"])
    assert by["average_cost"]["separated"] and by["average_cost"]["lower"] == "sacd-lag-tm"  # 0.1 vs about 0.02
    assert by["average_time_to_merge"]["separated"] and by["average_time_to_merge"]["lower"] == "sacd-lag-tm"
    assert not by["collision_rate"]["separated"] and by["collision_rate"]["lower"] is None  # 0/400 vs 3/1200
    with pytest.raises(ValueError, match="method='ppo'"):
        S.separability(table, "ppo", "sacd")


def test_no_successful_episode_and_one_successful_episode_give_no_time_interval(tmp_path):
    runs, reports = _sweep(tmp_path, {("sacd", 0): {"low": _report(_n(0, 5), [1.0] * 5)},
                                      ("ppo", 0): {"low": _report(_n(1, 5), [1.0] * 5)}})
    table = R.results_table(runs, reports, ["low"])
    cells = {r["method"]: r["cells"] for r in table["methods"]}
    none = cells["sacd"]["average_time"]["low"]
    assert none["mean"] is None and none["n_seeds"] == 0 and none["interval"] is None and not none["paper_outside"]
    one = cells["ppo"]["average_time"]["low"]
    assert one["mean"] == 11.0 and one["lo"] is None and one["interval"] is None
    assert cells["sacd"]["success_rate"]["low"]["lo"] == 0.0  # Wilson of 0/5 starts at 0


def test_paper_outside_on_constructed_reports(tmp_path):
    # the paper's SACD-λ-TM: 99.5 % success at medium, 99.0 % at high; cost 0.02
    specs = {("sacd-lag-tm", k): {"medium": _report(_n(398, 400), np.full(400, 0.02)),
                                  "high": _report(_n(360, 400), np.full(400, 0.0))} for k in range(2)}
    runs, reports = _sweep(tmp_path, specs)
    cells = R.results_table(runs, reports, ["medium", "high"])["methods"][0]["cells"]
    assert cells["success_rate"]["medium"]["paper"] == 99.5 and not cells["success_rate"]["medium"]["paper_outside"]
    assert cells["success_rate"]["high"]["paper_outside"]  # 90 % [88, 92] against 99.0
    assert not cells["average_cost"]["medium"]["paper_outside"] and cells["average_cost"]["high"]["paper_outside"]
    assert not cells["average_time_to_merge"]["high"]["paper_outside"]  # no paper number
    # a printed number stands for everything that rounds to it: 0.02 covers 0.015-0.025
    assert not R._paper_outside(0.02, "average_cost", 0.0, 0.016)
    assert R._paper_outside(0.02, "average_cost", 0.0, 0.014)
    assert R._paper_outside(0.005, "collision_rate", 0.0056, 0.02) and not R._paper_outside(0.005, "collision_rate",
                                                                                           0.0054, 0.02)


def test_markdown_csv_and_the_command(tmp_path, capsys):
    from mergelab.ui import cli

    specs = {("sacd-lag-tm", k): {d: _report(_n(360, 400), np.full(400, 0.0)) for d in ("high", "medium", "low")}
             for k in range(2)}
    specs[("sacd", 0)] = {d: _report(_n(396, 400), np.full(400, 0.3), time=9.0) for d in ("high", "medium", "low")}
    runs, reports = _sweep(tmp_path, specs)
    table = R.results_table(runs, reports)
    md = R.table_markdown(table)
    assert "| SACD-LAG-TM | ours (2 seeds) | 90.0 [87.7, 91.9]* | 90.0 [87.7, 91.9]* |" in md
    assert "| SACD-LAG-TM | paper, Table IV | 99.0 | 99.5 | 99.3 | 0.003 |" in md
    assert "merge s medium" in md and "| 11.87 | 11.46 | 10.96 | — | — | — |" in md
    for text in ("(the pooled rate, equal to the mean over seeds", "bootstrap over seeds (10 000 resamples)", "for SACD (one seed or one run)",
                 "\\* the paper's number lies outside our interval", "match start to goal, not the time to merge",
                 "(start to the first step on the main lane, 5.8 s here)", "2 collisions in 400 episodes", "[0.001, 0.018]",
                 "### What these seeds and episodes can separate",
                 "SACD against SACD-LAG-TM at medium density: separated: success % (SACD-LAG-TM lower), cost "
                 "(SACD-LAG-TM lower), time s (SACD lower); not separated: collision, merge s."):
        assert text in md, text
    assert "±" not in md and "5.8–5.8" not in md  # one value is printed once, not as a range
    rows = list(csv.DictReader(io.StringIO(R.table_csv(table))))
    ours = next(r for r in rows if r["method"] == "sacd-lag-tm" and r["source"] == "ours")
    assert float(ours["success_rate_high_lo"]) == pytest.approx(100 * S.wilson_interval(720, 800)[0])
    assert float(ours["success_rate_high"]) == 90.0 and "success_rate_high_std" not in ours
    assert next(r for r in rows if r["source"] == "Table IV (table:rl)")["average_time_low_lo"] == ""

    assert cli.main(["table", str(tmp_path), "--episodes", "400", "--confidence", "1"]) == 2
    assert "--confidence 1.0" in capsys.readouterr().err and not (tmp_path / "table.json").exists()
    assert cli.main(["table", str(tmp_path), "--episodes", "400", "--jobs", "1", "--confidence", "0.8"]) == 0
    saved = json.loads((tmp_path / "table.json").read_text())
    c80 = saved["methods"][1]["cells"]["success_rate"]["high"]
    c95 = table["methods"][1]["cells"]["success_rate"]["high"]
    assert saved["confidence"] == 0.8 and c95["lo"] < c80["lo"] < c80["hi"] < c95["hi"]
    assert "80 % interval" in capsys.readouterr().out


def test_seeds_to_separate_against_a_direct_search():
    from scipy.stats import t as student_t

    a, b = [5.73, 5.85, 5.68, 5.80], [5.62, 5.77, 5.87]
    sp = np.sqrt((3 * np.var(a, ddof=1) + 2 * np.var(b, ddof=1)) / 5)

    def half(n):
        return student_t.ppf(0.975, 2 * n - 2) * sp * np.sqrt(2 / n)

    for delta in (0.05, 0.10, 0.30):
        n = S.seeds_to_separate(a, b, difference=delta)
        assert half(n) < delta and (n == 2 or half(n - 1) >= delta), (delta, n)
    assert S.seeds_to_separate(a, b, difference=0.05) > S.seeds_to_separate(a, b, difference=0.10)
    assert S.seeds_to_separate(a, b, difference=-0.10) == S.seeds_to_separate(a, b, difference=0.10)
    assert S.seeds_to_separate(a, b) == S.seeds_to_separate(a, b, difference=np.mean(a) - np.mean(b))
    assert S.seeds_to_separate(a, b, difference=0.10, confidence=0.8) < S.seeds_to_separate(a, b, difference=0.10)


def test_seeds_to_separate_paired_none_and_bad_input():
    a = np.array([5.6, 5.9, 5.7, 6.0])
    # the same seeds, shifted alike: the pairing removes the seeds' spread, which the independent reading keeps
    assert S.seeds_to_separate(a + 0.05, a, paired=True) == 2
    assert S.seeds_to_separate(a + 0.05, a) > 20
    noisy = a + np.array([0.1, -0.1, 0.0, 0.05])
    n = S.seeds_to_separate(noisy, a, difference=0.05, paired=True)
    from scipy.stats import t as student_t
    sd = np.std(noisy - a, ddof=1)
    assert student_t.ppf(0.975, n - 1) * sd / np.sqrt(n) < 0.05 <= student_t.ppf(0.975, n - 2) * sd / np.sqrt(n - 1)
    assert S.seeds_to_separate(a, a) is None  # no difference: no number of seeds
    assert S.seeds_to_separate(a, a + 1e-4, most=100) is None  # beyond the search
    for args, kw, match in [(([1.0], [1.0, 2.0]), {}, "two or more"), ((a, a[:3]), {"paired": True}, "as many seeds"),
                            ((a, a), {"most": 1}, "most=1"), ((a, a), {"difference": float("nan")}, "difference=nan"),
                            ((a, a), {"confidence": 1.0}, "confidence")]:
        with pytest.raises(ValueError, match=match):
            S.seeds_to_separate(*args, **kw)
