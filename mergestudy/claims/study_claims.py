"""The paper's claims about its two studies of SACD-λ-TM, checked like :mod:`mergestudy.claims.paper_claims`
(which lists them with the rest).

**Sensitivity to the prediction coefficient σ** (§VIII-C, the paper's σ figure of training curves):
“a larger σ leads to faster learning but results in higher variability across the random seeds ...
a smaller σ can slow down the training process. However, with ... σ = 5, the model can learn faster
and achieve the best performance regarding the average cost and the average reward.” The runs are
``sensitivity/sigma<value>/seed<k>/`` and, for σ = 5, the main runs ``results/sacd-lag-tm``.
Read from the training logs, as the paper reads its figure:

* *learning speed*: each seed's mean greedy success over the evaluations during training
  (``eval_log.csv``, up to the budget every run reached: the normalised area under its learning curve);
* *final return* and *final cost*: each seed's mean of the logged training episodes' return and cost
  (``log.csv``) over the last :data:`FINAL_WINDOW` env steps of that budget;
* *variability*: the ratio of the seed-to-seed variances of the final return, with the F interval
  and the one-sided F test (it assumes the seeds' values are normal; five seeds separate only a ratio
  of about ten).

Means carry their Student-t intervals over seeds (as the σ figures draw them) and are compared by
Welch's t test on the per-seed values, as every comparison of :mod:`mergestudy.claims.verdicts` is. The
final evaluations (every σ evaluated behind the paper's σ = 5 shield) give one more check: the average
cost at medium density.

**Generalisation** (§VIII-D): the agent trained at low density has “the highest success ratio ... in
the low traffic, which is 99.5 %”, and “the agent trained in the medium traffic density has the best
performance”. The runs are ``generalisation/train-<density>/seed<k>/`` and, trained at medium, the
main runs; success rates are means over seeds with their t intervals, as in the results table. The agent
trained at low density is the same policies tested at two densities, so its two densities are compared
by the paired t test of their per-seed rates; different training densities by Welch's test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mergelab.sim.density import DENSITY_NAMES
from mergestudy.claims import verdicts as V
from mergestudy.tables.curves import parameter_groups, read_log
from mergestudy.stats import (ALPHA, SeedTest, paired_test, seed_interval, variance_ratio_test,
                              welch_test)

MAIN = "sacd-lag-tm"
"""The main runs: σ = 5 and trained at medium density."""
SIGMA_SOURCE = "§VIII-C (prediction coefficient σ), training curves"
SIGMA_WORDS = ("“a larger σ leads to faster learning but results in higher variability across the random seeds ... "
               "a smaller σ can slow down the training process. However, with an appropriate prediction coefficient "
               "of σ = 5, the model can learn faster and achieve the best performance regarding the average cost "
               "and the average reward” (σ = 5: the main runs of SACD-λ-TM)")
SIGMA_EVAL_WORDS = ("σ = 5 gives “the best performance regarding the average cost”, checked on the final evaluations "
                    "(every policy behind the paper's σ = 5 shield)")
GEN_SOURCE = "§VIII-D (generalisation), success rates"
GEN_LOW_WORDS = ("the agent trained at low density: “the highest success ratio occurs in the low traffic, which is "
                 "99.5 %”")
GEN_MEDIUM_WORDS = "“the agent trained in the medium traffic density has the best performance”"
GEN_LOW_PAPER = 99.5
"""The paper's success rate of the agent trained and tested at low density (§VIII-D)."""
FINAL_WINDOW = 10_000
"""Env steps at the end of the common budget whose logged episodes give the final return and cost."""
SIGMA_LABELS = {"sigma1": "σ = 1", "sigma5": "σ = 5", "sigma10": "σ = 10"}
TRAIN_LABELS = {f"train-{d}": f"trained at {d}" for d in DENSITY_NAMES}


# ---------------------------------------------------------------- the runs
def _with_main(part: dict, results: dict, key: str, label: str, labels: dict) -> dict:
    """``part``'s table with the main runs' row of ``results`` added as ``key`` (unless ``part`` has one),
    every row labelled from ``labels``."""
    rows = [dict(r, label=labels.get(r["method"], r["method"])) for r in part["methods"]]
    main = next((r for r in results["methods"] if r["method"] == MAIN), None)
    if main is not None and not any(r["method"] == key for r in rows):
        rows.append(dict(main, method=key, label=label))
    return {**part, "methods": rows}


