"""Tests for the intervals (mergelab.core.intervals, through mergestudy.stats), the seed-level tests, Holm's
correction and the power statements of mergestudy.stats, the coverage of the chosen interval on simulated runs,
and the table cells, markers and separability that mergestudy.tables.results_table builds from them, on small
synthetic evaluation reports (no policy is evaluated)."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps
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


def test_cells_are_t_intervals_over_seeds_and_one_seed_falls_back_to_its_episodes(tmp_path):
    rng = np.random.default_rng(0)
    specs = {("sacd-lag-tm", k): {"medium": _report(_n(398 - 3 * k, 400), rng.exponential(0.02 * (1 + k), 400),
                                                    crashed=_n(k, 400))} for k in range(3)}
    specs[("sacd", 0)] = {"medium": _report(_n(390, 400), np.full(400, 0.1), ttm=6.0)}
    runs, reports = _sweep(tmp_path, specs)
    table = R.results_table(runs, reports, ["medium"])
    assert table["metrics"][-1] == "average_time_to_merge" and table["confidence"] == 0.95
    tm, sacd = (next(r for r in table["methods"] if r["method"] == m) for m in ("sacd-lag-tm", "sacd"))

    sr = tm["cells"]["success_rate"]["medium"]
    rates = [100 * (398 - 3 * k) / 400 for k in range(3)]
    assert sr["interval"] == S.OVER_SEEDS and sr["n_seeds"] == 3 and sr["n_episodes"] == 1200
    assert sr["per_seed"] == pytest.approx(rates) and sr["mean"] == pytest.approx(np.mean(rates))
    lo, hi = sps.t.interval(0.95, 2, loc=np.mean(rates), scale=sps.sem(rates))
    assert (sr["lo"], sr["hi"]) == pytest.approx((lo, min(hi, 100.0)))  # the t interval, clipped at 100 %
    col = tm["cells"]["collision_rate"]["medium"]
    assert col["mean"] == pytest.approx(3 / 1200) and col["lo"] == 0.0  # clipped at 0
    assert col["hi"] == pytest.approx(S.seed_interval([0, 1 / 400, 2 / 400])[1])

    cost = tm["cells"]["average_cost"]["medium"]
    per_seed = [reports[("sacd-lag-tm", k, "medium")]["metrics"]["average_cost"] for k in range(3)]
    assert cost["interval"] == R.OVER_SEEDS and cost["mean"] == pytest.approx(np.mean(per_seed))
    assert (cost["lo"], cost["hi"]) == pytest.approx(S.seed_interval(per_seed, bounds=(0, None)))
    ttm = tm["cells"]["average_time_to_merge"]["medium"]
    assert ttm["interval"] == R.OVER_SEEDS and 5.5 < ttm["mean"] < 6.0 and ttm["paper"] is None

    # one seed: no spread over seeds; its episodes' evaluation noise, labelled so
    t1 = sacd["cells"]["average_time_to_merge"]["medium"]
    ep = [r["time_to_merge"] for r in reports[("sacd", 0, "medium")]["per_episode"] if r["success"]]
    assert t1["interval"] == R.OVER_EPISODES and t1["n_episodes"] == 390 and t1["n_seeds"] == 1
    assert (t1["lo"], t1["hi"]) == S.bootstrap_mean_interval(ep) and t1["lo"] < 6.25 < t1["hi"]
    assert t1["episode_sd"] == pytest.approx(np.std(ep, ddof=1))
    s1 = sacd["cells"]["success_rate"]["medium"]
    assert s1["interval"] == R.WILSON and (s1["lo"], s1["hi"]) == pytest.approx(
        tuple(100 * v for v in S.wilson_interval(390, 400)))
    assert sacd["cells"]["average_cost"]["medium"]["lo"] == sacd["cells"]["average_cost"]["medium"]["hi"] == 0.1
    assert R.results_table(runs, reports, ["medium"]) == table  # deterministic
    with pytest.raises(ValueError, match="confidence=1.5"):
        R.results_table(runs, reports, ["medium"], confidence=1.5)

    rows = S.separability(table, "sacd", "sacd-lag-tm")
    by = {r["metric"]: r for r in rows}
    assert [r["density"] for r in rows] == ["medium"] * len(table["metrics"])
    assert by["average_time_to_merge"]["separated"] and by["average_time_to_merge"]["lower"] == "sacd-lag-tm"
    assert not by["collision_rate"]["separated"] and by["collision_rate"]["lower"] is None  # 0/400 vs [0, 0.009]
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
    assert cells["sacd"]["success_rate"]["low"]["lo"] == 0.0  # one run's Wilson interval of 0/5 starts at 0


def test_paper_outside_on_constructed_reports(tmp_path):
    # the paper's SACD-λ-TM: 99.5 % success at medium, 99.0 % at high; cost 0.02
    specs = {("sacd-lag-tm", k): {"medium": _report(_n(398, 400), np.full(400, 0.02)),
                                  "high": _report(_n(360, 400), np.full(400, 0.0))} for k in range(2)}
    runs, reports = _sweep(tmp_path, specs)
    cells = R.results_table(runs, reports, ["medium", "high"])["methods"][0]["cells"]
    assert cells["success_rate"]["medium"]["paper"] == 99.5 and not cells["success_rate"]["medium"]["paper_outside"]
    assert cells["success_rate"]["high"]["paper_outside"]  # two seeds of 90 % against 99.0
    assert not cells["average_cost"]["medium"]["paper_outside"] and cells["average_cost"]["high"]["paper_outside"]
    assert not cells["average_time_to_merge"]["high"]["paper_outside"]  # no paper number
    # a printed number stands for everything that rounds to it: 0.02 covers 0.015-0.025
    assert not R._paper_outside(0.02, "average_cost", 0.0, 0.016)
    assert R._paper_outside(0.02, "average_cost", 0.0, 0.014)
    assert R._paper_outside(0.005, "collision_rate", 0.0056, 0.02) and not R._paper_outside(0.005, "collision_rate",
                                                                                           0.0054, 0.02)


def test_markdown_csv_and_the_command(tmp_path, capsys):
    from mergelab.ui import cli

    specs = {("sacd-lag-tm", k): {d: _report(_n(358 + 4 * k, 400), np.full(400, 0.0)) for d in ("high", "medium", "low")}
             for k in range(2)}
    specs[("sacd", 0)] = {d: _report(_n(396, 400), np.full(400, 0.3), time=9.0) for d in ("high", "medium", "low")}
    runs, reports = _sweep(tmp_path, specs)
    table = R.results_table(runs, reports)
    md = R.table_markdown(table)
    lo, hi = S.seed_interval([89.5, 90.5])  # two seeds: t with one degree of freedom, 12.7 standard errors
    assert f"| SACD-LAG-TM | ours (2 seeds) | 90.0 [{lo:.1f}, {hi:.1f}]* | 90.0 [{lo:.1f}, {hi:.1f}]* |" in md
    assert "| SACD-LAG-TM | paper, Table IV | 99.0 | 99.5 | 99.3 | 0.003 |" in md
    assert "merge s medium" in md and "| 11.87 | 11.46 | 10.96 | — | — | — |" in md
    for text in ("the training seed is the unit of replication", "the Student t 95 % interval over those values",
                 "For SACD (one seed or one run) there is no spread over seeds to measure",
                 "a mean a bootstrap over them (10 000 resamples), its evaluation noise only",
                 "\\* the paper's number lies outside our interval", "match start to goal, not the time to merge",
                 "(start to the first step on the main lane, 5.8 s here)", "2 collisions in 400 episodes", "[0.001, 0.018]",
                 "### What these seeds and episodes can separate",
                 "SACD against SACD-LAG-TM at medium density: separated: success % (SACD-LAG-TM lower), cost "
                 "(SACD-LAG-TM lower), time s (SACD lower); not separated: collision, merge s."):
        assert text in md, text
    assert "±" not in md and "5.8–5.8" not in md  # one value is printed once, not as a range
    rows = list(csv.DictReader(io.StringIO(R.table_csv(table))))
    ours = next(r for r in rows if r["method"] == "sacd-lag-tm" and r["source"] == "ours")
    assert float(ours["success_rate_high_lo"]) == pytest.approx(lo)
    assert float(ours["success_rate_high"]) == 90.0 and "success_rate_high_std" not in ours
    assert next(r for r in rows if r["source"] == "Table IV (table:rl)")["average_time_low_lo"] == ""

    assert cli.main(["table", str(tmp_path), "--episodes", "400", "--confidence", "1"]) == 2
    assert "--confidence 1.0" in capsys.readouterr().err and not (tmp_path / "table.json").exists()
    assert cli.main(["table", str(tmp_path), "--episodes", "400", "--jobs", "1", "--confidence", "0.8"]) == 0
    saved = json.loads((tmp_path / "table.json").read_text())
    c80 = saved["methods"][1]["cells"]["success_rate"]["high"]
    c95 = table["methods"][1]["cells"]["success_rate"]["high"]
    assert saved["confidence"] == 0.8 and c95["lo"] < c80["lo"] < c80["hi"] < c95["hi"]
    assert saved["coverage"] is None  # two seeds: no spread to simulate from
    assert "80 % interval" in capsys.readouterr().out


# ---------------------------------------------------------------- over seeds: intervals
def test_seed_interval_is_scipys_t_interval_clipped_to_its_bounds():
    x = [99.75, 99.25, 100.0, 96.0, 99.5]  # SACD-λ-TM's seeds, success % at medium density
    lo, hi = sps.t.interval(0.95, 4, loc=np.mean(x), scale=sps.sem(x))
    assert S.seed_interval(x) == pytest.approx((lo, hi))
    assert S.seed_interval(x, bounds=(0, 100)) == pytest.approx((lo, 100.0)) and hi > 100
    assert S.seed_interval(x, 0.8)[1] - S.seed_interval(x, 0.8)[0] < hi - lo
    # SACD-λ-M: two of five seeds learn nothing; the interval over seeds says so
    assert S.seed_interval([5.5, 0.0, 98.25, 99.25, 68.0], bounds=(0, 100)) == (0.0, 100.0)
    assert S.seed_interval([0.2, 0.2, 0.2]) == pytest.approx((0.2, 0.2))  # no spread between seeds: a point
    for bad, match in [([1.0], "at least 2"), ([1.0, float("nan")], "finite"), ([[1.0, 2.0]], "at least 2")]:
        with pytest.raises(ValueError, match=match):
            S.seed_interval(bad)
    with pytest.raises(ValueError, match="confidence="):
        S.seed_interval(x, 95)


def test_t_interval_over_columns_matches_seed_interval():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(4, 3))
    mean, lo, hi, n = S.t_interval(x)
    for j in range(3):
        assert (lo[j], hi[j]) == pytest.approx(S.seed_interval(x[:, j])) and mean[j] == pytest.approx(x[:, j].mean())


def test_welch_and_paired_intervals_against_scipy():
    a, b = [5.73, 5.85, 5.68, 5.80], [5.62, 5.77, 5.87]
    diff, lo, hi = S.welch_interval(a, b)
    ci = sps.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert diff == pytest.approx(np.mean(a) - np.mean(b)) and (lo, hi) == pytest.approx((ci.low, ci.high))
    a2, b2 = [5.60, 5.71, 5.64, 5.80], [5.68, 5.75, 5.70, 5.83]
    d, plo, phi = S.paired_interval(a2, b2)
    ci = sps.ttest_rel(a2, b2).confidence_interval(0.95)
    assert d == pytest.approx(np.mean(np.subtract(a2, b2))) and (plo, phi) == pytest.approx((ci.low, ci.high))
    with pytest.raises(ValueError, match="one pair per seed"):
        S.paired_interval(a2, b2[:3])
    with pytest.raises(ValueError, match="at least 2"):
        S.welch_interval([1.0], b)


def test_bootstrap_difference_pairs_the_scenes_and_ignores_uncounted_episodes():
    rng = np.random.default_rng(3)
    scenes = rng.normal(0.0, 1.0, 300)  # each scene's own difficulty, shared by both sides when paired
    a, b = scenes + 0.1, scenes.copy()
    a[::10] = np.nan  # an episode that does not count (a failure's time to merge)
    plo, phi = S.bootstrap_difference_interval(a, b, paired=True, resamples=2000)
    ilo, ihi = S.bootstrap_difference_interval(a, b, paired=False, resamples=2000)
    assert plo < 0.1 < phi and ilo < 0.1 < ihi
    assert phi - plo < 0.4 * (ihi - ilo)  # pairing removes most of the scenes' spread
    assert S.bootstrap_difference_interval(a, b, paired=True, resamples=2000) == (plo, phi)  # seeded
    with pytest.raises(ValueError, match="one pair per scene"):
        S.bootstrap_difference_interval(a, b[:10], paired=True)
    with pytest.raises(ValueError, match="counted value"):
        S.bootstrap_difference_interval([1.0, np.nan], b)


# ---------------------------------------------------------------- over seeds: tests, Holm, power
@pytest.mark.parametrize("alternative", ["greater", "less"])
def test_welch_test_is_scipys_one_sided_welch(alternative):
    a, b = [100.0, 100.0, 100.0, 98.5, 98.5], [99.75, 100.0, 79.75, 100.0, 99.25]
    res = S.welch_test(a, b, alternative)
    ref = sps.ttest_ind(a, b, equal_var=False, alternative=alternative)
    assert (res.p, res.statistic) == pytest.approx((ref.pvalue, ref.statistic))
    assert res.difference == pytest.approx(np.mean(a) - np.mean(b)) and res.test == "welch"
    assert res.df == pytest.approx(ref.df)


def test_welch_test_with_one_run_takes_its_evaluation_noise():
    seeds = [99.75, 99.25, 100.0, 96.0, 99.5]
    rows = np.r_[np.ones(398), np.zeros(2)] * 100  # one run, 398 of 400 episodes
    res = S.welch_test(seeds, [rows.mean()], "less", b_sd=float(rows.std(ddof=1)), b_n=400)
    ref = sps.ttest_ind_from_stats(np.mean(seeds), np.std(seeds, ddof=1), 5, rows.mean(), rows.std(ddof=1), 400,
                                   equal_var=False, alternative="less")
    assert res.p == pytest.approx(ref.pvalue)
    # no spread on either side: decided by the sign of the difference
    assert S.welch_test([1.0, 1.0], [0.0, 0.0]).p == 0.0 and S.welch_test([0.0, 0.0], [1.0, 1.0]).p == 1.0
    assert S.welch_test([1.0, 1.0], [1.0, 1.0]).p == 1.0
    for kw, match in [({"alternative": "two-sided"}, "alternative="), ({"b_sd": 1.0}, "b_n=None")]:
        with pytest.raises(ValueError, match=match):
            S.welch_test(seeds, [1.0], **kw)


@pytest.mark.parametrize("alternative", ["less", "greater"])
def test_paired_test_against_scipys_ttest_rel(alternative):
    a, b = [5.60, 5.71, 5.64, 5.80, 5.66], [5.68, 5.75, 5.70, 5.83, 5.69]
    t = S.paired_test(a, b, alternative)
    ref = sps.ttest_rel(a, b, alternative=alternative)
    assert (t.p, t.statistic, t.df) == pytest.approx((ref.pvalue, ref.statistic, 4))
    assert t.differences == pytest.approx(tuple(np.subtract(a, b))) and t.mean == pytest.approx(np.mean(t.differences))
    ci = sps.ttest_rel(a, b).confidence_interval(0.95)
    assert (t.lo, t.hi) == pytest.approx((ci.low, ci.high))
    one = sps.ttest_rel(a, b, alternative=alternative).confidence_interval(0.95)  # one-sided: one end infinite
    assert t.bound == pytest.approx(one.high if alternative == "less" else one.low)
    assert (t.bound < t.mean) == (alternative == "greater")  # a lower bound for "greater", an upper one for "less"
    if alternative == "less":
        assert t.bound < 0  # every seed merges sooner at a: the upper bound lies below 0
    with pytest.raises(ValueError, match="alternative="):
        S.paired_test(a, b, "two-sided")
    with pytest.raises(ValueError, match="one pair per seed"):
        S.paired_test(a, b[:4])


def test_holm_by_hand():
    # sorted: 0.005, 0.01, 0.03, 0.04 -> times 4, 3, 2, 1 -> 0.02, 0.03, 0.06, 0.04 -> running max 0.02, 0.03, 0.06, 0.06
    adjusted, rejected = S.holm([0.01, 0.04, 0.03, 0.005])
    assert adjusted == pytest.approx([0.03, 0.06, 0.06, 0.02]) and rejected == [True, False, False, True]
    adjusted, rejected = S.holm([0.01, 0.04, 0.03, 0.005], alpha=0.1)
    assert rejected == [True, True, True, True]
    assert S.holm([0.5, 0.9]) == ([1.0, 1.0], [False, False])  # capped at 1
    assert S.holm([0.05]) == ([0.05], [True])  # one test: p itself, rejected at p <= alpha
    assert S.holm([]) == ([], [])
    for bad in ([0.1, float("nan")], [1.5], [-0.1]):
        with pytest.raises(ValueError, match="pvalues="):
            S.holm(bad)


def test_a_confirmatory_pair_of_hypotheses_read_with_paired_tests_and_holm():
    """Two one-sided paired hypotheses on five seeds, H1 'a lower' and H2 'a higher', corrected together:
    Holm over two compares the smaller p with 0.025 and then the larger with 0.05."""
    t90, t10 = [5.60, 5.71, 5.64, 5.80, 5.66], [5.68, 5.75, 5.70, 5.83, 5.69]  # H1: time at 90 % lower
    c90, c10 = [0.031, 0.029, 0.036, 0.030, 0.041], [0.027, 0.030, 0.029, 0.026, 0.033]  # H2: cost at 90 % higher
    h1, h2 = S.paired_test(t90, t10, "less"), S.paired_test(c90, c10, "greater")
    assert h1.p == pytest.approx(sps.ttest_rel(t90, t10, alternative="less").pvalue)
    assert h2.p == pytest.approx(sps.ttest_rel(c90, c10, alternative="greater").pvalue)
    assert h1.bound < 0 < h2.bound and h1.hi < 0 < h2.lo  # both one-sided bounds on the claimed side of 0
    adjusted, rejected = S.holm([h1.p, h2.p])
    small, large = sorted([h1.p, h2.p])
    assert sorted(adjusted) == pytest.approx([2 * small, max(2 * small, large)])
    assert rejected == [a <= 0.05 for a in adjusted]
    # by hand: the smaller p passes 0.025, so the larger is compared with 0.05 ...
    assert S.holm([0.03, 0.02]) == ([0.04, 0.04], [True, True])
    assert S.holm([0.02, 0.06]) == ([0.04, 0.06], [True, False])
    # ... and where the smaller fails 0.025 the larger is not tested at all, however small it is on its own
    assert S.holm([0.026, 0.03]) == ([0.052, 0.052], [False, False])


def test_power_matches_a_simulation_and_the_seeds_for_80_percent():
    rng = np.random.default_rng(4)
    a, b = rng.normal(0.1, 0.1, (20000, 5)), rng.normal(0.0, 0.1, (20000, 5))
    simulated = np.mean(sps.ttest_ind(a, b, axis=1, alternative="greater").pvalue <= 0.05)
    assert S.t_test_power(0.1, 0.1, 5) == pytest.approx(simulated, abs=0.015)
    d = rng.normal(0.1, 0.1, (20000, 4))
    simulated = np.mean(sps.ttest_1samp(d, 0.0, axis=1, alternative="greater").pvalue <= 0.05)
    assert S.t_test_power(0.1, 0.1, 4, paired=True) == pytest.approx(simulated, abs=0.015)
    n = S.seeds_for_power(0.1, 0.1)
    assert S.t_test_power(0.1, 0.1, n) >= 0.8 > S.t_test_power(0.1, 0.1, n - 1)
    assert S.seeds_for_power(0.1, 0.1, paired=True) < n and S.seeds_for_power(0.1, 0.2) > n
    assert S.seeds_for_power(0.001, 1.0, most=100) is None
    assert S.t_test_power(0.1, 0.0, 3) == 1.0
    p = S.power_statement([5.73, 5.85, 5.68], [5.62, 5.77, 5.87], 0.1)
    assert p["seeds"] == 3 and not p["paired"] and p["power"] == pytest.approx(S.t_test_power(0.1, p["sd"], 3))
    assert S.power_statement([1.0], [1.0, 2.0], 0.1) is None
    with pytest.raises(ValueError, match="n=1"):
        S.t_test_power(0.1, 0.1, 1)


# ---------------------------------------------------------------- how well the chosen interval covers
def _tm_medium_rates() -> list[float]:
    """SACD-λ-TM's committed per-seed success rates at medium density (the first 400 episodes, as the table)."""
    root = Path(__file__).resolve().parents[1] / "data" / "results" / "sacd-lag-tm"
    return [float(np.mean([e["success"] for e in json.loads((d / "eval_medium.json").read_text())["per_episode"][:400]]))
            for d in sorted(root.glob("seed*"))]


