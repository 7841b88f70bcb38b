"""Every result-like number typed in the prose of the covered documents is recomputed from ``data/``, a
stated constant checked against its home in code or the paper, or a listed non-result with its reason.

The rule for what a result-like number is, and how a quote covers one, is
:mod:`mergestudy.reports.prose_numbers`'s docstring. The table :data:`QUOTES` holds one entry per piece of
quoted text. To add a number to a document: add a :class:`~mergestudy.reports.prose_numbers.Quote` whose
``text`` is the phrase as typed (it must occur in the prose; white space is squashed), with ``kind="data"``
and ``value`` a function that reads ``data/`` and returns the phrase's numbers in order, and ``fmt`` how
each is printed (``".3f"``, ``".1f"``, ...). For example, a sentence of the dial-time section of
a sentence of docs/results.md quoting the exploratory dial's within-seed range is covered by::

    Quote(RESULTS_MD, "the sooner, by 0.051–0.065 s", value=lambda: _within_seed_sooner(), fmt=".3f")

where ``_within_seed_sooner`` reads the dial report's per-seed times and returns ``[smallest, largest]``.
A number that no file under ``data/`` or no code states has no place in the prose: commit the output it
comes from, or write the prose without it.
"""

from __future__ import annotations

import functools
import glob
import json
import math
import re
import statistics
from functools import lru_cache
from pathlib import Path

import pytest
import torch

import mergelab
from mergestudy.reports import prose_numbers as P
from mergestudy.reports.prose_numbers import Quote

ROOT = Path(mergelab.__file__).resolve().parents[1]
DATA = ROOT / "data"
RESULTS_MD = "docs/results.md"

L01, L02, L03, L04, L05, L06, L07 = (
    "lessons/01_merge_as_cmdp.ipynb", "lessons/02_fuzzy_cost_limits.ipynb", "lessons/03_bicycle_mpc.ipynb",
    "lessons/04_measuring_policies.ipynb", "lessons/05_action_shield.ipynb", "lessons/06_lagrangian_sacd.ipynb",
    "lessons/07_baselines_and_ablations.ipynb")
L08 = "lessons/08_human_aligned_merging.ipynb"
DATA_MD = "data/README.md"
MODELLING_MD = "docs/modelling.md"
COVERED = (RESULTS_MD, L01, L02, L03, L04, L05, L06, L07, L08, DATA_MD, MODELLING_MD)
"""The documents the test holds to the rule (paths from the repository's root)."""


# ---------------------------------------------------------------- readers of data/
@lru_cache(maxsize=None)
def _json(path: str) -> dict:
    return json.loads((DATA / path).read_text(encoding="utf-8"))


def _row(method: str) -> dict:
    return next(r for r in _json("results/table.json")["methods"] if r["method"] == method)


def _cell(method: str, metric: str, density: str, keys=("mean", "lo", "hi")):
    c = _row(method)["cells"][metric][density]
    return [c[k] for k in keys] if not isinstance(keys, str) else c[keys]


def _claim(cid: str) -> dict:
    return next(c for c in _json("results/claims.json")["claims"] if c["id"] == cid)


def _sigma(sigma: float) -> dict:
    return next(r for r in _json("sensitivity/sigma.json")["rows"] if r["sigma"] == sigma)


def _gen(train: str) -> dict:
    return next(r for r in _json("generalisation/generalisation.json")["rows"] if r["train"] == train)


def _eta(variant: str, eta: float) -> dict:
    v = next(v for v in _json("sensitivity/eta.json")["variants"] if v["variant"] == variant)
    return next(r for r in v["rows"] if r["eta"] == eta)


def _eta_goal(variant: str) -> dict:
    return next(g for g in _json("sensitivity/eta.json")["goals"] if g["variant"] == variant)


ETAS = (0.001, 0.01, 0.05, 0.1)


def _level(path: str, kind: str, risk: int) -> dict:
    return next(lv for lv in _json(path)["kinds"][kind]["levels"] if lv["risk"] == risk)


def _diff(path: str, kind: str, name: str, keys=("mean", "lo", "hi")):
    d = _json(path)["kinds"][kind]["differences"][name]
    return [d[k] for k in keys] if not isinstance(keys, str) else d[keys]


def _eval(path: str) -> dict:
    """The metrics of one committed evaluation."""
    return _json(path)["metrics"]


@lru_cache(maxsize=None)
def _pilot_dial(root: str, group: str) -> dict:
    """The dial table of a pilot's runs, from their cached evaluations (nothing is evaluated)."""
    from mergestudy.studies.risk_dial import dial_table
    return dial_table(DATA / root, group=group)