def _sigma_dirs(root: Path) -> dict[str, list[Path]]:
    """``sigma<value> -> seed directories with a training log``, from :func:`mergestudy.tables.curves.parameter_groups`
    (σ = 5: the main runs)."""
    return {key: [r.path for r in runs if (r.path / "log.csv").exists()]
            for _, key, runs in parameter_groups(root, "sigma")}


# ---------------------------------------------------------------- from the training logs
def learning_speed(run_dir: Path, budget: float) -> float | None:
    """Mean greedy success (%) over the run's evaluations during training up to ``budget`` env steps."""
    path = run_dir / "eval_log.csv"
    log = read_log(path) if path.exists() else {}
    if "success_rate" not in log or "env_steps" not in log:
        return None
    keep = log["env_steps"] <= budget
    return float(np.mean(log["success_rate"][keep])) if keep.any() else None


def final_training(run_dir: Path, column: str, budget: float, window: float = FINAL_WINDOW) -> float | None:
    """Mean of ``log.csv``'s ``column`` (episode return or cost) over the rows in ``(budget - window, budget]``."""
    log = read_log(run_dir / "log.csv")
    if column not in log or "env_steps" not in log:
        return None
    steps, vals = log["env_steps"], log[column]
    keep = (steps > budget - window) & (steps <= budget) & np.isfinite(vals)
    return float(np.mean(vals[keep])) if keep.any() else None


def _budget(dirs: dict[str, list[Path]]) -> float | None:
    ends = [float(np.nanmax(read_log(d / "log.csv").get("env_steps", [np.nan]))) for ds in dirs.values() for d in ds]
    ends = [e for e in ends if np.isfinite(e)]
    return min(ends) if ends else None


def _per_seed(dirs: list[Path], value) -> dict[str, float]:
    return {d.name: v for d in dirs if (v := value(d)) is not None}


def _summary(label: str, vals: dict, digits: int, confidence: float,
             bounds: tuple[float | None, float | None] = (None, None)) -> tuple[str, tuple]:
    """``label mean [lo, hi] (n seeds: values)`` and ``(lo, hi)``, the Student-t interval over seeds clipped to
    ``bounds`` (:func:`mergelab.core.intervals.seed_interval`, as the σ figures draw it)."""
    x = list(vals.values())
    lo, hi = seed_interval(x, confidence, bounds) if len(x) >= 2 else (None, None)
    f = lambda v: f"{v:.{digits}f}"  # noqa: E731
    txt = f"{label} {f(float(np.mean(x)))}" + (f" [{f(lo)}, {f(hi)}]" if lo is not None else "")
    return txt + f" ({len(x)} seed{'s' if len(x) != 1 else ''}: " + ", ".join(f(v) for v in x) + ")", (lo, hi)


def _log_claim(cid: str, compare: str, where: str, a: tuple, b: tuple, higher: bool, digits: int,
               confidence: float, words: str = SIGMA_WORDS,
               bounds: tuple[float | None, float | None] = (None, None)) -> V.Claim:
    """``a`` (label, per-seed values) against ``b``: higher (``higher``) or lower, by Welch's test on the
    per-seed values (:func:`mergestudy.claims.verdicts.versus`)."""
    head = dict(id=cid, source=SIGMA_SOURCE, words=words, compare=compare, where=where, family=True)
    missing = [lab for lab, vals in (a, b) if not vals]
    if missing:
        return V.Claim(**head, verdict="no data", numbers="—", why=f"no training log of {' and '.join(missing)}")
    (ta, ia), (tb, ib) = _summary(*a, digits, confidence, bounds), _summary(*b, digits, confidence, bounds)
    test = welch_test(list(a[1].values()), list(b[1].values()), "greater" if higher else "less") \
        if min(len(a[1]), len(b[1])) >= 2 else None
    verdict, why = V.versus(ia, ib, higher, f"{len(a[1])} against {len(b[1])} seeds", test)
    return V.Claim(**head, verdict=verdict, numbers=f"{ta}; {tb}", why=why, p=None if test is None else test.p,
                   test="" if test is None else "Welch's t over seeds")


def sigma_log_values(root: str | Path) -> dict:
    """The σ study's values from the training logs: ``{"budget", "speed", "return", "cost"}``, the common
    budget (the fewest env steps any run reached, None without logs) and per value ``{sigma<v>: {seed
    directory: value}}`` (:func:`learning_speed`, :func:`final_training` at that budget)."""
    dirs = _sigma_dirs(Path(root))
    budget = _budget(dirs)

    def per(value):
        return {k: _per_seed(ds, value) if budget else {} for k, ds in dirs.items()}

    return {"budget": budget, "speed": per(lambda d: learning_speed(d, budget)),
            "return": per(lambda d: final_training(d, "return", budget)),
            "cost": per(lambda d: final_training(d, "cost", budget))}