def test_the_t_interval_over_seeds_covers_far_better_than_pooled_wilson_at_our_spread():
    rates = _tm_medium_rates()
    sd = S.between_seed_sd(rates, 400)
    assert 0.005 < sd < 0.05, sd  # about 1.6 points between seeds beyond the evaluation noise
    cover = {n: S.interval_coverage(float(np.mean(rates)), sd, n, 400) for n in (3, 5)}
    print(f"between-seed SD {100 * sd:.2f} points; coverage at nominal 0.95: " + "; ".join(
        f"{n} seeds: t over seeds {c['t']:.3f}, pooled Wilson {c['wilson']:.3f}" for n, c in cover.items()))
    for c in cover.values():
        assert 0.78 <= c["t"] <= 0.97, c  # skewed seed rates: short of 0.95, but far closer than pooling
        assert c["wilson"] <= 0.6 and c["t"] - c["wilson"] >= 0.25, c
    # a spread between seeds that is symmetric and wide: the t interval reaches its nominal coverage
    assert S.interval_coverage(0.6, 0.1, 5, 400)["t"] == pytest.approx(0.95, abs=0.015)


def test_the_committed_tables_coverage_note_is_recomputed_from_the_records():
    saved = json.loads((Path(__file__).resolve().parents[1] / "data" / "results" / "table.json").read_text())
    rates = _tm_medium_rates()
    check = S.coverage_check(rates, 400)
    assert saved["coverage"]["between_sd"] == pytest.approx(check["between_sd"])
    for n in ("3", "5"):
        assert saved["coverage"]["coverage"][n] == pytest.approx(check["coverage"][int(n)])
    md = (Path(__file__).resolve().parents[1] / "data" / "results" / "table.md").read_text()
    t3, t5 = (f"{100 * check['coverage'][n]['t']:.0f} %" for n in (3, 5))
    assert f"the t interval holds the true mean in {t3} and {t5} of results of 3 and 5 seeds" in md