def _last_lambda(run: str) -> float:
    import csv
    with open(DATA / run / "log.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return float(rows[-1]["lambda"])


def _const(module: str, name: str):
    """A constant's value from its home in code."""
    import importlib
    return getattr(importlib.import_module(module), name)


def _cautious_limit() -> float:
    """The cautious user's (risk 10 %) mean cost limit over the dial's medium-density evaluation scenes, from
    each episode's recorded density rho (mergelab.core.fuzzy.cost_limit)."""
    from mergelab.core.fuzzy import cost_limit
    rhos = [e["rho"] for f in sorted(glob.glob(str(DATA / "dial" / "risk10" / "seed*" / "eval_medium.json")))
            for e in json.loads(Path(f).read_text())["per_episode"]]
    return statistics.fmean(float(cost_limit(r, 10.0)) for r in rhos)


def _pct(x: float) -> str:
    """A rate as typed where a whole number stays whole (``100``, ``97``) and a part keeps its digits."""
    return f"{x:g}"


def _p(p: float) -> str:
    """A p-value as the reports print it: two significant digits, or ``0.0001`` for a bound below it."""
    return "0.0001" if p < 1e-4 else f"{p:.2g}"


# ---------------------------------------------------------------- docs/results.md
def _sigma_spread():
    """SD over seeds of the final training return at σ = 10 and 5, their variance ratio and its F interval."""
    from scipy import stats
    a = _sigma(10.0)["return"]["per_seed"]
    b = _sigma(5.0)["return"]["per_seed"]
    ratio = statistics.variance(a) / statistics.variance(b)
    lo = ratio / stats.f.ppf(0.975, len(a) - 1, len(b) - 1)
    hi = ratio / stats.f.ppf(0.025, len(a) - 1, len(b) - 1)
    return [statistics.stdev(a), statistics.stdev(b), ratio, lo, hi, _claim("sigma-spread-sigma10")["p"]]


def _gen_points_below():
    """How far trained-at-high's mean success lies below trained-at-medium's, smallest and largest."""
    med = _row("sacd-lag-tm")["cells"]["success_rate"]
    gaps = [med[d]["mean"] - _gen("high")["cells"][d]["mean"] for d in ("low", "medium", "high")]
    return [min(gaps), max(gaps)]


def _gen_grid_p():
    ps = [c["p"] for c in _json("results/claims.json")["claims"]
          if c["id"].startswith("gen-") and c["p"] is not None]
    return [min(ps), max(ps)]


def _sigma10_below():
    """How far σ = 10's mean success lies below σ = 5's, smallest and largest: the difference of the means as
    sigma.md prints them (one decimal), so that a reader can check it on the table."""
    s5, s10 = _sigma(5.0)["success"], _sigma(10.0)["success"]
    gaps = [round(s5[d]["mean"], 1) - round(s10[d]["mean"], 1) for d in ("low", "medium", "high")]
    return [min(gaps), max(gaps)]


def _sigma10_others():
    vals = [v for k, s in _sigma(10.0)["per_seed_success"].items() if k not in ("0", "2") for v in s.values()]
    return [min(vals), max(vals)]


DT, TT = "dial-tight/dial.json", "dial-time/dial-tight/dial.json"
"""The dial trained with ``c_h``, and with ``c_h`` and a price on time."""
NO_SHIELD = ("dueling-dqn", "sacd", "ppo", "sacd-lag")
"""The table's learned methods without a shield."""


def _levels(path: str, kind: str, metric: str, key="mean"):
    return [_level(path, kind, r)[metric][key] for r in (10, 50, 90)]


def _frontier(path: str = "dial-tight/frontier.json"):
    return _json(path)["rows"]


def _frontier_span(path: str = "dial-tight/frontier.json") -> float:
    t = [r["time_to_merge_s"] for r in _frontier(path)]
    return max(t) - min(t)


def _sooner_without_shield():
    """How much sooner the methods without a shield merge than SACD-λ-TM, smallest and largest over densities."""
    gaps = [_cell("sacd-lag-tm", "average_time_to_merge", d, "mean") - _cell(m, "average_time_to_merge", d, "mean")
            for m in NO_SHIELD for d in ("high", "medium", "low")]
    return [min(gaps), max(gaps)]


def _replacements_range(group: str = "dial"):
    """The fewest and most shield replacements per episode of any dial evaluation at medium density."""
    vals = [_json(str(Path(f).relative_to(DATA)))["metrics"]["interventions_per_episode"]
            for f in glob.glob(str(DATA / group / "*" / "seed*" / "eval*medium.json"))]
    return [min(vals), max(vals)]


def _frontier_seeds():
    """Seeds per level at which the per-level dial's test detects the gap driver's whole frontier with 80 %."""
    from mergestudy.stats import seeds_for_power
    pw = _diff(DT, "per-level", "time_to_merge", "power")
    return seeds_for_power(round(_frontier_span(), 2), pw["sd"])


def _spread(path: str, kind: str, risk: int, metric: str = "time_to_merge"):
    v = _level(path, kind, risk)[metric]["per_seed"]
    return [max(v) - min(v), risk, min(v), max(v)]


def _cost_anatomy_range():
    """The share of each table method's summed cost that its failed episodes carry (pooled over its seeds),
    smallest and largest, and the smallest share of successful episodes that cost exactly 0, in %."""
    from mergestudy.studies.dial_scenes import cost_anatomy
    shares, zero = [], []
    for r in _json("results/table.json")["methods"]:
        files = sorted(glob.glob(str(DATA / "results" / r["method"] / "seed*" / "eval_medium.json")))
        files = files or [str(DATA / "results" / r["method"] / "eval_medium.json")]  # a single run
        rows = [e for f in files for e in json.loads(Path(f).read_text())["per_episode"][:r["episodes"][0]]]
        a = cost_anatomy(rows)
        if a["from_failed"] is not None:
            shares.append(100 * a["from_failed"])
        zero.append(100 * (1 - a["success_cost_positive"]))
    return [min(zero), min(shares), max(shares)]


def _eta_power(variant: str):
    """The power, in %, of the one-sided test of η = 0.001 against 0.1 for a cost difference of 0.005, and the
    seeds per limit for 80 % (mergestudy.stats.power_statement, as eta.md states it)."""
    from mergestudy.stats import power_statement
    pw = power_statement(_eta(variant, 0.001)["cost"]["per_seed"], _eta(variant, 0.1)["cost"]["per_seed"], 0.005)
    return [100 * pw["power"], pw["seeds_for_80"]]


def _eta_p(variant: str) -> float:
    from mergestudy.stats import welch_test
    return welch_test(_eta(variant, 0.1)["cost"]["per_seed"], _eta(variant, 0.001)["cost"]["per_seed"]).p


def _pilot_eval(eta: str, file: str = "eval_medium.json") -> dict:
    return _eval(f"binding-pilot/eta{eta}/{file}")


def _all_near(values, digits: int):
    """The values' common rounding to ``digits`` decimals, or the list of them where they differ."""
    r = {round(v, digits) for v in values}
    return r.pop() if len(r) == 1 else sorted(r)


def _geometry(name: str) -> float:
    return getattr(_const("mergelab.sim.env", "Geometry")(), name)


def _env(name: str):
    return _const("mergelab.sim.env", "OnRampMergeEnv").default_config()[name]


def _toy(name: str) -> float:
    return getattr(_const("mergelab.core.cmdp.examples", "MergeToyConfig")(), name)


def _toy_lp_forcing() -> float:
    """The share of the time the toy CMDP's optimal (LP) policy merges in ``zone_no_gap``, in %."""
    from mergelab.core.cmdp.examples import merge_toy_cmdp
    from mergelab.core.cmdp.solvers import solve_lp
    c = merge_toy_cmdp()
    pi = solve_lp(c).policy
    return 100 * pi[c.state_names.index("zone_no_gap"), c.action_names.index("merge")]


def _fuzzy_sets(variable: str):
    v = _const("mergelab.core.fuzzy", variable)
    return [v.low, v.high, *(p for fs in v.sets for p in fs.params)]


def _strengths(density=0.57, risk=45):
    f = _const("mergelab.core.fuzzy", "firing_strengths")(density, risk)
    return [float(f[k]) for k in ("small", "medium", "large")]


@lru_cache(maxsize=None)
def _wiggles():
    """The paper's fuzzy surface (mergelab.core.fuzzy.surface, 101 x 101): the risk bounds of the bands where η
    rises with density, and the largest climb back along density and fall back along risk."""
    import numpy as np
    from mergelab.core import fuzzy
    rho, r, eta = fuzzy.surface()
    up = fuzzy.monotonicity_violations(rho, r, eta)["density_up"]
    band = lambda lo, hi: up[(up[:, 0] > lo) & (up[:, 0] < hi), 1]  # noqa: E731
    rebound = float((eta - np.minimum.accumulate(eta, axis=0)).max())
    drop = float((np.maximum.accumulate(eta, axis=1) - eta).max())
    return band(0.6, 0.7).min(), band(0.8, 0.9).max(), rebound, drop, fuzzy.ETA.high - fuzzy.ETA.low


def _large_dip() -> float:
    """The strength of the "large" output of an aggressive user at density 0.6: max(mu_low, mu_medium)."""
    m = _const("mergelab.core.fuzzy", "memberships")(0.6, 90.0)["density"]
    return max(float(m["low"]), float(m["medium"]))


def _paper(method: str, metric: str, density: str) -> float:
    return _const("mergestudy.paper.tables", "paper_row")(method).values[metric][density]


def _tens(x: float) -> str:
    """A value rounded to the nearest ten, as "about 60 %" types it."""
    return f"{round(x, -1):.0f}"


def _cfg_wall(run: str, key: str = "wall_time") -> float:
    """A committed run's training (``wall_time``) or evaluation-during-training (``eval_wall_time``) seconds."""
    return _json(f"{run}/config.json")[key]


def _log_last(run: str, column: str) -> float:
    import csv
    with open(DATA / run / "log.csv", newline="") as f:
        return float(list(csv.DictReader(f))[-1][column])


def _eval_walls(pattern: str):
    """The smallest and largest ``wall_time_s`` of the evaluation files matching ``pattern`` under data/."""
    w = [json.loads(Path(f).read_text())["wall_time_s"] for f in glob.glob(str(DATA / pattern))]
    return [min(w), max(w)]


def _cfg_walls(pattern: str, key: str = "wall_time"):
    w = [json.loads(Path(f).read_text())[key] for f in glob.glob(str(DATA / pattern / "config.json"))]
    return [min(w), max(w)]


def _campaign_core_hours():
    """The committed campaign runs' core-hours (mergestudy.experiments.campaign_plan.core_seconds over every run
    with a done.json, the look-ahead pilot excluded: it is not at a path of the preset), the core-seconds of the two
    dial runs that trained four to two cores, and half of theirs, in hours (what the total overstates)."""
    from mergestudy.experiments.campaign_plan import core_seconds
    runs = sorted({Path(f).parent for f in glob.glob(str(DATA / "**" / "done.json"), recursive=True)}
                  - {DATA / "dial-lookahead-pilot" / "shield-only-risk90"})
    total = sum(sum(core_seconds(r)) for r in runs)
    two = [sum(core_seconds(DATA / r)) for r in ("dial/risk10/seed1", "dial/risk50/seed0")]
    return [total / 3600, min(two), max(two), sum(two) / 2 / 3600, len(runs)]


def _hundreds(x: float) -> str:
    return f"{round(x, -2):.0f}"


def _steps_to_row_compute():
    """The steps-to-row set: runs, mean training + evaluation-during-training core-hours per run, the number of
    400-episode final evaluations, their mean wall time (the high and low files; medium's was replaced by 2000
    episodes) and the total core-hours."""
    runs = [f"results/sacd-lag-tm/seed{k}" for k in range(5)]
    train = [_cfg_wall(r) + _cfg_wall(r, "eval_wall_time") for r in runs]
    w = [json.loads(Path(f).read_text())["wall_time_s"]
         for f in glob.glob(str(DATA / "results" / "sacd-lag-tm" / "seed*" / "eval_[hl]*.json"))]
    n = 3 * len(runs)
    return [len(runs), statistics.fmean(train) / 3600, n, statistics.fmean(w),
            (sum(train) + n * statistics.fmean(w)) / 3600]


def _row_steps():
    """Per seed of SACD-λ-TM, the first evaluation during training at the paper's medium row (success ≥ 95 %,
    collision ≤ 0.01, cost ≤ 0.05) and the training wall time at that step: log.csv's first row at or past it."""
    import csv
    out = []
    for k in range(5):
        run = DATA / "results" / "sacd-lag-tm" / f"seed{k}"
        with open(run / "eval_log.csv", newline="") as f:
            row = next(r for r in csv.DictReader(f) if float(r["success_rate"]) >= 95
                       and float(r["collision_rate"]) <= 0.01 and float(r["average_cost"]) <= 0.05)
        with open(run / "log.csv", newline="") as f:
            log = next(r for r in csv.DictReader(f) if float(r["env_steps"]) >= float(row["env_steps"]))
        out += [k, int(float(row["env_steps"])), float(log["wall_time"])]
    return out


def _cost(name: str) -> float:
    return getattr(_const("mergelab.core.costs", "CostParams")(), name)


def _reward(name: str) -> float:
    return getattr(_const("mergelab.core.costs", "RewardParams")(), name)


def _sigma_s() -> float:
    return 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt


def _net_pull() -> float:
    """What one decision's delay costs in the paper's reward, (r_s + r_g)(1 - γ), less the speed reward it earns."""
    gamma = _const("mergelab.agents.sacd_config", "SACDConfig")().gamma
    return (_reward("merge_reward") + _reward("goal_reward")) * (1 - gamma) - _reward("speed_bonus")


def _gap_jitter_range():
    """The range mergelab.sim.env_config accepts for gap_jitter: 0 is accepted and 0.9 is, 0.91 is not."""
    from mergelab.sim import env_config
    src = Path(env_config.__file__).read_text()
    lo, hi = re.search(r'_number\("gap_jitter", cfg\["gap_jitter"\], ([\d.]+), ([\d.]+)\)', src).groups()
    return [float(lo), float(hi)]


def _medium_limits():
    """The fuzzy cost limits over SACD-λ-TM's medium evaluation scenes (their recorded rho), for risk 10 to 90 %:
    the smallest and the largest, and the neutral user's mean."""
    from mergelab.core.fuzzy import cost_limit
    rhos = [e["rho"] for f in sorted(glob.glob(str(DATA / "results" / "sacd-lag-tm" / "seed*" / "eval_medium.json")))
            for e in json.loads(Path(f).read_text())["per_episode"][:400]]
    lims = {r: [float(cost_limit(x, r)) for x in rhos] for r in (10, 50, 90)}
    return [min(lims[10]), max(lims[90]), statistics.fmean(lims[50])]


def _final_lambdas():
    return [_last_lambda(f"results/sacd-lag-tm/seed{k}") for k in range(5)]


def _paper_times():
    """The paper's average-time column over its Tables IV and VI (the learned methods), smallest and largest."""
    from mergestudy.paper.tables import PAPER_TABLES
    t = [v for label in ("table:rl", "table:ablations") for r in PAPER_TABLES[label].rows
         for v in r.values["average_time"].values() if v is not None]
    return [min(t), max(t)]


def _price_sooner():
    """How much sooner the price on time makes each level merge than the dial with c_h alone, smallest and largest:
    differences of the means as the two dial.md reports print them (two decimals)."""
    d = [round(a, 2) - round(b, 2) for kind in ("per-level", "conditioned")
         for a, b in zip(_levels(DT, kind, "time_to_merge"), _levels(TT, kind, "time_to_merge"))]
    return [min(d), max(d)]


QUOTES: list[Quote] = [
    # -- introduction and the results table
    Quote(RESULTS_MD, "[95 % interval]", "non-result", reason="the confidence of every interval, a setting"),
    Quote(RESULTS_MD, "95 % interval", "non-result", reason="the confidence of every interval, a setting"),
    Quote(RESULTS_MD, "success at medium density is 54.2 [0.0, 100.0]",
          value=lambda: _cell("sacd-lag-m", "success_rate", "medium"), fmt=".1f"),
    Quote(RESULTS_MD, "(p ≤ 0.05)", "constant", value=lambda: _const("mergestudy.stats", "ALPHA"),
          fmt="g", reason="the level of every test, mergestudy.stats.ALPHA"),
    # -- σ
    Quote(RESULTS_MD, "is 1.52 at σ = 10 against 0.08 at σ = 5 (variance ratio 353, F interval [37, 3395], one-sided "
          "F test p < 0.0001)", value=lambda: [_sigma_spread()[0], 10, _sigma_spread()[1], 5, *_sigma_spread()[2:]],
          fmt=[".2f", "d", ".2f", "d", ".0f", ".0f", ".0f", _p]),
    Quote(RESULTS_MD, "(0.016 against 0.041, p = 0.0011)",
          value=lambda: [_sigma(5.0)["cost"]["mean"], _sigma(1.0)["cost"]["mean"], _claim("sigma-best-cost-sigma1")["p"]],
          fmt=[".3f", ".3f", ".2g"]),
    Quote(RESULTS_MD, "(0.008 against 0.011)",
          value=lambda: [_sigma(1.0)["eval_cost"]["mean"], _sigma(5.0)["eval_cost"]["mean"]], fmt=".3f"),
    Quote(RESULTS_MD, "(94.9 against 93.0 %, p = 0.041)",
          value=lambda: [_sigma(10.0)["speed"]["mean"], _sigma(5.0)["speed"]["mean"], _claim("sigma-faster-sigma10")["p"]],
          fmt=[".1f", ".1f", ".2g"]),
    Quote(RESULTS_MD, "(82.0 and 83.8 %)",
          value=lambda: sorted(_sigma(1.0)["speed"]["per_seed"])[:2], fmt=".1f"),
    Quote(RESULTS_MD, "are 1.9 to 2.8 points below", value=_sigma10_below, fmt=".1f"),
    Quote(RESULTS_MD, "(σ = 10's intervals reach 100 %)",
          value=lambda: [10, max(_sigma(10.0)["success"][d]["hi"] for d in ("low", "medium", "high"))], fmt=["d", _pct]),
    Quote(RESULTS_MD, "Seed 0 succeeds in 88.5 % of high-density scenes and seed 2 in 84.0 % of low-density scenes",
          value=lambda: [0, _sigma(10.0)["per_seed_success"]["0"]["high"], 2, _sigma(10.0)["per_seed_success"]["2"]["low"]],
          fmt=["d", ".1f", "d", ".1f"]),
    Quote(RESULTS_MD, "reach 99.0 to 100 % everywhere", value=_sigma10_others, fmt=[".1f", _pct]),
    Quote(RESULTS_MD, "do not reach the goal in 30 s", "constant",
          value=lambda: _const("mergestudy.studies.sigma_and_generalisation", "episode_duration")(), fmt=".0f", reason="the episode's length, the environment's default"),
    Quote(RESULTS_MD, "with 42.1 shield replacements",
          value=lambda: _sigma(10.0)["failures"]["kinds"]["timeout"]["replacements"], fmt=".1f"),
    Quote(RESULTS_MD, "an episode cost of 0.5 or more", "constant",
          value=lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"), fmt="g",
          reason="§VII-D's failure threshold on an episode's cost"),
    Quote(RESULTS_MD, "with 1.9 replacements each, fewer than a successful episode's 4.2. Only 17 of σ = 10's 188",
          value=lambda: [_sigma(10.0)["failures"]["kinds"]["cost"]["replacements"],
                         _sigma(10.0)["failures"]["success_replacements"],
                         _sigma(10.0)["failures"]["kinds"]["crash"]["count"], 10, _sigma(10.0)["failures"]["failures"]],
          fmt=[".1f", ".1f", "d", "d", "d"]),
    # -- generalisation
    Quote(RESULTS_MD, "does best at low (99.4 %, the paper's 99.5 % inside our interval)",
          value=lambda: [_gen("low")["cells"]["low"]["mean"],
                         _const("mergestudy.claims.study_claims", "GEN_LOW_PAPER")],
          fmt=".1f"),
    Quote(RESULTS_MD, "trained at high is 2.5 to 7.2 points below", value=_gen_points_below, fmt=".1f"),
    Quote(RESULTS_MD, "0.14 to 0.78)", value=_gen_grid_p, fmt=".2f"),
    Quote(RESULTS_MD, "seed 2 crashes in 107 of 400 high-density scenes (69.75 % success); the other two seeds reach "
          "94.25 and 97 %",
          value=lambda: [2, _gen("low")["failures"]["high"]["kinds"]["crash"]["by_seed"]["2"],
                         _gen("low")["failures"]["high"]["episodes"] // len(_gen("low")["seeds"]),
                         _gen("low")["per_seed"]["2"]["high"], _gen("low")["per_seed"]["0"]["high"],
                         _gen("low")["per_seed"]["1"]["high"]], fmt=["d", "d", "d", ".2f", ".2f", _pct]),
    Quote(RESULTS_MD, "seed 1 times out in 87 of 400 high-density scenes (76.75 % success)",
          value=lambda: [1, _gen("high")["failures"]["high"]["kinds"]["timeout"]["by_seed"]["1"],
                         _gen("high")["failures"]["high"]["episodes"] // len(_gen("high")["seeds"]),
                         _gen("high")["per_seed"]["1"]["high"]], fmt=["d", "d", "d", ".2f"]),
    Quote(RESULTS_MD, "seeds 0 and 2 reach 99.75 and 100 %",
          value=lambda: [0, 2, _gen("high")["per_seed"]["0"]["high"], _gen("high")["per_seed"]["2"]["high"]],
          fmt=["d", "d", ".2f", _pct]),
    # -- why the dial moves so little behind the shield
    Quote(RESULTS_MD, "(0.011 [0.000, 0.026] at medium density",
          value=lambda: _cell("sacd-lag-tm", "average_cost", "medium"), fmt=".3f"),
    Quote(RESULTS_MD, "the cautious user's mean limit there is 0.028", value=_cautious_limit, fmt=".3f"),
    Quote(RESULTS_MD, "(0.3 to 10.4 replacements per episode)", value=_replacements_range, fmt=".1f"),
    Quote(RESULTS_MD, "merge 0.2–0.4 s sooner", value=_sooner_without_shield, fmt=".1f"),
    Quote(RESULTS_MD, "0.011 [0.007, 0.016] at risk 10 % against 0.020 [0.013, 0.027] at 90 %, but not the "
          "time to merge (5.50 against 5.49 s)",
          value=lambda: [*(_pilot_dial("dial-noshield-pilot", "dial")["kinds"]["per-level"]["levels"][0]["cost"][k]
                           for k in ("mean", "lo", "hi")), 10,
                         *(_pilot_dial("dial-noshield-pilot", "dial")["kinds"]["per-level"]["levels"][2]["cost"][k]
                           for k in ("mean", "lo", "hi")), 90,
                         _pilot_dial("dial-noshield-pilot", "dial")["kinds"]["per-level"]["levels"][0]["time_to_merge"]["mean"],
                         _pilot_dial("dial-noshield-pilot", "dial")["kinds"]["per-level"]["levels"][2]["time_to_merge"]["mean"]],
          fmt=[".3f"] * 3 + ["d"] + [".3f"] * 3 + ["d", ".2f", ".2f"]),
    Quote(RESULTS_MD, "more than 95 % of successful episodes cost exactly 0, so the average cost mostly counts "
          "failures (the failed episodes carry 73–100 %",
          value=lambda: [95 if _cost_anatomy_range()[0] > 95 else _cost_anatomy_range()[0], 0,
                         *_cost_anatomy_range()[1:]], fmt=["g", "d", ".0f", ".0f"]),
    # -- a cost that grades the merge
    Quote(RESULTS_MD, "at most 0.1, once, when the merge completes, falling to 0 at 1 s of time headway", "constant",
          value=lambda: [_const("mergelab.core.costs", "TIGHT_MERGE_ON")["tight_merge"], 0,
                         _const("mergelab.core.costs", "TIGHT_MERGE_ON")["merge_headway"]], fmt="g",
          reason="the tight-merge term's weight and headway, mergelab.core.costs.TIGHT_MERGE_ON"),
    Quote(RESULTS_MD, "aligned to 1, 4 and 10 m it costs 0.010, 0.017 and 0.041 and merges in 5.42, 5.33 and 5.26 s, "
          "while the paper's cost reads 0.000, 0.000 and 0.003 (300 medium scenes each",
          value=lambda: [*(r["align_tolerance_m"] for r in _frontier()), *(r["cost_with_c_h"] for r in _frontier()),
                         *(r["time_to_merge_s"] for r in _frontier()), *(r["paper_cost"] for r in _frontier()),
                         _frontier()[0]["episodes"]], fmt=["g"] * 3 + [".3f"] * 3 + [".2f"] * 3 + [".3f"] * 3 + ["d"]),
    Quote(RESULTS_MD, "risk 10 % against 90 % costs 0.032 against 0.037 (difference −0.005 [−0.010, 0.000]) and merges "
          "in 5.73 against 5.62 s (difference −0.10 [−0.18, −0.03] s",
          value=lambda: [10, 90, *(_pilot_dial("dial-tight-pilot", "dial-tight")["kinds"]["per-level"]["levels"][i]
                                   ["cost"]["mean"] for i in (0, 2)),
                         *(_pilot_dial("dial-tight-pilot", "dial-tight")["kinds"]["per-level"]["differences"]["cost"][k]
                           for k in ("mean", "lo", "hi")),
                         *(_pilot_dial("dial-tight-pilot", "dial-tight")["kinds"]["per-level"]["levels"][i]
                           ["time_to_merge"]["mean"] for i in (0, 2)),
                         *(_pilot_dial("dial-tight-pilot", "dial-tight")["kinds"]["per-level"]["differences"]
                           ["time_to_merge"][k] for k in ("mean", "lo", "hi"))],
          fmt=["d", "d"] + [".3f"] * 5 + [".2f"] * 5),
    Quote(RESULTS_MD, "Per-level policies cost 0.029, 0.029 and 0.036 at risk 10, 50 and 90 % (10 against 90: −0.006 "
          "[−0.012, −0.001], Welch's one-sided p = 0.013) and merge in 5.75, 5.78 and 5.75 s (difference 0.00 [−0.25, "
          "0.26] s); the risk-conditioned policy costs 0.030, 0.033 and 0.037 (−0.007 [−0.019, 0.005], paired by seed, "
          "p = 0.065) and merges in 5.78, 5.76 and 5.75 s (−0.02 [−0.26, 0.21] s); success is 99.0 %",
          value=lambda: [*_levels(DT, "per-level", "cost"), 10, 50, 90, 10, 90, *_diff(DT, "per-level", "cost"),
                         _diff(DT, "per-level", "cost", "p"), *_levels(DT, "per-level", "time_to_merge"),
                         *_diff(DT, "per-level", "time_to_merge"), *_levels(DT, "conditioned", "cost"),
                         *_diff(DT, "conditioned", "cost"), _diff(DT, "conditioned", "cost", "p"),
                         *_levels(DT, "conditioned", "time_to_merge"), *_diff(DT, "conditioned", "time_to_merge"),
                         min(_levels(DT, "per-level", "success") + _levels(DT, "conditioned", "success"))],
          fmt=[".3f"] * 3 + ["d"] * 5 + [".3f"] * 4 + [".2f"] * 6 + [".3f"] * 7 + [".2f"] * 6 + [".1f"]),
    Quote(RESULTS_MD, "(by 0.002, 0.012 and 0.007)",
          value=lambda: [-x for x in _diff(DT, "conditioned", "cost", "per_seed")], fmt=".3f"),
    Quote(RESULTS_MD, "up to 0.34 s apart (risk 50 %: 5.64 to 5.98 s)",
          value=lambda: _spread(DT, "per-level", 50), fmt=[".2f", "d", ".2f", ".2f"]),
    Quote(RESULTS_MD, "Take 0.1 s as the smallest difference",
          value=lambda: _diff(DT, "per-level", "time_to_merge", "power")["effect"], fmt="g"),
    Quote(RESULTS_MD, "a power of 24 % to detect it for the per-level policies and 34 % for the conditioned policy "
          "(paired), and about 16 seeds per level, or 8 paired seeds, would give 80 %",
          value=lambda: [100 * _diff(DT, "per-level", "time_to_merge", "power")["power"],
                         100 * _diff(DT, "conditioned", "time_to_merge", "power")["power"],
                         _diff(DT, "per-level", "time_to_merge", "power")["seeds_for_80"],
                         _diff(DT, "conditioned", "time_to_merge", "power")["seeds_for_80"], 80], fmt=".0f"),
    Quote(RESULTS_MD, "whole 0.16 s frontier would be detected with 80 % power by 7 seeds per level",
          value=lambda: [_frontier_span(), 80, _frontier_seeds()], fmt=[".2f", "d", "d"]),
    Quote(RESULTS_MD, "the means the three seeds give, 0.00 and −0.02 s",
          value=lambda: [_diff(DT, "per-level", "time_to_merge", "mean"), _diff(DT, "conditioned", "time_to_merge", "mean")],
          fmt=".2f"),
    # -- a price on time (the exploratory dial-time runs), and gaps that differ within a scene
    Quote(RESULTS_MD, "merge in 5.69, 5.61 and 5.63 s at risk 10, 50 and 90 % (10 against 90: −0.06 [−0.22, 0.11] s, "
          "p = 0.20; for a true 0.1 s the test on three seeds per level has a power of 40 %, and about 8 seeds per "
          "level would give 80 %), the risk-conditioned one in 5.64, 5.64 and 5.65 s (+0.01 [−0.09, 0.10] s, paired)",
          value=lambda: [*_levels(TT, "per-level", "time_to_merge"), 10, 50, 90, 10, 90,
                         *_diff(TT, "per-level", "time_to_merge"), _diff(TT, "per-level", "time_to_merge", "p"),
                         _diff(TT, "per-level", "time_to_merge", "power")["effect"],
                         100 * _diff(TT, "per-level", "time_to_merge", "power")["power"],
                         _diff(TT, "per-level", "time_to_merge", "power")["seeds_for_80"], 80,
                         *_levels(TT, "conditioned", "time_to_merge"), *_diff(TT, "conditioned", "time_to_merge")],
          fmt=[".2f"] * 3 + ["d"] * 5 + [".2f"] * 4 + ["g", ".0f", "d", "d"] + [".2f"] * 6),
    Quote(RESULTS_MD, "the 10-against-90 cost differences, −0.006 [−0.018, 0.007] and −0.015 [−0.072, 0.041], do not "
          "clear 0, and the conditioned policy's success at risk 90 % falls to 97.0 % (one seed of three at 91.2 %: "
          "its interval over seeds reaches down to 84.5 %)",
          value=lambda: [10, *_diff(TT, "per-level", "cost"), *_diff(TT, "conditioned", "cost"), 0, 90,
                         _level(TT, "conditioned", 90)["success"]["mean"],
                         min(_level(TT, "conditioned", 90)["success"]["per_seed"]),
                         _level(TT, "conditioned", 90)["success"]["lo"]],
          fmt=["d"] + [".3f"] * 6 + ["d", "d", ".1f", ".1f", ".1f"]),
    Quote(RESULTS_MD, "the gap driver's frontier spans 5.48 to 5.37 s, 0.10 s against 0.16 s in the paper's traffic",
          value=lambda: [_frontier("dial-tight/frontier-gaps0.6.json")[0]["time_to_merge_s"],
                         _frontier("dial-tight/frontier-gaps0.6.json")[-1]["time_to_merge_s"],
                         _frontier_span("dial-tight/frontier-gaps0.6.json"), _frontier_span()], fmt=".2f"),
    Quote(RESULTS_MD, "the 70 m merge zone", "constant",
          value=lambda: _const("mergelab.sim.env", "Geometry")().merge_length, fmt="g",
          reason="the scenario's merge-zone length, the environment's default"),
    # -- the risk dial beyond the paper: pilots
    Quote(RESULTS_MD, "it ends near 0.9 for η = 0.1 and near 4.1, still rising, for η = 0.01",
          value=lambda: [_last_lambda("binding-pilot/eta0.1"), 0.1, _last_lambda("binding-pilot/eta0.01"), 0.01],
          fmt=[".1f", "g", ".1f", "g"]),
    Quote(RESULTS_MD, "(cost 0.030 and 0.024, time to merge 5.72 and 5.79 s, success 96.5 and 98.25 %); the tight one "
          "leans on the shield far more (9.4 replacements per episode against 1.1)",
          value=lambda: [_pilot_eval("0.1")["average_cost"], _pilot_eval("0.01")["average_cost"],
                         _pilot_eval("0.1")["average_time_to_merge"], _pilot_eval("0.01")["average_time_to_merge"],
                         _pilot_eval("0.1")["success_rate"], _pilot_eval("0.01")["success_rate"],
                         _pilot_eval("0.01")["interventions_per_episode"], _pilot_eval("0.1")["interventions_per_episode"]],
          fmt=[".3f", ".3f", ".2f", ".2f", _pct, _pct, ".1f", ".1f"]),
    Quote(RESULTS_MD, "costs about twice as much, 0.057 and 0.056",
          value=lambda: [_pilot_eval("0.1", "stochastic_medium.json")["average_cost"],
                         _pilot_eval("0.01", "stochastic_medium.json")["average_cost"]], fmt=".3f"),
    Quote(RESULTS_MD, "(9 steps at 10 %, 1 step at 90 %)", "non-result",
          reason="the look-ahead pilot's settings: the shield's horizon it gave each risk preference"),
    # -- the cost limit against η
    Quote(RESULTS_MD, "0.007, 0.008, 0.011 and 0.013 from η = 0.001 to 0.1",
          value=lambda: [*(_eta("sensitivity", e)["cost"]["mean"] for e in ETAS), ETAS[0], ETAS[-1]],
          fmt=[".3f"] * 4 + ["g", "g"]),
    Quote(RESULTS_MD, "η = 0.001", "non-result", reason="a cost limit of the η study, its design"),
    Quote(RESULTS_MD, "η = 0.1", "non-result", reason="a cost limit of the η study, its design"),
    Quote(RESULTS_MD, "η = 0.01", "non-result", reason="a cost limit of the η study, its design"),
    Quote(RESULTS_MD, "η ≥ 0.01", "non-result", reason="a cost limit of the η study, its design"),
    Quote(RESULTS_MD, "(Welch's one-sided p = 0.14 on three seeds a side); for a true difference of 0.005 in cost",
          value=lambda: [_eta_p("sensitivity"), _diff(DT, "per-level", "cost", "power")["effect"]], fmt=[".2f", "g"]),
    Quote(RESULTS_MD, "taking a rule break's 0.5), that test has a power of 23 % at the spread between seeds measured "
          "here, and about 17 seeds per limit would give 80 %",
          value=lambda: [_const("mergelab.core.costs", "CostParams")().unexpected, *_eta_power("sensitivity"), 80],
          fmt=["g", ".0f", "d", "d"]),
    Quote(RESULTS_MD, "The final λ shows why: 5.7, 5.6 and 5.0 for the three tighter limits and 2.5 at η = 0.1",
          value=lambda: [*(_eta("sensitivity", e)["final_lambda"]["mean"] for e in ETAS), 0.1], fmt=[".1f"] * 4 + ["g"]),
    Quote(RESULTS_MD, "by a factor of 6.9 [0.0, 20.4]; for the others it is 0.76, 0.21 and 0.13 of η",
          value=lambda: [*(_eta("sensitivity", 0.001)["ratio"][k] for k in ("mean", "lo", "hi")),
                         *(_eta("sensitivity", e)["ratio"]["mean"] for e in ETAS[1:])], fmt=[".1f"] * 3 + [".2f"] * 3),
    Quote(RESULTS_MD, "costs about 0.01 whatever the limit",
          value=lambda: _all_near([_eta("sensitivity", e)["cost"]["mean"] for e in ETAS], 2), fmt="g"),
    Quote(RESULTS_MD, "4.8, 3.7, 2.5 and 1.3 from η = 0.001 to 0.1",
          value=lambda: [*(_eta("binding", e)["final_lambda"]["mean"] for e in ETAS), ETAS[0], ETAS[-1]],
          fmt=[".1f"] * 4 + ["g", "g"]),
    Quote(RESULTS_MD, "0.006, 0.012, 0.014 and 0.033 (the loosest limit's success is 95.0 %)",
          value=lambda: [*(_eta("binding", e)["cost"]["mean"] for e in ETAS), _eta("binding", 0.1)["success"]["mean"]],
          fmt=[".3f"] * 4 + [".1f"]),
    Quote(RESULTS_MD, "(p = 0.12; the power for 0.005 is 8 % at three seeds, the loosest limit's seeds spreading from "
          "0.006 to 0.061)",
          value=lambda: [_eta_p("binding"), 0.005, _eta_power("binding")[0], min(_eta("binding", 0.1)["cost"]["per_seed"]),
                         max(_eta("binding", 0.1)["cost"]["per_seed"])], fmt=[".2f", "g", ".0f", ".3f", ".3f"]),
    Quote(RESULTS_MD, "The achieved cost is 5.75 [0.00, 15.92] times the tightest limit, which no policy behind the "
          "shield reaches, and 1.16 [0.00, 4.10] times η = 0.01. For the two looser limits it is 0.28 and 0.33 of η",
          value=lambda: [*(_eta("binding", 0.001)["ratio"][k] for k in ("mean", "lo", "hi")),
                         *(_eta("binding", 0.01)["ratio"][k] for k in ("mean", "lo", "hi")), 0.01,
                         *(_eta("binding", e)["ratio"]["mean"] for e in ETAS[2:])], fmt=[".2f"] * 6 + ["g", ".2f", ".2f"]),
    # -- the action shield
    Quote(RESULTS_MD, "80.75 % success at medium density",
          value=lambda: _eval("shield/horizon-right-to-safest/seed0/eval_medium.json")["success_rate"], fmt=".2f"),
    Quote(RESULTS_MD, "the decision period of 0.5 s", "constant",
          value=lambda: 1 / _const("mergelab.sim.env", "OnRampMergeEnv").default_config()["policy_frequency"], fmt="g",
          reason="one over the environment's policy_frequency"),
    # ---------------------------------------------------------------- lessons 01–07 (Markdown cells)
    *(Quote(doc, text, "non-result", reason="an estimate of the lesson's reading or running time, for the reader") for doc, text in (
        (L01, "Computing: about 50 s"), (L01, "about 15 s);"), (L02, "Computing: about 10 s"),
        (L03, "Computing: about 15 s"), (L04, "Computing: about 15 s"), (L04, "about 12 s with the fast mode"),
        (L05, "about 10 s)"), (L05, "(about 20 s)"), (L06, "(about 30 s)"), (L06, "(about 20 s fast)"),
        (L06, "in about 30 s"), (L06, "and about 20 s to compare it"), (L06, "about 20 s for 400 scenes"),
        (L07, "Computing: about 1.5 minutes"), (L07, "about 40 s with"))),
    Quote(L01, "80 m before the merge zone", "constant", value=lambda: _geometry("ramp_length"), fmt="g",
          reason="the scenario's geometry, mergelab.sim.env.Geometry"),
    Quote(L01, "a 70 m acceleration lane", "constant", value=lambda: _geometry("merge_length"), fmt="g",
          reason="Geometry.merge_length"),
    Quote(L01, "| merge zone | 70 m,", "constant", value=lambda: _geometry("merge_length"), fmt="g",
          reason="Geometry.merge_length"),
    Quote(L01, "30 m past the", "constant", value=lambda: _geometry("goal_past_merge"), fmt="g",
          reason="Geometry.goal_past_merge"),
    Quote(L01, "within 30 s.", "constant", value=lambda: _env("duration"), fmt="g", reason="the environment's duration"),
    Quote(L01, "30 s (truncated)", "constant", value=lambda: _env("duration"), fmt="g",
          reason="the environment's duration"),
    Quote(L01, "width 5 m", "constant", value=lambda: _geometry("lane_width"), fmt="g", reason="Geometry.lane_width"),
    Quote(L01, "vehicles within 100 m", "constant", value=lambda: _env("observation")["perception_distance"], fmt="g",
          reason="the observation's perception distance"),
    Quote(L01, "(divided by 100 m, 15 m, 30 m/s)", "constant",
          value=lambda: [_const("inspect", "signature")(_const("mergelab.sim.env", "MergeObservation").__init__)
                         .parameters[k].default for k in ("x_scale", "y_scale", "v_scale")],
          fmt="g", reason="the observation's scales, MergeObservation's x_scale, y_scale and v_scale"),
    Quote(L01, "other vehicles within 100 m;", "constant", value=lambda: _env("observation")["perception_distance"],
          fmt="g", reason="the perception distance over which v_ave is taken"),
    Quote(L01, "(0.5 s) ahead", "constant",
          value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt, fmt="g",
          reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L01, "a car exactly 5 m away at 1.5 m/s", "constant",
          value=lambda: [_const("mergelab.core.costs", "CostParams")().occupied_dx,
                         _const("mergelab.core.costs", "CostParams")().occupied_dvx], fmt="g",
          reason="the edge case of the occupied-lane test, CostParams.occupied_dx and occupied_dvx"),
    Quote(L01, "(5 % crash)", "constant", value=lambda: 100 * _toy("p_crash_gap"), fmt="g",
          reason="the toy CMDP's setting, MergeToyConfig"),
    Quote(L01, "(40 % crash,", "constant", value=lambda: 100 * _toy("p_crash_no_gap"), fmt="g",
          reason="the toy CMDP's setting, MergeToyConfig"),
    Quote(L01, "(cost 0.2 \"failing to merge\")", "constant", value=lambda: _toy("c_fail"), fmt="g",
          reason="the toy CMDP's setting, MergeToyConfig"),
    Quote(L01, "about 40 % of the time it forces the merge", "constant", value=_toy_lp_forcing, fmt=".0f",
          reason="the toy CMDP's exact LP solution (mergelab.core.cmdp.solvers.solve_lp)"),
    Quote(L01, "95 % radius", "non-result", reason="the confidence of the radius, a setting"),
    Quote(L01, "and 2 s later", "non-result", reason="the gap-merging driver's look-ahead, a design parameter"),
    Quote(L02, "(worked example 0.57, 45 % → 0.0595)", "constant",
          value=lambda: [0.57, 45, float(_const("mergelab.core.fuzzy", "cost_limit")(0.57, 45))],
          fmt=["g", "g", ".4f"], reason="the paper's worked example, computed by mergelab.core.fuzzy.cost_limit"),
    Quote(L02, "| [0.5, 1] | low trap(0.5, 0.5, 0.5, 0.7); medium trap(0.5, 0.7, 0.8, 1); high trap(0.8, 1, 1, 1) |",
          "constant", value=lambda: _fuzzy_sets("DENSITY"), fmt="g", reason="Table II's sets, mergelab.core.fuzzy.DENSITY"),
    Quote(L02, "| [0, 0.1] | small tri(0, 0, 0.06); medium tri(0.01, 0.05, 0.09); large tri(0.04, 0.1, 0.1) |",
          "constant", value=lambda: _fuzzy_sets("ETA"), fmt="g", reason="Table II's sets, mergelab.core.fuzzy.ETA"),
    Quote(L02, "(strengths 0.25, 0.35, 0.65", "constant", value=_strengths, fmt="g",
          reason="the worked example's firing strengths, mergelab.core.fuzzy.firing_strengths"),
    Quote(L02, "strengths 0.25 / 0.35 / 0.65", "constant", value=_strengths, fmt="g",
          reason="the worked example's firing strengths, mergelab.core.fuzzy.firing_strengths"),
    Quote(L02, "- density 0.57:", "non-result", reason="the worked example's input"),
    Quote(L02, "(0.05 % of the", "non-result", reason="the tolerance of the lesson's check"),
    Quote(L02, "(for risk above about 60 %)", "constant", value=lambda: _wiggles()[0], fmt=_tens,
          reason="the fuzzy surface's wiggle band, mergelab.core.fuzzy.monotonicity_violations"),
    Quote(L02, "(risk below about 40 %)", "constant", value=lambda: _wiggles()[1], fmt=_tens,
          reason="the fuzzy surface's wiggle band, mergelab.core.fuzzy.monotonicity_violations"),
    Quote(L02, "which dips to 0.5 at", "constant", value=_large_dip, fmt="g",
          reason="the density memberships at 0.6, mergelab.core.fuzzy.memberships"),
    Quote(L02, "by up to about 0.005 along density and falls back by about 0.003 along risk (3–5 % of the",
          "constant", value=lambda: [_wiggles()[2], _wiggles()[3], 100 * _wiggles()[3] / _wiggles()[4],
                                     100 * _wiggles()[2] / _wiggles()[4]], fmt=[".3f", ".3f", ".0f", ".0f"],
          reason="the fuzzy surface's wiggles, mergelab.core.fuzzy.surface"),
    Quote(L02, "A neutral user (risk 50 %) at density 0.95", "non-result", reason="the exercise's input"),
    Quote(L02, "at density 0.95?", "non-result", reason="the exercise's input"),
    Quote(L02, "(90 %), where", "non-result", reason="the exercise's input"),
    Quote(L02, "to 0.01.", "non-result", reason="the tolerance of the exercise's check"),
    Quote(L02, "(about 15 µs a call)", "non-result", reason="a timing of the function, for the reader"),
    Quote(L03, "(half its 5 m car)", "non-result", reason="highway-env's vehicle length, a property of the simulator"),
    Quote(L03, "(0.5 s ahead)", "constant", value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt,
          fmt="g", reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L03, "the paper allows 50 ms", "non-result", reason="the paper's stated budget per decision"),
    Quote(L03, "within 0.25 m of the new", "non-result", reason="the exercise's settling threshold"),
    Quote(L03, "by less than 0.25 m", "non-result", reason="the exercise's overshoot threshold"),
    Quote(L04, "\"confidence interval of 95 %\"", "non-result", reason="the paper's words on its figures"),
    Quote(L04, "\"success rate 99.5 %\"", "constant", value=lambda: _paper("sacd-lag-tm", "success_rate", "medium"),
          fmt="g", reason="the paper's Table IV, mergestudy.paper.tables"),
    Quote(L04, "high density as 0.003 and \"the average number of collisions\" as 1.2, of 400 episodes", "constant",
          value=lambda: [_paper("sacd-lag-tm", "collision_rate", "high"),
                         400 * _paper("sacd-lag-tm", "collision_rate", "high"), 400], fmt=["g", ".1f", "d"],
          reason="the paper's Table IV and its 400 episodes"),
    Quote(L04, "cannot crash 1.2 times", "constant", value=lambda: 400 * _paper("sacd-lag-tm", "collision_rate", "high"),
          fmt=".1f", reason="the paper's collision rate times its 400 episodes"),
    Quote(L04, "from 0.5 to 0.99 among them", "non-result", reason="the range of rates the check tries"),
    Quote(L04, "allowing 15 % of the interval's width", "non-result", reason="the tolerance of the lesson's check"),
    Quote(L04, "A 95 % interval promises to contain the truth in 95 % of experiments", "non-result",
          reason="the definition of a 95 % interval"),
    Quote(L04, "rates near 100 % are", "non-result", reason="the bound of a rate"),
    Quote(L04, "a user at risk 90 % merge sooner than a user at risk 10 %", "non-result",
          reason="the dial's risk levels, a design"),
    Quote(L04, "(spread 0.3 s in time to merge)", "non-result", reason="a setting of the lesson's simulation"),
    Quote(L04, "faster by 0.05 s", "non-result", reason="a setting of the lesson's simulation"),
    Quote(L04, "keeps that chance at 5 %", "constant", value=lambda: 100 * _const("mergestudy.stats", "ALPHA"),
          fmt="g", reason="the level of the tests, mergestudy.stats.ALPHA"),
    Quote(L05, "0.5 s from now", "constant", value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt,
          fmt="g", reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L05, "will be in 0.5 s lie", "constant", value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt,
          fmt="g", reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L05, "(within 5 m)", "constant", value=lambda: _const("mergelab.core.costs", "CostParams")().d_x, fmt="g",
          reason="the shield's margin d_x, CostParams.d_x"),
    Quote(L05, "when a vehicle is within 5 m", "constant", value=lambda: _const("mergelab.core.costs", "CostParams")().d_x,
          fmt="g", reason="the shield's margin d_x, CostParams.d_x"),
    Quote(L05, "(a full lane in 1.5 s)", "non-result", reason="the simple predictor's lateral rate, a design of it"),
    Quote(L05, "at 20 m/s and chooses FASTER", "non-result", reason="the exercise's staged state"),
    Quote(L05, "drives at 20 m/s", "non-result", reason="the exercise's staged state"),
    Quote(L05, "(After 0.5 s,", "constant", value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt,
          fmt="g", reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L05, "Wilson 95 % interval", "non-result", reason="the confidence of the interval, a setting"),
    Quote(L05, "lane at 20 m/s, a main-lane", "non-result", reason="the staged state of section 7"),
    Quote(L05, "(5 m × 2 m rectangles", "non-result", reason="highway-env's car size, a property of the simulator"),
    Quote(L05, "at 0.5 s the ego", "constant", value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt,
          fmt="g", reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L05, "Two parallel cars 2 m wide touch when their centres are 2 m apart", "constant",
          value=lambda: [_const("mergelab.core.costs", "CostParams")().d_y] * 2, fmt="g",
          reason="a car's width, the paper's d_y (CostParams.d_y)"),
    Quote(L05, "the 0.5 s decision", "constant", value=lambda: 1 / _env("policy_frequency"), fmt="g",
          reason="one over the environment's policy_frequency"),
    Quote(L05, "reads the ego 0.5 s ahead", "constant",
          value=lambda: 5 * _const("mergelab.sim.mpc_config", "MPCConfig")().dt, fmt="g",
          reason="σ = 5 prediction steps of the MPC's dt"),
    Quote(L06, "shaping cost (0.1, 0.2, 0.5)", "constant",
          value=lambda: [_const("mergelab.core.costs", "CostParams")().lane_occupied,
                         _const("mergelab.core.costs", "CostParams")().fail_to_merge,
                         _const("mergelab.core.costs", "CostParams")().unexpected], fmt="g",
          reason="the paper's cost terms, mergelab.core.costs.CostParams"),
    Quote(L06, "(the 30 s limit)", "constant", value=lambda: _env("duration"), fmt="g",
          reason="the environment's duration"),
    Quote(L06, "(50 % is a neutral user)", "non-result", reason="the neutral risk preference, a definition"),
    Quote(L06, "succeeds in at least 95 % of 100 fresh scenes, collides in at most 1 %", "non-result",
          reason="the pass mark's thresholds, a design"),
    Quote(L06, "(a neutral user, risk 50 %,", "non-result", reason="the committed runs' risk preference, their design"),
    Quote(L06, "(success ≥ 95 %, collision ≤ 0.01, cost ≤ 0.05)", "non-result",
          reason="the pass mark's thresholds, a design"),
    Quote(L07, "A collision rate of 0.003 over 400 episodes is 1.2 collisions", "constant",
          value=lambda: [_paper("sacd-lag-tm", "collision_rate", "high"), 400,
                         400 * _paper("sacd-lag-tm", "collision_rate", "high")], fmt=["g", "d", ".1f"],
          reason="the paper's Table IV and its 400 episodes"),
    Quote(L07, "0.5 M steps", "non-result", reason="the paper's training budget"),
    Quote(L07, "passes a false claim with chance 5 %", "constant", value=lambda: 100 * _const("mergestudy.stats", "ALPHA"),
          fmt="g", reason="the level of the tests, mergestudy.stats.ALPHA"),
    Quote(L02, "the centroid moves back, by up to about 0.005.", "constant", value=lambda: _wiggles()[2], fmt=".3f",
          reason="the fuzzy surface's largest climb back, mergelab.core.fuzzy.surface"),
    Quote(L07, "A p above 0.05", "constant", value=lambda: _const("mergestudy.stats", "ALPHA"), fmt="g",
          reason="the level of the tests, mergestudy.stats.ALPHA"),
    Quote(L07, "a cost of 0.5 or", "constant", value=lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"),
          fmt="g", reason="§VII-D's failure threshold, SUCCESS_MAX_COST"),
    Quote(L07, "a timeout at 30 s", "constant", value=lambda: _env("duration"), fmt="g",
          reason="the environment's duration"),
    Quote(L07, "whose cost reaches 0.5", "constant", value=lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"),
          fmt="g", reason="§VII-D's failure threshold, SUCCESS_MAX_COST"),
    Quote(RESULTS_MD, "names risk 50 % among them too", "non-result", reason="a dial level, a design"),
    Quote(RESULTS_MD, "the sooner, by 0.051–0.065 s", value=lambda: _within_seed_sooner(), fmt=".3f"),
    Quote(RESULTS_MD, "SACD-λ-TM at risk 10 % and 90 %, new training seeds 5–9", "constant",
          value=lambda: [*_const("mergestudy.studies.dial_confirmatory", "LEVELS"), 5, 9], fmt="d",
          reason="the preregistered levels (dial_confirmatory.LEVELS) and seeds 5–9 (the preregistration)"),
    # -- lesson 08 (edited elsewhere: its quotes only read it)
    Quote(L08, "about 1 minute for \"Run all\" with", "non-result",
          reason="an estimate of the lesson's running time, for the reader"),
    Quote(L08, "(at most about 11 minutes on two cores)",
          value=lambda: _bench_pass_minutes("longest async", "bench_pass_async.json"), fmt="d"),
    Quote(L08, "its evaluation (about 2 minutes)", "non-result",
          reason="an estimate of the 1000-scene evaluation's running time, for the reader"),
    Quote(L06, "a **minibatch of 128** where the paper's Table III takes 256", "constant",
          value=lambda: _batches(), fmt="d",
          reason="the levers' benchmark's async batch size (the cell's) and SACDConfig's default (the paper's)"),
    Quote(L06, "Checks run in chunks of 25 scenes", "constant", value=lambda: _chunks()[:1], fmt="d",
          reason="the levers' benchmark's async chunk size, which the cell sets"),
    Quote(L06, "the median run reached the pass mark in 0.44 times the wall time",
          value=lambda: _json("speed/bench_pass.json")["ratio_run_wall_time"], fmt=".2f"),
    Quote(L06, "(a median of about 3 minutes to the pass mark on two cores", value=lambda: _bench_pass_minutes("async"),
          fmt="d"),
    Quote(L08, "a risk preference, 0–100 %", "constant", value=lambda: [_const("mergelab.core.fuzzy", "RISK").low,
                                                   _const("mergelab.core.fuzzy", "RISK").high],
          fmt="g", reason="the risk universe, mergelab.core.fuzzy.RISK"),
    Quote(L08, "a user at 45 %,", "non-result", reason="the worked example's risk preference, an input"),
    Quote(L08, "risk 10 % and risk 90 %", "constant",
          value=lambda: list(_const("mergestudy.studies.dial_confirmatory", "LEVELS")), fmt="d",
          reason="the dial's two levels, mergestudy.studies.dial_confirmatory.LEVELS"),
    Quote(L08, "risk 90 % minus risk 10 %", "non-result", reason="the dial's two levels, a design"),
    Quote(L08, "the normal 1.96", "constant", value=lambda: _const("scipy.stats", "norm").ppf(0.975), fmt=".2f",
          reason="the normal distribution's 97.5 % quantile"),
    Quote(L08, "at risk 10 % and 90 %", "non-result", reason="the dial's two levels, a design"),
    Quote(L08, "its 95 %", "non-result", reason="the confidence of the interval, a setting"),
    Quote(L08, "does the 90 % user's policy merge sooner than the 10 % user's", "non-result",
          reason="the dial's two levels, a design"),
    Quote(L08, "difference bigger than 0.1 s", "constant",
          value=lambda: _const("mergestudy.studies.dial_confirmatory", "SMALLEST_EFFECT")["time_to_merge"], fmt="g",
          reason="the preregistered smallest effect, dial_confirmatory.SMALLEST_EFFECT"),
    Quote(L08, "the paired interval with 0.1 s", "constant",
          value=lambda: _const("mergestudy.studies.dial_confirmatory", "SMALLEST_EFFECT")["time_to_merge"], fmt="g",
          reason="the preregistered smallest effect, dial_confirmatory.SMALLEST_EFFECT"),
    Quote(L08, "per-level policies for risk 90 % merge sooner than those for risk 10 %", "non-result",
          reason="the preregistered hypothesis' levels"),
    Quote(L08, "0.025, then the larger with 0.05), the interval over the seed differences, and 0.1 s and 0.005",
          "constant", value=lambda: [_const("mergestudy.studies.dial_confirmatory", "PREREGISTERED_ALPHA") / 2,
                                     _const("mergestudy.studies.dial_confirmatory", "PREREGISTERED_ALPHA"),
                                     *_const("mergestudy.studies.dial_confirmatory", "SMALLEST_EFFECT").values()],
          fmt="g", reason="Holm's levels for two hypotheses and the smallest effects, dial_confirmatory"),
    Quote(L08, "at most 0.1, falling to 0", "constant",
          value=lambda: [_const("mergelab.core.costs", "TIGHT_MERGE_ON")["tight_merge"], 0], fmt="g",
          reason="the tight-merge term's weight, mergelab.core.costs.TIGHT_MERGE_ON"),
    Quote(L08, "a 70 m merge zone", "constant", value=lambda: _geometry("merge_length"), fmt="g",
          reason="Geometry.merge_length"),

    # ---------------------------------------------------------------- data/README.md
    *(Quote(DATA_MD, text, "non-result", reason="a setting of the runs (risk levels, limits, steps), their design") for text in (
        "neutral user (risk 50 %)", "for risk 10 % behind", "for risk 90 % behind", "for risk 10 % and 90 %",
        "at risk 50, 10 and 90 %", "evaluated at risk 10 / 50 / 90 %", "fixed cost limit 0.1, 0.05, 0.01, 0.001",
        "SACD-λ-TM for risk 10, 50, 90 %", "at risk 50 % in", "at 10 and 90 % in", "(η = 0.1)")),
    Quote(DATA_MD, "stopped at 18 000 and 19 000 of 40 000 steps",
          value=lambda: [_log_last("binding-pilot/lr0.01-eta0.1", "env_steps"),
                         _log_last("binding-pilot/lr0.01-eta0.01", "env_steps"), 40000], fmt=".0f"),
    Quote(DATA_MD, "stopped at 28 000 and 35 000 of 50 000 steps",
          value=lambda: [_log_last("dial-lookahead-pilot/shield-only-risk10", "env_steps"),
                         _log_last("dial-lookahead-pilot/both-risk10", "env_steps"), 50000], fmt=".0f"),
    Quote(DATA_MD, "aligned to 1, 4 and 10 m, 300 medium scenes",
          value=lambda: [*(r["align_tolerance_m"] for r in _frontier()), _frontier()[0]["episodes"]], fmt="g"),
    Quote(DATA_MD, "scaled by U[0.4, 1.6]", "non-result", reason="the jitter's range, 1 ± gap_jitter, its design"),
    Quote(DATA_MD, "847 s training + 374 s evaluation during training",
          value=lambda: [_cfg_wall("shield/horizon-right-to-safest/seed0"),
                         _cfg_wall("shield/horizon-right-to-safest/seed0", "eval_wall_time")], fmt=".0f"),
    Quote(DATA_MD, "780 s training + 138 s evaluation during training",
          value=lambda: [_cfg_wall("results/sacd-lag/seed0"), _cfg_wall("results/sacd-lag/seed0", "eval_wall_time")],
          fmt=".0f"),
    Quote(DATA_MD, "3815 s training + 328 s evaluation during training",
          value=lambda: [_cfg_wall("binding-pilot/eta0.1"), _cfg_wall("binding-pilot/eta0.1", "eval_wall_time")],
          fmt=".0f"),
    Quote(DATA_MD, "at 18 000 / 19 000 steps",
          value=lambda: [_log_last("binding-pilot/lr0.01-eta0.1", "env_steps"),
                         _log_last("binding-pilot/lr0.01-eta0.01", "env_steps")], fmt=".0f"),
    Quote(DATA_MD, "risk 10: 1361 s to 28 000 steps; risk 90: 2340 s training",
          value=lambda: [10, _cfg_wall("dial-lookahead-pilot/shield-only-risk10"),
                         _log_last("dial-lookahead-pilot/shield-only-risk10", "env_steps"), 90,
                         _cfg_wall("dial-lookahead-pilot/shield-only-risk90")], fmt=".0f"),
    Quote(DATA_MD, "212–321 s each", value=lambda: _eval_walls("dial-lookahead-pilot/shield-only-risk90/eval_*.json"),
          fmt=".0f"),
    Quote(DATA_MD, "1727 s to 35 000 steps",
          value=lambda: [_log_last("dial-lookahead-pilot/both-risk10", "wall_time"),
                         _log_last("dial-lookahead-pilot/both-risk10", "env_steps")], fmt=".0f"),
    Quote(DATA_MD, "1500 s and 1520 s training + 163 s and 159 s evaluation during training",
          value=lambda: [*(_cfg_wall(f"dial-tight-pilot/dial-tight/risk{r}/seed0") for r in (10, 90)),
                         *(_cfg_wall(f"dial-tight-pilot/dial-tight/risk{r}/seed0", "eval_wall_time") for r in (10, 90))],
          fmt=".0f"),
    Quote(DATA_MD, "132 s each", value=lambda: _all_near(_eval_walls("dial-tight-pilot/dial-tight/*/seed0/eval_medium.json"),
                                                         0), fmt=".0f"),
    Quote(DATA_MD, "593–1134 s training each (the slowest beside the test suite) + 36–77 s evaluation during training",
          value=lambda: [*_cfg_walls("dial-time/dial-tight/*/seed*"),
                         *_cfg_walls("dial-time/dial-tight/*/seed*", "eval_wall_time")], fmt=".0f"),
    Quote(DATA_MD, "33–71 s each", value=lambda: _eval_walls("dial-time/dial-tight/*/seed*/eval*medium.json"), fmt=".0f"),
    Quote(DATA_MD, "4303 s and 4574 s training + 750 s and 771 s evaluation during training",
          value=lambda: [*(_cfg_wall(f"dial-noshield-pilot/dial/risk{r}/seed0") for r in (10, 90)),
                         *(_cfg_wall(f"dial-noshield-pilot/dial/risk{r}/seed0", "eval_wall_time") for r in (10, 90))],
          fmt=".0f"),
    Quote(DATA_MD, "323–427 s", value=lambda: _eval_walls("dial-noshield-pilot/dial/*/seed0/eval_medium.json"), fmt=".0f"),
    Quote(DATA_MD, "157–160 s each", value=lambda: _eval_walls("binding-pilot/eta*/eval_medium.json"), fmt=".0f"),
    Quote(DATA_MD, "72–156 s each", value=lambda: _eval_walls("dial/conditioned/seed0/eval_r*.json"), fmt=".0f"),
    Quote(DATA_MD, "87–99 s each", value=lambda: _eval_walls("binding-pilot/eta*/stochastic_medium.json"), fmt=".0f"),
    Quote(DATA_MD, "| 1907.7 s |", value=lambda: _log_last("risk/conservative", "wall_time"), fmt=".1f"),
    Quote(DATA_MD, "| 1925.5 s |", value=lambda: _log_last("risk/aggressive", "wall_time"), fmt=".1f"),
    Quote(DATA_MD, "| 2192.3 s |", value=lambda: _log_last("risk/risk-conditioned", "wall_time"), fmt=".1f"),
    *(Quote(DATA_MD, f"{t:.0f} s training + {e:.0f} s evaluation during training, seed{k + 1}" if k < 4 else
            f"{t:.0f} s training + {e:.0f} s evaluation during training |",
            value=lambda k=k: [_cfg_wall(f"results/sacd-lag-tm/seed{k}"),
                               _cfg_wall(f"results/sacd-lag-tm/seed{k}", "eval_wall_time")],
            fmt=".0f")
      for k, (t, e) in enumerate(((1065, 182), (1056, 197), (928, 158), (922, 165), (623, 112)))),
    Quote(DATA_MD, "21–63 s each at 400 (high, low); 396–545 s each at 2000 (medium)",
          value=lambda: [*_eval_walls("results/sacd-lag-tm/seed*/eval_[hl]*.json"), 400,
                         *_eval_walls("results/sacd-lag-tm/seed*/eval_medium.json"), 2000], fmt=".0f"),
    Quote(DATA_MD, "66–79 s each", value=lambda: _eval_walls("risk/risk-conditioned/eval_r*.json"), fmt=".0f"),
    Quote(DATA_MD, "0.1 s of time to merge or 0.005 of cost", "constant",
          value=lambda: [_diff(DT, "per-level", "time_to_merge", "power")["effect"],
                         _diff(DT, "per-level", "cost", "power")["effect"]], fmt="g",
          reason="the smallest effects of interest the dial report uses, as dial.json records them"),
    Quote(DATA_MD, "the seeds that would give 80 %", "non-result", reason="the power the report asks for, a setting"),
    Quote(DATA_MD, "success ≥ 95 %, collision ≤ 0.01 and cost ≤ 0.05", "constant",
          value=lambda: [_paper("sacd-lag-tm", "success_rate", "medium") - 4.5, 0.01, 0.05], fmt="g",
          reason="the pass mark: the paper's medium row rounded down, a design"),
    Quote(DATA_MD, "seed 0: 15000 steps, 521 s, seed 1: 22500 steps, 680 s, seed 2: 20000 steps, 446 s, seed 3: 12500 "
          "steps, 277 s, seed 4: 15000 steps, 181 s", value=_row_steps, fmt="d" if False else ".0f"),
    Quote(DATA_MD, "OSQP at rho 0.3", "non-result", reason="the solver's setting"),
    Quote(DATA_MD, "in each file (92–683 s)", value=lambda: _eval_walls("results/[lg]a*/eval_*.json"), fmt=".0f"),
    Quote(DATA_MD, "account for 45.6 core-hours", value=lambda: _campaign_core_hours()[0], fmt=".1f"),
    Quote(DATA_MD, "their 5900–6100 s of wall time each", value=lambda: _campaign_core_hours()[1:3], fmt=_hundreds),
    Quote(DATA_MD, "by about 1.7 core-hours", value=lambda: _campaign_core_hours()[3], fmt=".1f"),
    Quote(DATA_MD, "5 runs × about 0.3 core-hours of training and evaluation during training, plus 15 evaluations of "
          "about 50 s: about 1.7 core-hours", value=_steps_to_row_compute, fmt=["d", ".1f", "d", _tens, ".1f"]),

    # ---------------------------------------------------------------- docs/modelling.md
    *(Quote(MODELLING_MD, text, "constant", value=f, fmt="g", reason=why) for text, f, why in (
        ("lane width 5 m", lambda: _geometry("lane_width"), "Geometry.lane_width"),
        ("the 70 m of acceleration lane", lambda: _geometry("merge_length"), "Geometry.merge_length"),
        ("80 m along the road", lambda: _geometry("ramp_length"), "Geometry.ramp_length"),
        ("30 m past the end of the merge zone", lambda: _geometry("goal_past_merge"), "Geometry.goal_past_merge"),
        ("the 100 m the ego perceives", lambda: _env("observation")["perception_distance"], "the perception distance"),
        ("within 100 m, ahead", lambda: _env("observation")["perception_distance"], "the perception distance"),
        ("vehicles within 100 m (the ego's", lambda: _env("observation")["perception_distance"],
         "the perception distance"),
        ("collision (1.0) outweighs", lambda: f"{_cost('collision'):.1f}", "c_a, CostParams.collision"),
        ("\"accumulated cost less than 0.5\"", lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"),
         "§VII-D's threshold, SUCCESS_MAX_COST"),
        ("every shaping cost (0.1, 0.2, 0.5)", lambda: [_cost("lane_occupied"), _cost("fail_to_merge"), _cost("unexpected")],
         "the paper's cost terms, CostParams"),
        ("a merge 1 s or more from both neighbours is free, one into a bumper gap costs up to 0.1",
         lambda: [_const("mergelab.core.costs", "TIGHT_MERGE_ON")[k] for k in ("merge_headway", "tight_merge")],
         "c_h's settings, TIGHT_MERGE_ON"),
        ("(episode cost below 0.5)", lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"), "SUCCESS_MAX_COST"),
        ("is at most 0.1, only an episode whose paper cost already lies within 0.1 of 0.5",
         lambda: [_const("mergelab.core.costs", "TIGHT_MERGE_ON")["tight_merge"]] * 2
         + [_const("mergelab.core.costs", "SUCCESS_MAX_COST")], "c_h's weight and SUCCESS_MAX_COST"),
        ("decision rises from about 0.05 to about 0.3",
         lambda: [round(_net_pull(), 2), round(_net_pull() - _json("dial-time/dial-tight/risk10/seed0/config.json")
                                                ["train"]["env"]["reward"]["waiting"], 2)],
         "(r_s + r_g)(1 - γ) - r_v (RewardParams, SACDConfig.gamma), and with the dial-time runs' price on time"),
        ("in [0, 0.9];", _gap_jitter_range, "the accepted range of gap_jitter, mergelab.sim.env_config's check"),
        ("on [0, 0.1] (trapezoid", lambda: [_const("mergelab.core.fuzzy", "ETA").low, _const("mergelab.core.fuzzy", "ETA").high],
         "the η universe, mergelab.core.fuzzy.ETA"),
        ("drops to zero at 0.7, medium is a trapezoid with its plateau on [0.7, 0.8], high rises from 0.8",
         lambda: [_fuzzy_sets("DENSITY")[5], *_fuzzy_sets("DENSITY")[7:9], _fuzzy_sets("DENSITY")[10]],
         "the density sets, mergelab.core.fuzzy.DENSITY"),
        ("| [0.5, 1.0] | low trap(0.5, 0.5, 0.5, 0.7); medium trap(0.5, 0.7, 0.8, 1.0); high trap(0.8, 1.0, 1.0, 1.0) |",
         lambda: [f"{v:.1f}" for v in _fuzzy_sets("DENSITY")], "mergelab.core.fuzzy.DENSITY"),
        ("| [0, 0.1] | small tri(0, 0, 0.06); medium tri(0.01, 0.05, 0.09); large tri(0.04, 0.1, 0.1) |",
         lambda: _fuzzy_sets("ETA"), "mergelab.core.fuzzy.ETA"),
        ("brake at 0.5 g", lambda: round(_const("mergelab.sim.mpc_config", "MPCConfig")().a_max / 9.81, 3),
         "the MPC's a_max over g"),
        ("0.5 s ahead, §VII-B", _sigma_s, "σ = 5 steps of the MPC's dt"),
        ("0.5 s later", _sigma_s, "σ = 5 steps of the MPC's dt"),
        ("within 5 m on the main lane", lambda: _cost("d_x"), "CostParams.d_x"),
        ("falls below 2 m", lambda: _cost("d_y"), "CostParams.d_y"),
        ("the 30 s truncation", lambda: _env("duration"), "the environment's duration"),
        ("(0.80 nats)", lambda: f"{_const('mergelab.agents.sacd_config', 'SACDConfig')().target_entropy_ratio * math.log(5):.2f}",
         "0.5 log |A|, SACDConfig.target_entropy_ratio"),
        ("with 1.0, the entropy bonus (up to log 5 = 1.6 per step)", lambda: ["1.0", 5, round(math.log(5), 1)],
         "log |A| for the five actions"),
        ("(+0.1 / -0.5)", lambda: [_reward("speed_bonus"), _reward("speed_penalty")], "r_v, RewardParams"),
        ("multiply in bfloat16 (8 bits of mantissa)", lambda: 1 - math.log2(torch.finfo(torch.bfloat16).eps),
         "bfloat16's precision: 7 stored mantissa bits and the implicit one"),
        ("bfloat16 rounds a Q value between 16 and 32 to a multiple of 0.125, more than a step's reward of +0.1",
         lambda: [16, 32, 16 * torch.finfo(torch.bfloat16).eps, _reward("speed_bonus")],
         "bfloat16's spacing on [16, 32) and r_v's bonus, RewardParams"),
        ("episode cost < 0.5", lambda: _const("mergelab.core.costs", "SUCCESS_MAX_COST"), "SUCCESS_MAX_COST"),
        ("150 m after the start, and the goal lies only 30 m",
         lambda: [_geometry("ramp_length") + _geometry("merge_length"), _geometry("goal_past_merge")], "Geometry"),
        ("give is 1/20 = 0.05", lambda: [1, math.comb(6, 3), 1 / math.comb(6, 3)],
         "a permutation test's smallest p on three seeds a side"),
        ("is at most 0.05, *fails*", lambda: _const("mergestudy.stats", "ALPHA"), "mergestudy.stats.ALPHA"),
        ("among them at 5 %", lambda: 100 * _const("mergestudy.stats", "ALPHA"), "mergestudy.stats.ALPHA"),
        ("(0.1 s of time to merge, 0.005 of episode cost, 1 percentage",
         lambda: [_const("mergestudy.stats", "SMALLEST_EFFECTS")[k] for k in ("time_to_merge", "cost", "success")],
         "the smallest effects of interest, mergestudy.stats.SMALLEST_EFFECTS"),
    )),
    *(Quote(MODELLING_MD, text, "non-result", reason=why) for text, why in (
        ("low rho in [0.5, 0.7), *medium rho in [0.5, 1]* and high rho in (0.8, 1]", "the paper's §VII-A ranges"),
        ("draws rho ~ U[0.5, 0.7), rho ~ U[0.5, 1.0], rho ~ U(0.8, 1.0]; a fixed float rho in [0.5, 1]",
         "the density presets, mergelab.sim.density.DENSITY_PRESETS, a design"),
        ("risk 10, 50 and 90 %", "the dial's levels, a design"),
        ("for risk 90 % against", "the example's input"), ("for risk 50 %)", "the example's input"),
        ("(rho = 0.55:", "the example's input"), ("rho = 0.57 and risk 45 %", "the worked example's input"),
        ("(highway-env's 5 m car)", "highway-env's vehicle length"),
        ("settle a 5 m lane change in about 2 s", "the MPC weights' design target"),
        ("9, 5 and 1 steps at risk 10, 50 and 90 %", "the look-ahead pilot's settings"),
        ("success >= 95 %, collisions <= 1 %", "the pass mark, a design"),
        ("Student t 95 % interval", "the confidence of the interval, a setting"),
        ("short of 95 %", "the nominal coverage"), ("(most near 100 %", "the bound of a rate"),
        ("would give 80 % power", "the power the report asks for, a setting"),
        ("Student-t 95 % interval", "the confidence of the interval, a setting"),
        ("\"confidence interval of 95 % over five runs\"", "the paper's words"),
        ("the paper's 0.5 M steps and 5 seeds", "the paper's training budget"),
    )),
    Quote(MODELLING_MD, "at 30 s (60 decisions", "constant",
          value=lambda: [_env("duration"), _env("duration") * _env("policy_frequency")], fmt="g",
          reason="the environment's duration and policy_frequency"),
    Quote(MODELLING_MD, "(scale 200 m), lateral position (scale 15 m), velocity (scale 30 m/s)", "constant",
          value=lambda: [_const("inspect", "signature")(_const("mergelab.sim.env", "MergeObservation").__init__)
                         .parameters[k].default for k in ("ego_x_scale", "y_scale", "v_scale")], fmt="g",
          reason="MergeObservation's scales"),
    Quote(MODELLING_MD, "(scales 100 m, 15 m, 30 m/s)", "constant",
          value=lambda: [_const("inspect", "signature")(_const("mergelab.sim.env", "MergeObservation").__init__)
                         .parameters[k].default for k in ("x_scale", "y_scale", "v_scale")], fmt="g",
          reason="MergeObservation's scales"),
    Quote(MODELLING_MD, "alignment 1 / 4 / 10 m gives the paper's cost 0.000 / 0.000 / 0.003 while the mean time "
          "headway of the merge falls from 0.98 to 0.88 to 0.63 s and the time to merge from 5.42 to 5.33 to 5.26 s",
          value=lambda: [*(r["align_tolerance_m"] for r in _frontier()), *(r["paper_cost"] for r in _frontier()),
                         *(r["headway_mean_s"] for r in _frontier()), *(r["time_to_merge_s"] for r in _frontier())],
          fmt=["g"] * 3 + [".3f"] * 3 + [".2f"] * 6),
    Quote(MODELLING_MD, "episodes cost 0.010 / 0.017 / 0.041", value=lambda: [r["cost_with_c_h"] for r in _frontier()],
          fmt=".3f"),
    Quote(MODELLING_MD, "at medium density more than 95 % of successful episodes cost exactly 0",
          value=lambda: [95 if _cost_anatomy_range()[0] > 95 else _cost_anatomy_range()[0], 0], fmt="g", every=True),
    Quote(MODELLING_MD, "the fuzzy limits (0.02–0.08 at medium density): a careful merge costs about 0.01, a loose one "
          "about 0.04", value=lambda: [*_medium_limits()[:2], _frontier()[0]["cost_with_c_h"],
                                        _frontier()[-1]["cost_with_c_h"]], fmt=".2f"),
    Quote(MODELLING_MD, "The price moves every user sooner, by 0.06–0.17 s", value=_price_sooner, fmt=".2f"),
    Quote(MODELLING_MD, "(per-level 5.69 / 5.61 / 5.63 s, conditioned 5.64 / 5.64 / 5.65 s), and not users apart: the "
          "10-against-90 difference is −0.06 [−0.22, 0.11] s per level and +0.01 [−0.09, 0.10] s",
          value=lambda: [*_levels(TT, "per-level", "time_to_merge"), *_levels(TT, "conditioned", "time_to_merge"), 10,
                         *_diff(TT, "per-level", "time_to_merge"), *_diff(TT, "conditioned", "time_to_merge")],
          fmt=[".2f"] * 6 + ["d"] + [".2f"] * 6),
    Quote(MODELLING_MD, "success at risk 90 % falls to 97.0 %",
          value=lambda: [90, _level(TT, "conditioned", 90)["success"]["mean"]], fmt=["d", ".1f"]),
    Quote(MODELLING_MD, "aligned to 1, 4 and 10 m it merges in 5.48, 5.40 and 5.37 s",
          value=lambda: [*(r["align_tolerance_m"] for r in _frontier("dial-tight/frontier-gaps0.6.json")),
                         *(r["time_to_merge_s"] for r in _frontier("dial-tight/frontier-gaps0.6.json"))],
          fmt=["g"] * 3 + [".2f"] * 3),
    Quote(MODELLING_MD, "against 5.42, 5.33 and 5.26 s in the paper's traffic (a frontier of 0.10 s against 0.16 s), "
          "with about the same costs under (0.015 / 0.017 / 0.044 against 0.010 / 0.017 / 0.041)",
          value=lambda: [*(r["time_to_merge_s"] for r in _frontier()), _frontier_span("dial-tight/frontier-gaps0.6.json"),
                         _frontier_span(), *(r["cost_with_c_h"] for r in _frontier("dial-tight/frontier-gaps0.6.json")),
                         *(r["cost_with_c_h"] for r in _frontier())], fmt=[".2f"] * 5 + [".3f"] * 6),
    Quote(MODELLING_MD, "at traffic speed the 70 m merge zone", "constant", value=lambda: _geometry("merge_length"),
          fmt="g", reason="Geometry.merge_length"),
    Quote(MODELLING_MD, "(rho = 0.55: eta = 0.037 for risk 90 % against 0.068 for risk 50 %)", "constant",
          value=lambda: [0.55, float(_const("mergelab.core.fuzzy", "DEFAULT").with_rule("aggressive", "low", "small")
                                     .cost_limit(0.55, 90)), 90, float(_const("mergelab.core.fuzzy", "cost_limit")(0.55, 50)),
                         50], fmt=["g", ".3f", "d", ".3f", "d"],
          reason="the prose rule's limit against the table's, mergelab.core.fuzzy"),
    Quote(MODELLING_MD, "small 0.25, medium", "constant", value=lambda: _strengths()[0], fmt="g",
          reason="the worked example's strengths, mergelab.core.fuzzy.firing_strengths"),
    Quote(MODELLING_MD, "large 0.65", "constant", value=lambda: _strengths()[2], fmt="g",
          reason="the worked example's strengths, mergelab.core.fuzzy.firing_strengths"),
    Quote(MODELLING_MD, "the centroid of the union is 0.05949, the paper's eta = 0.0595", "constant",
          value=lambda: [float(_const("mergelab.core.fuzzy", "cost_limit")(0.57, 45))] * 2, fmt=[".5f", ".4f"],
          reason="mergelab.core.fuzzy.cost_limit against the paper's worked example"),
    Quote(MODELLING_MD, "(a third succeeds in 68 % of medium episodes",
          value=lambda: sorted(_cell("sacd-lag-m", "success_rate", "medium", "per_seed"))[2], fmt="g"),
    Quote(MODELLING_MD, "80.75 % success at medium density",
          value=lambda: _eval("shield/horizon-right-to-safest/seed0/eval_medium.json")["success_rate"], fmt=".2f"),
    Quote(MODELLING_MD, "above a neutral user's ≈ 0.05", value=lambda: _medium_limits()[2], fmt=".2f"),
    Quote(MODELLING_MD, "is last above it at 28 000–50 000 steps of the five SACD-λ-TM seeds' 50 000)",
          value=lambda: [*_qc_last_above_eta(), 50_000], fmt=lambda v: f"{v:,.0f}".replace(",", " ")),
    Quote(MODELLING_MD, "cost a median of 0.005–0.033 per epoch over each run's second half",
          value=lambda: _late_training_cost(), fmt=".3f"),
    Quote(MODELLING_MD, "the predicted ego is still at y ≈ 2.1 m at 20 m/s (2.5 m at 17 m/s)", "constant",
          value=lambda: [_situation1_y(20.0), 20, _situation1_y(17.0), 17], fmt=[".1f", "d", ".1f", "d"],
          reason="mergelab.sim.situation1.diagnose_situation_1 on a staged LEFT beside a main-lane car"),
    Quote(MODELLING_MD, "it comes within only above about 21 m/s", "constant", value=lambda: _situation1_speed(),
          fmt=".0f", reason="the speed at which that predicted y reaches d_y, by bisection"),
    Quote(MODELLING_MD, "5 s in, they are 32–45 m", "constant", value=lambda: _gaps_at_5s()[:3], fmt=".0f",
          reason="mergestudy.studies.dial_scenes.gap_spread on its 100 scenes (seeds 300000 + i), simulated here"),
    Quote(RESULTS_MD, "5 s in, the gaps near the merge zone are 32–45 m (1.9–2.6 s of headway", "constant",
          value=lambda: _gaps_at_5s(), fmt=[".0f", ".0f", ".0f", ".1f", ".1f"],
          reason="mergestudy.studies.dial_scenes.gap_spread on its 100 scenes (seeds 300000 + i), simulated here"),
    Quote(MODELLING_MD, "the 70 m merge zone is crossed in about 3 s", "constant",
          value=lambda: [_geometry("merge_length"), _geometry("merge_length") / statistics.mean(_env("initial_speed"))],
          fmt=".0f", reason="Geometry.merge_length over the mean of the traffic's initial_speed range"),
    *(Quote(DATA_MD, text, "non-result", reason="a command's wall time, noted when it ran: provenance, not a result")
      for text in ("| 2 s |", "| 11 s (two training runs beside it) |", "| 21 s (two training runs beside it) |")),
    Quote(MODELLING_MD, "median run took 22 500 steps to the pass against 20 000 with the loop, and 1 of the 5 seeds did not "
          "pass within 50 000 steps; a step took 0.71 times the loop's wall time, and the median run 0.89 times",
          value=lambda: _bench_pass_reading("bench_pass_async.json"),
          fmt=[lambda v: f"{v:,.0f}".replace(",", " ")] * 2 + ["d", "d"]
          + [lambda v: f"{v:,.0f}".replace(",", " ")] + [".2f", ".2f"]),
    *(Quote(MODELLING_MD, text, value=lambda report=report: _levers_reading(report),
            fmt=[".2f", lambda v: f"{v:,.0f}".replace(",", " "), lambda v: f"{v:,.0f}".replace(",", " "), ".2f",
                 ".1f", ".1f"]) for text, report in (
        ("a step took 0.42 times the loop's wall time, the median run took 22 500 steps to the pass "
         "against 20 000, and the median run 0.54 times the loop's wall time (255.1 s against 471.5 s)",
         "bench_pass_batch128.json"),
        ("a step took 0.41 times the loop's wall time, the median run took 25 000 steps to the pass against "
         "20 000, and the median run 0.53 times the loop's wall time (234.5 s against 440.2 s)",
         "bench_pass_bfloat16.json"),
        ("a step took 0.34 times the loop's wall time, the median run took 25 000 steps to the pass against "
         "20 000, and the median run 0.44 times the loop's wall time (190.7 s against 428.5 s)", "bench_pass.json"))),
    Quote(MODELLING_MD, "in chunks of 25 instead of 50", "constant", value=lambda: _chunks(), fmt="d",
          reason="the levers' benchmark's async chunk size (the cell's) and TrainConfig's default"),
    Quote(MODELLING_MD, "within the 0.5 aimed at", "non-result",
          reason="the goal for the learner's own run, a choice of the project, not a measurement"),
    Quote(MODELLING_MD, "short of the 0.5 aimed at", "non-result",
          reason="the goal for the learner's own run, a choice of the project, not a measurement"),
    Quote(MODELLING_MD, "A minibatch of 128 where the paper's Table III takes 256", "constant", value=lambda: _batches(),
          fmt="d", reason="the levers' benchmark's async batch size and SACDConfig's default (the paper's)"),
    Quote(MODELLING_MD, "and 64, which halves it again", "non-result",
          reason="the pilot's batch size, an input (data/speed/README.md has its update time)"),
    Quote(MODELLING_MD, "the update takes about 13 ms of CPU", value=lambda: _bench_train()[0], fmt=".0f"),
    Quote(MODELLING_MD, "about 6 ms", value=lambda: _bench_train()[1], fmt=".0f"),
    Quote(MODELLING_MD, "(100 updates of about 13 ms, about 1.3 s)",
          value=lambda: [100, _bench_train()[0], 100 * _bench_train()[0] / 1000], fmt=[".0f", ".0f", ".1f"]),
    Quote(MODELLING_MD, "(from 1 to 1.5–5.7 over SACD-λ-TM's five seeds)",
          value=lambda: [1, min(_final_lambdas()), max(_final_lambdas())], fmt=["d", ".1f", ".1f"]),
    Quote(MODELLING_MD, "(10.8–12.4 s, Tables IV–VI)", value=_paper_times, fmt=".1f"),
    Quote(MODELLING_MD, "needs 10.7–12.0 s from the start",
          value=lambda: [min(_cell("sacd-lag-tm", "average_time", d, "mean") for d in ("high", "medium", "low")),
                         max(_cell("sacd-lag-tm", "average_time", d, "mean") for d in ("high", "medium", "low"))],
          fmt=".1f"),
    Quote(MODELLING_MD, "five seeds reach 0 to 99.25 % success",
          value=lambda: [min(_cell("sacd-lag-m", "success_rate", "medium", "per_seed")),
                         max(_cell("sacd-lag-m", "success_rate", "medium", "per_seed"))], fmt="g"),
    Quote(L07, "95 % interval over seeds", "non-result", reason="the confidence of every interval, a setting"),
]

def _sacd_lag_tm_logs():
    """The five SACD-λ-TM runs' log.csv, as column arrays (mergelab's reader)."""
    from mergelab.training.logs import read_log

    return [read_log(run / "log.csv") for run in sorted((DATA / "results" / "sacd-lag-tm").glob("seed*"))]


def _qc_last_above_eta():
    """The first and the last, over SACD-λ-TM's five seeds, of the last logged step at which the cost critic's
    estimate is above the buffer's mean eta."""
    last = [float(log["env_steps"][log["qc"] > log["eta"]].max()) for log in _sacd_lag_tm_logs()]
    return [min(last), max(last)]


def _late_training_cost():
    """The smallest and the largest, over SACD-λ-TM's five seeds, of the median training-episode cost per
    logged epoch over the second half of the run."""
    import numpy as np

    med = [float(np.median(log["cost"][log["env_steps"] > log["env_steps"].max() / 2])) for log in _sacd_lag_tm_logs()]
    return [min(med), max(med)]


def _bench_pass_minutes(which: str, report: str = "bench_pass.json") -> int:
    """From a committed ``mergelab bench pass`` report (data/speed/``report``): the median run wall time of
    ``"async"`` or ``"sync"``, or the ``"longest async"`` run's (a run to its cap), in whole minutes."""
    bench = _json(f"speed/{report}")
    if which == "longest async":
        return round(max(r["run_wall_time"] for r in bench["runs"] if r["collect"] == "async") / 60)
    return round(bench[which]["median_run_wall_time"] / 60)


def _bench_pass_reading(report: str = "bench_pass.json"):
    """From a committed ``mergelab bench pass`` report (data/speed/``report``): the median steps to the pass
    (async, sync), the async runs that missed the cap and the seeds, the cap, the wall time per environment
    step of async over sync on the seeds that passed in both modes, and the ratio of the median run wall
    times."""
    bench = _json(f"speed/{report}")
    both = {r["seed"] for r in bench["runs"]} - {r["seed"] for r in bench["runs"] if not r["passed"]}
    per_step = {m: sum(r["run_wall_time"] for r in bench["runs"] if r["collect"] == m and r["seed"] in both)
                / sum(r["env_steps"] for r in bench["runs"] if r["collect"] == m and r["seed"] in both)
                for m in ("sync", "async")}
    return [bench["async"]["median_env_steps_to_pass"], bench["sync"]["median_env_steps_to_pass"],
            bench["async"]["missed_cap"], bench["async"]["seeds"], bench["settings"]["cap"],
            per_step["async"] / per_step["sync"], bench["ratio_run_wall_time"]]


def _batches() -> list[int]:
    """The batch size of the levers' benchmark's async runs (data/speed/bench_pass.json) and SACDConfig's default."""
    return [_json("speed/bench_pass.json")["settings"]["async_agent"]["batch_size"],
            _const("mergelab.agents.sacd_config", "SACDConfig")().batch_size]


def _chunks() -> list[int]:
    """The chunk size of the levers' benchmark's async checks (data/speed/bench_pass.json) and TrainConfig's
    default."""
    return [_json("speed/bench_pass.json")["settings"]["async_chunk_episodes"],
            _const("mergelab.training.config", "TrainConfig").pass_chunk_episodes]


def _levers_reading(report: str = "bench_pass.json"):
    """From a levers' ``mergelab bench pass`` report (data/speed/``report``): the wall time per step of
    async over sync (all seeds passed in both), the median steps to the pass (async, sync), the ratio of the
    median run wall times, and the two medians [s]."""
    reading = _bench_pass_reading(report)
    bench = _json(f"speed/{report}")
    assert bench["async"]["missed_cap"] == bench["sync"]["missed_cap"] == 0
    return [reading[5], reading[0], reading[1], reading[6], bench["async"]["median_run_wall_time"],
            bench["sync"]["median_run_wall_time"]]


def _bench_train():
    """From the machine's ``mergelab bench train`` output in data/speed/README.md: the fused update's CPU time
    per update [ms], and the rest of a training step [ms] (one over the training rate, less the update)."""
    text = (DATA / "speed" / "README.md").read_text()
    update = float(re.search(r"gradient update, fused\s+([\d.]+) ms CPU", text).group(1))
    rate = float(re.search(r"training, fused update:\s+([\d.]+) decisions/s", text).group(1))
    return [update, 1000 / rate - update]


@functools.lru_cache(maxsize=1)
def _gaps_at_5s():
    """gap_spread's row 5 s in: its time, the medians of each scene's shortest and longest gap [m] and
    headway [s]."""
    from mergestudy.studies.dial_scenes import gap_spread

    (row,) = [r for r in gap_spread(scenes=100, at_steps=(10,)) if r["time_s"] == 5.0]
    return [row["time_s"], row["gap_min_m"], row["gap_max_m"], row["headway_min_s"], row["headway_max_s"]]


@functools.lru_cache(maxsize=1)
def _staging_env():
    import gymnasium as gym

    import mergelab  # noqa: F401  (registers the environment)

    return gym.make("mergelab/OnRampMerge-v0", config={"density": "medium"})


def _situation1_y(speed: float) -> float:
    """The ego's predicted y after sigma steps of LEFT, from the acceleration lane at ``speed`` beside a
    main-lane car at the same speed (the staged state of lesson 05's section 7)."""
    from mergelab.sim.situation1 import diagnose_situation_1
    from mergelab.ui.widgets.shield_panel import stage

    scene = stage(_staging_env(), ego_x=720.0, ego_lane="merge", ego_speed=speed, others=[(720.0, speed), (660.0, speed)])
    return float(diagnose_situation_1(scene).ego_y)


def _situation1_speed() -> float:
    """The ego speed between 17 and 30 m/s at which :func:`_situation1_y` falls to d_y (bisection)."""
    d_y = _cost("d_y")
    lo, hi = 17.0, 30.0
    for _ in range(20):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if _situation1_y(mid) > d_y else (lo, mid)
    return lo


def _within_seed_sooner():
    """Per training seed of the dial-time runs, how much sooner the risk-90 % policy merges than the risk-10 %
    one: the smallest and the largest."""
    d = sorted(a - b for a, b in zip(_level(TT, "per-level", 10)["time_to_merge"]["per_seed"],
                                     _level(TT, "per-level", 90)["time_to_merge"]["per_seed"]))
    return [d[0], d[-1]]




def _docs(paths) -> dict:
    out = {}
    for path in paths:
        if path.endswith(".ipynb"):
            out[path] = P.notebook_markdown(ROOT / path)
        else:
            out[path] = ((ROOT / path).read_text(encoding="utf-8"), None)
    return out


def test_every_result_like_number_of_the_covered_documents_is_recomputed_a_constant_or_a_listed_non_result():
    problems = P.check(_docs(COVERED), QUOTES)
    assert not problems, "\n" + "\n".join(problems)


def test_every_listed_non_result_and_constant_says_why():
    for q in QUOTES:
        assert q.kind in ("data", "constant", "non-result")
        if q.kind != "data":
            assert q.reason, q
        else:
            assert q.value is not None, q


# ---------------------------------------------------------------- the scanner itself
def test_the_scanner_finds_results_and_lets_names_code_and_blocks_pass():
    text = ("Lesson 06, seed 3 and §5.4 in 2026, version 2.13.0, 400 episodes. It merges in 5.7 s, succeeds "
            "in 99 % and crashes in 3 of 400; `0.57` in code, $x = 0.3$ in maths.\n"
            "<!-- generated by x: data/results/table.md -->\n| 12.5 |\n<!-- end of data/results/table.md -->\n"
            "```\ny = 0.25\n```\nan arXiv id [here](https://arxiv.org/abs/2503.02624), 70 m, −0.01 and 1/3.\n")
    found = [n.text for n in P.numbers(text)]
    assert found == ["5.7", "99", "3", "400", "70", "−0.01", "1", "3"]


def test_the_check_catches_an_uncovered_number_a_wrong_number_and_a_missing_quote(tmp_path):
    doc = "x.md"
    text = "The cost is 0.25 and the merge takes 5.7 s.\nSuccess 99 %.\n"
    docs = {doc: (text, None)}
    ok = [Quote(doc, "cost is 0.25", value=lambda: 0.25, fmt=".2f"),
          Quote(doc, "takes 5.7 s", "constant", value=lambda: 5.7, fmt=".1f", reason="a test"),
          Quote(doc, "Success 99 %", "non-result", reason="a test")]
    assert P.check(docs, ok) == []
    uncovered = P.check(docs, ok[:2])
    assert len(uncovered) == 1 and "x.md, line 2" in uncovered[0] and "'99'" in uncovered[0]
    wrong = P.check(docs, [Quote(doc, "cost is 0.25", value=lambda: 0.251, fmt=".3f"), *ok[1:]])
    assert len(wrong) == 1 and "x.md, line 1" in wrong[0] and "0.251" in wrong[0]
    missing = P.check(docs, [*ok, Quote(doc, "cost is 0.30", value=lambda: 0.3, fmt=".2f")])
    assert len(missing) == 1 and "not found" in missing[0]
    no_reason = P.check(docs, [*ok[:2], Quote(doc, "Success 99 %", "non-result")])
    assert len(no_reason) == 1 and "no reason" in no_reason[0]


def test_a_notebooks_markdown_cells_are_its_prose_and_name_their_cell(tmp_path):
    nb = {"cells": [{"cell_type": "markdown", "source": ["# Lesson\n", "It takes 5.7 s."]},
                    {"cell_type": "code", "source": ["x = 0.25\n"], "outputs": [], "metadata": {},
                     "execution_count": None},
                    {"cell_type": "markdown", "source": "Success 99 %."}],
          "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    path = tmp_path / "n.ipynb"
    path.write_text(json.dumps(nb))
    text, names = P.notebook_markdown(path)
    found = P.numbers(text, names)
    assert [(n.text, n.line) for n in found] == [("5.7", "cell 0, line 2"), ("99", "cell 2, line 1")]


@pytest.mark.parametrize("path", sorted(glob.glob(str(ROOT / "lessons" / "0*.ipynb"))))
def test_every_lesson_reads_as_a_notebook(path):
    text, _ = P.notebook_markdown(path)
    assert text.strip()