def sigma_eval_table(results: dict, root: str | Path, confidence: float = 0.95) -> dict:
    """The results table of ``root/sensitivity``'s cached evaluations with the main runs' row of ``results``
    as σ = 5 (``sigma5``), every row labelled ``σ = <v>``."""
    return _with_main(V.cached_table(Path(root) / "sensitivity", confidence=confidence)[0], results, "sigma5",
                      SIGMA_LABELS["sigma5"], SIGMA_LABELS)


def generalisation_table(results: dict, root: str | Path, confidence: float = 0.95) -> dict:
    """The results table of ``root/generalisation``'s cached evaluations with the main runs' row of ``results``
    as trained at medium (``train-medium``), every row labelled ``trained at <density>``."""
    return _with_main(V.cached_table(Path(root) / "generalisation", confidence=confidence)[0], results,
                      "train-medium", TRAIN_LABELS["train-medium"], TRAIN_LABELS)


def _sigma_logs(root: Path, confidence: float) -> list[V.Claim]:
    logs = sigma_log_values(root)
    budget, speed, ret, cost = logs["budget"], logs["speed"], logs["return"], logs["cost"]
    steps = f"{budget:,.0f}".replace(",", " ") if budget else ""
    where = f"training, first {steps} env steps" if budget else "training"
    lab = lambda k: SIGMA_LABELS.get(k, k)  # noqa: E731
    g = lambda table, k: (lab(k), table.get(k, {}))  # noqa: E731
    window = f"{FINAL_WINDOW:,}".replace(",", " ")
    pct = (0.0, 100.0)
    out = [_log_claim("sigma-faster-sigma10", "learning speed (mean greedy success % during training) of σ = 10 > "
                      "σ = 5", where, g(speed, "sigma10"), g(speed, "sigma5"), True, 1, confidence, bounds=pct),
           _log_claim("sigma-faster-sigma1", "learning speed (mean greedy success % during training) of σ = 5 > "
                      "σ = 1", where, g(speed, "sigma5"), g(speed, "sigma1"), True, 1, confidence, bounds=pct)]
    for other in ("sigma1", "sigma10"):
        out.append(_log_claim(f"sigma-best-return-{other}", f"final training return (last {window} env steps) of "
                              f"σ = 5 > {lab(other)}", where, g(ret, "sigma5"), g(ret, other), True, 2, confidence))
    for other in ("sigma1", "sigma10"):
        out.append(_log_claim(f"sigma-best-cost-{other}", f"final training cost (last {window} env steps) of "
                              f"σ = 5 < {lab(other)}", where, g(cost, "sigma5"), g(cost, other), False, 3, confidence,
                              bounds=(0.0, None)))
    out.append(_spread(ret.get("sigma10", {}), ret.get("sigma5", {}), where, window, confidence))
    return out


def _spread(a: dict, b: dict, where: str, window: str, confidence: float) -> V.Claim:
    head = dict(id="sigma-spread-sigma10", source=SIGMA_SOURCE, words=SIGMA_WORDS, where=where, family=True,
                compare=f"seed-to-seed variance of the final training return (last {window} env steps) of σ = 10 > "
                        "σ = 5")
    if len(a) < 2 or len(b) < 2:
        return V.Claim(**head, verdict="no data", numbers="—",
                       why=f"{len(a)} and {len(b)} seeds with a training log; the variance ratio needs 2 on each side")
    sd = lambda v: float(np.std(list(v.values()), ddof=1))  # noqa: E731
    try:
        f = variance_ratio_test(list(a.values()), list(b.values()), confidence)
    except ValueError as err:
        return V.Claim(**head, verdict="undecided", numbers="—", why=str(err))
    sizes = f"{len(a)} against {len(b)} seeds"
    if f["p"] <= ALPHA:
        verdict, why = "holds", f"one-sided p {V.p_is(f['p'])} (F test of the variance ratio; {sizes})"
    elif f["hi"] < 1.0:
        verdict, why = "fails", f"the F interval of the ratio lies below 1 ({sizes})"
    else:
        verdict, why = "undecided", f"one-sided p {V.p_is(f['p'])} (F test); the F interval holds 1 ({sizes})"
    return V.Claim(**head, verdict=verdict, numbers=f"ratio {f['ratio']:.2f} [{f['lo']:.2f}, {f['hi']:.2f}]; "
                   f"standard deviation σ = 10 {sd(a):.2f} ({len(a)} seeds), σ = 5 {sd(b):.2f} ({len(b)} seeds)",
                   why=why, p=f["p"], test="F test of the variance ratio")


# ---------------------------------------------------------------- from the final evaluations
def _sigma_eval(results: dict, root: Path, confidence: float) -> list[V.Claim]:
    table = sigma_eval_table(results, root, confidence)
    spec = V.Order("sigma-eval", "§VIII-C (prediction coefficient σ), final evaluations", SIGMA_EVAL_WORDS,
                   "sigma5", ("sigma1", "sigma10"), (("average_cost", False),), ("medium",), "sensitivity")
    return [V.order_claim(spec, table, b, "average_cost", False, "medium") for b in spec.against]


def _generalisation(results: dict, root: Path, confidence: float) -> list[V.Claim]:
    table = generalisation_table(results, root, confidence)
    out = []
    low = V.find_cell(table, "train-low", "success_rate", "low")
    for test in ("medium", "high"):
        head = dict(id=f"gen-low-{test}", source=GEN_SOURCE, words=GEN_LOW_WORDS, where="trained at low density",
                    compare=f"success % of the agent trained at low: tested at low > tested at {test}", family=True)
        other = V.find_cell(table, "train-low", "success_rate", test)
        if low is None or other is None:
            out.append(V.no_data(head, "low" if low is None else test, "generalisation", ["train-low"]))
            continue
        size = V.sample_size(V.find_row(table, "train-low"))
        a, b = low.get("per_seed") or [], other.get("per_seed") or []
        seeds = V.find_row(table, "train-low")["seeds"]
        if len(a) == len(b) == len(seeds) >= 2:  # the same policies at two densities: paired by seed
            t = paired_test(a, b, "greater")
            res, name = SeedTest(t.mean, t.statistic, t.df, t.p, "greater", "paired"), "paired t over seeds"
        else:
            res, name = V.cell_test(low, other, True), "Welch's t over seeds"
        verdict, why = V.versus((low["lo"], low["hi"]), (other["lo"], other["hi"]), True, f"{size} at each density",
                                res, name)
        f = lambda c: f"{c['mean']:.1f}" + (f" [{c['lo']:.1f}, {c['hi']:.1f}]" if c["lo"] is not None else "")  # noqa: E731
        out.append(V.Claim(**head, verdict=verdict, numbers=f"at low {f(low)}; at {test} {f(other)} ({size})",
                           why=why, p=None if res is None else res.p, test="" if res is None else name))
    head = dict(id="gen-low-paper", source=GEN_SOURCE, words=GEN_LOW_WORDS, where="trained and tested at low density",
                compare="the paper's success % inside our interval")
    if low is None:
        out.append(V.no_data(head, "low", "generalisation", ["train-low"]))
    elif low["lo"] is None:
        out.append(V.Claim(**head, verdict="undecided", numbers=V.cell_text(table, "train-low", low, "success_rate"),
                           why="no interval"))
    else:  # the paper prints one decimal: allow for its rounding
        inside = low["lo"] - 0.05 <= GEN_LOW_PAPER <= low["hi"] + 0.05
        out.append(V.Claim(**head, verdict="holds" if inside else "fails",
                           numbers=f"{V.cell_text(table, 'train-low', low, 'success_rate')}; paper {GEN_LOW_PAPER:g}",
                           why=f"the paper's number lies {'inside' if inside else 'outside'} our interval"))
    spec = V.Order("gen-medium", GEN_SOURCE, GEN_MEDIUM_WORDS, "train-medium", ("train-low", "train-high"),
                   (("success_rate", True),), DENSITY_NAMES, "generalisation")
    for b in spec.against:
        out += [V.order_claim(spec, table, b, "success_rate", True, d) for d in spec.densities]
    return out


def check_study_claims(results: dict, root: str | Path, confidence: float = 0.95) -> list[V.Claim]:
    """Every check of the σ study (training logs, then final evaluations) and of the generalisation study.

    Parameters
    ----------
    results : the results table of ``root/results`` (its ``sacd-lag-tm`` row is σ = 5 and trained at medium).
    root : the data root holding ``results/``, ``sensitivity/`` and ``generalisation/`` (missing runs give
        *no data*).
    """
    root = Path(root)
    return (_sigma_logs(root, confidence) + _sigma_eval(results, root, confidence)
            + _generalisation(results, root, confidence))


__all__ = ["FINAL_WINDOW", "SIGMA_LABELS", "TRAIN_LABELS", "check_study_claims", "final_training",
           "generalisation_table", "learning_speed", "sigma_eval_table", "sigma_log_values"]
