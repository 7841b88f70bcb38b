"""The paper's claims as data, each checked against our runs with its confidence interval (paper §VIII).

A claim ("SACD-λ-TM has a higher success rate than PPO", §VIII-A) becomes comparisons a results table
can decide (the success rate of SACD-λ-TM against PPO's, at each density). The training seed is the unit
of replication: each cell's interval is the t interval over its seeds
(:func:`mergestudy.tables.results_table.results_table`), and each comparison is a seed-level test, Welch's t on
the two sides' per-seed values, one-sided in the claim's direction (:mod:`mergestudy.stats` says why
Welch). A check's verdict is **holds** (the test's p is at most 0.05; for a number of the paper's, it lies
inside our interval; for a goal, the whole interval meets it), **fails** (the intervals separate the
other way; the paper's number lies outside our interval; the interval misses the goal: nothing else),
**undecided** (neither: these seeds and episodes cannot tell, and the check says how many there are) or
**no data** (it names the runs that are missing). The paper's claims of a difference are many checks
of one paper, so they are also read together: Holm's procedure over that family
(:func:`mergestudy.stats.holm`) gives each an adjusted p and a family-wise verdict, beside the per-check one.
Nothing here evaluates a policy: every number is read from files.
How a comparison gets its verdict is :mod:`mergestudy.claims.verdicts`; the σ and generalisation studies'
claims are :mod:`mergestudy.claims.study_claims`, listed here after the others.
"""

from __future__ import annotations

import os
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from mergestudy.paper import tables as paper
from mergestudy.claims.study_claims import check_study_claims
from mergestudy.tables.curves import cumulative_collisions, has_collision_counts, read_log
from mergestudy.stats import ALPHA, check_confidence, holm, seed_interval, welch_test
from mergestudy.claims.verdicts import (DIGITS, LABELS, METRIC_WORDS, SHORT, VERDICTS, Claim, Order,  # noqa: F401
                                   cached_table, fresh_reports)
from mergestudy.claims.verdicts import cell_text as _cell_text
from mergestudy.claims.verdicts import find_cell as _cell
from mergestudy.claims.verdicts import find_row as _row
from mergestudy.claims.verdicts import goal_verdict as _goal_verdict
from mergestudy.claims.verdicts import no_data as _no_data
from mergestudy.claims.verdicts import p_text as _p_text
from mergestudy.claims.verdicts import order_claim as _order
from mergestudy.claims.verdicts import run_label as _label
from mergestudy.claims.verdicts import sample_size as _size
from mergestudy.claims.verdicts import versus as _versus

_TM = "sacd-lag-tm"
ORDERS: tuple[Order, ...] = (
    Order("IV", "§VIII-A, Table IV; §IX",
          "“the superiority of our method regarding success rate, collision rate, and average cost”; “our method "
          "has achieved the minimum collision rate among all baselines”", _TM, ("dueling-dqn", "sacd", "ppo"),
          (("success_rate", True), ("collision_rate", False), ("average_cost", False))),
    Order("V", "§VIII-A, Table V", "“our method can achieve a higher success rate and lower collision rate than the "
          "sample-based method in different densities of traffic”", _TM, ("lattice",),
          (("success_rate", True), ("collision_rate", False))),
    Order("VI-shield", "§VIII-B (ASM), Table VI", "“a higher success rate and lower cost of SACD-λ-TM than SACD-λ” "
          "(SACD-λ has no shield)", _TM, ("sacd-lag",), (("success_rate", True), ("average_cost", False))),
    Order("VI-nstep", "§VIII-B (n-step TD prediction), Table VI", "“SACD-λ-TM has a higher success rate, lower "
          "collision rate ... than the baseline SACD-λ-M” (SACD-λ-M uses one-step targets)", _TM, ("sacd-lag-m",),
          (("success_rate", True), ("collision_rate", False), ("average_cost", False))),
    Order("VI-simple", "§VIII-B (motion prediction module)", "SACD-λ-TM “converges faster and yields a higher reward "
          "than SACD-λ-Simple”, whose shield predicts with simple kinematics instead of the MPC; checked here on "
          "the evaluations", _TM, ("sacd-lag-simple",), (("success_rate", True), ("average_cost", False))),
    Order("VI-constraint", "§VIII-B (safety constraints), Table VI", "“SACD-λ outperforms SACD in terms of success "
          "rate, collision rate, and cost reduction in high-density traffic”", "sacd-lag", ("sacd",),
          (("success_rate", True), ("collision_rate", False), ("average_cost", False)), ("high",)),
    Order("gap", "a reference, not the paper's", "a learned policy should merge more often than the hand-written "
          "gap-following driver (`mergelab evaluate --agent gap`), which does not learn", _TM, ("gap",),
          (("success_rate", True),), paper=False),
    Order("eta", "§VIII-C (cost limit)", "“the average cost is highly sensitive to the value of η ... large η can "
          "lead to ... significant increases in the average cost”", "eta0.001", ("eta0.1",),
          (("average_cost", False),), ("medium",), "sensitivity"),
    Order("dial", "abstract; §I", "“we can ... adjust the safety level of the final policy”: a conservative user "
          "(risk 10 %) gets a safer and slower policy than an aggressive one (risk 90 %)", "risk10", ("risk90",),
          (("average_cost", False), ("average_time_to_merge", True)), ("medium",), "dial"),
)
"""Claims that one method is better than another, per metric and density."""

GOALS = (("row", "§VIII-A, Table IV", "SACD-λ-TM at medium density: 99.5 % success, collision rate 0.005, average "
          "cost 0.02, 11.46 s", "results", _TM, "medium",
          tuple((m, "=", paper.paper_value(_TM, m, "medium")) for m in paper.METRICS)),
         ("horizon-row", "lesson 05 (the horizon shield)", "SACD-λ-TM behind mergelab's horizon shield should keep "
          "the paper's medium-density row: success ≥ 99 %, collision rate ≤ 0.005", "shield", "horizon", "medium",
          (("success_rate", ">=", 99.0), ("collision_rate", "<=", 0.005))))
"""``(id, source, words, part, method, density, ((metric, op, value), ...))``; ``"="``: the paper's ``value``
inside our interval (allowing for its rounding); ``">="`` / ``"<="``: the whole interval meets it."""

TRAINING = {"source": "abstract; §I; §VIII-A (discussion)",
            "words": "“due to the use of risk preference-aware constraints in CMDP and action shielding, we can ... "
                     "reduce safety violations during the training stage”",
            "baseline": ("results", "sacd-lag", "SACD-λ (no shield)"),
            "shielded": (("mpc", "results", _TM, "SACD-λ-TM (the paper's shield)"),
                         ("horizon", "shield", "horizon", "SACD-λ-TM (horizon shield)")),
            "ratio": 0.2}
"""Collisions during training: each shielded method against the unshielded SACD-λ, fewer, and at most
``ratio`` times as many (the horizon shield's aim; the paper's shield measured the same way)."""


def _goal(goal: tuple, table: dict) -> list[Claim]:
    """The numbers of one of :data:`GOALS`, each against our interval."""
    cid, source, words, part, method, density, thresholds = goal
    out = []
    for metric, op, value in thresholds:
        compare = (f"the paper's {METRIC_WORDS[metric]} inside our interval" if op == "=" else
                   f"{METRIC_WORDS[metric]} of {_label(table, method)} {'≥' if op == '>=' else '≤'} {value:g}")
        head = dict(id=f"{cid}-{SHORT[metric]}", source=source, words=words, where=f"{density} density",
                    compare=compare)
        cell = _cell(table, method, metric, density)
        if cell is None:
            out.append(_no_data(head, density, part, [method]))
            continue
        numbers, sizes = _cell_text(table, method, cell, metric), _size(_row(table, method))
        if op != "=":
            verdict, why = _goal_verdict(cell["lo"], cell["hi"], op, value, sizes)
        elif cell["lo"] is None:
            verdict, why = "undecided", f"no interval ({sizes})"
        else:  # the table's paper_outside allows for the paper's rounding
            outside = cell["paper"] == value and cell["paper_outside"]
            verdict, why = ("fails", "the paper's number lies outside our interval") if outside else \
                ("holds", "the paper's number lies inside our interval")
        out.append(Claim(**head, verdict=verdict, numbers=numbers + (f"; paper {value:g}" if op == "=" else ""),
                         why=why))
    return out


def training_collisions(run_dirs: list[Path], budget: float | None = None) -> dict[str, float]:
    """Each run's collisions during training up to ``budget`` env steps (default: its whole log).

    The count is the cumulative count (``crashes_total``, or summed from ``crash`` and ``episodes``:
    :func:`mergestudy.tables.curves.cumulative_collisions`) at the last row of ``<run>/log.csv`` within the budget.

    Returns
    -------
    dict
        ``seed directory name -> collisions``; runs without a countable log or row are left out.
    """
    out = {}
    for d in run_dirs:
        log = read_log(d / "log.csv") if (d / "log.csv").exists() else {}
        if has_collision_counts(log):
            steps, total = cumulative_collisions(log)
            keep = steps <= (np.inf if budget is None else budget)
            if keep.any():
                out[d.name] = float(total[keep][-1])
    return out


def _seed_dirs(base: Path, method: str) -> list[Path]:
    return sorted(p for p in (base / method).glob("seed*") if (p / "log.csv").exists())


def _last_step(run_dir: Path) -> float:
    return float(np.nanmax(read_log(run_dir / "log.csv").get("env_steps", [0.0])))


def _counts(label: str, counts: dict, confidence: float) -> tuple[str, float, float | None, float | None]:
    """The mean over seeds of the counts, its t interval over seeds (two seeds or more, clipped at 0), as text."""
    vals = list(counts.values())
    mean = float(np.mean(vals))
    lo, hi = seed_interval(vals, confidence, (0.0, None)) if len(vals) >= 2 else (None, None)
    txt = f"{label} {mean:.1f}" + (f" [{lo:.1f}, {hi:.1f}]" if lo is not None else "")
    txt += f" ({len(vals)} seed{'s' if len(vals) != 1 else ''}: " + ", ".join(f"{v:g}" for v in vals) + ")"
    return txt, mean, lo, hi


def _training(results_dir: Path, root: Path, confidence: float) -> list[Claim]:
    """Collisions during training of each shielded method of :data:`TRAINING` against SACD-λ, same budget."""
    spec, out, bases = TRAINING, [], {"results": Path(results_dir), "shield": Path(root) / "shield"}
    bpart, bmethod, blabel = spec["baseline"]
    for key, part, method, label in spec["shielded"]:
        found, base_dirs = _seed_dirs(bases[part], method), _seed_dirs(bases[bpart], bmethod)
        budget = min(_last_step(d) for d in found + base_dirs) if found and base_dirs else None
        steps = f"{budget:,.0f}".replace(",", " ") if budget else ""
        head = dict(source=spec["source"], words=spec["words"], where=f"training, first {steps} env steps" if budget
                    else "training")
        fewer = dict(id=f"train-{key}", compare=f"training collisions of {label} < {blabel}",
                     family=part == "results", **head)  # the paper's shield: the paper's claim
        ratio = dict(id=f"train-{key}-ratio", compare=f"training collisions of {label} ≤ {spec['ratio']:g} × "
                     f"{blabel}", **head)
        ours, base = training_collisions(found, budget), training_collisions(base_dirs, budget)
        missing = [f"{p}/{m}/seed<k>/log.csv" for p, m, c in ((part, method, ours), (bpart, bmethod, base)) if not c]
        if missing:
            out += [Claim(**h, verdict="no data", numbers="—", why=f"no training log in {' and '.join(missing)}")
                    for h in (fewer, ratio)]
            continue
        (t1, m1, lo1, hi1), (t0, m0, lo0, hi0) = _counts(label, ours, confidence), _counts(blabel, base, confidence)
        sizes = f"{len(ours)} against {len(base)} seeds"
        test = welch_test(list(ours.values()), list(base.values()), "less") if min(len(ours), len(base)) >= 2 \
            else None
        verdict, why = _versus((lo1, hi1), (lo0, hi0), False, sizes, test)
        out.append(Claim(**fewer, verdict=verdict, numbers=f"{t1}; {t0}", why=why,
                         p=None if test is None else test.p, test="" if test is None else "Welch's t over seeds"))
        rlo = rhi = None
        if None not in (lo1, lo0):  # the ratio's interval from the ends of the two intervals (conservative)
            rlo, rhi = lo1 / hi0 if hi0 else np.inf, hi1 / lo0 if lo0 else np.inf
        verdict, why = _goal_verdict(rlo, rhi, "<=", spec["ratio"], sizes)
        rtxt = f"ratio {m1 / m0 if m0 else np.inf:.2f}" + (f" [{rlo:.2f}, {rhi:.2f}]" if rlo is not None else "")
        out.append(Claim(**ratio, verdict=verdict, numbers=f"{rtxt}; {t1}; {t0}", why=why))
    return out


def check_claims(table: dict, results_dir: str | os.PathLike, root: str | os.PathLike | None = None) -> list[Claim]:
    """Check every claim: :data:`GOALS`, :data:`ORDERS`, :data:`TRAINING` and the studies' claims.

    Parameters
    ----------
    table : dict
        :func:`mergestudy.tables.results_table.results_table` of ``results_dir`` (``<method>/seed<k>/``, whose logs are read).
    root : path, optional
        The data root holding ``shield/``, ``sensitivity/`` and ``dial/`` (cached evaluations and logs; a
        missing folder gives *no data*); default ``results_dir``'s parent.

    Returns
    -------
    list of Claim
        The paper's row, the orders, the other goals, the training collisions, then the σ and generalisation
        studies (:mod:`mergestudy.claims.study_claims`); per metric, partner, density.
    """
    results_dir = Path(results_dir)
    root = results_dir.parent if root is None else Path(root)
    confidence = check_confidence(table["confidence"])
    tables = {"results": table}
    for part in {s.part for s in ORDERS} | {g[3] for g in GOALS}:
        if part not in tables:
            tables[part] = cached_table(root / part, confidence=confidence)[0]
    out = _goal(GOALS[0], table)
    for spec in ORDERS:
        for b in spec.against:
            for metric, higher in spec.metrics:
                out += [_order(spec, tables[spec.part], b, metric, higher, d) for d in spec.densities]
    for goal in GOALS[1:]:
        out += _goal(goal, tables[goal[3]])
    return with_holm(out + _training(results_dir, root, confidence) + check_study_claims(table, root, confidence))


def with_holm(claims: list[Claim], alpha: float = ALPHA) -> list[Claim]:
    """``claims`` with the family-wise reading of each check of the family (:attr:`Claim.family`) that has a p:
    Holm's procedure over all of them (:func:`mergestudy.stats.holm`) sets ``holm_p`` and ``holm_verdict``
    (holds where the adjusted p is at most ``alpha``; fails where the per-check verdict fails; else undecided).
    Checks of the family without a p (no data, no test) get the per-check verdict as their family-wise one."""
    family = [i for i, c in enumerate(claims) if c.family and c.p is not None]
    adjusted, rejected = holm([claims[i].p for i in family], alpha) if family else ([], [])
    out = list(claims)
    for i, adj, rej in zip(family, adjusted, rejected):
        c = claims[i]
        out[i] = replace(c, holm_p=adj, holm_verdict="holds" if rej else "fails" if c.verdict == "fails"
                         else "undecided")
    for i, c in enumerate(out):
        if c.family and c.p is None:
            out[i] = replace(c, holm_verdict=c.verdict if c.verdict in ("no data", "fails") else "undecided")
    return out


def family_summary(claims: list[Claim]) -> dict:
    """How the family of the paper's claims of a difference fares: ``{"checks", "tested", "holds", "holds_holm",
    "fails", "claims", "claims_any_holm", "claims_all_holm"}``: its checks, those with a seed-level test, those
    holding per check and after Holm, those failing; the paper's claims (one per quoted passage) with a check
    in the family, those with at least one check holding after Holm, and those whose every check does."""
    fam = [c for c in claims if c.family]
    groups: dict[tuple, list[Claim]] = {}
    for c in fam:
        groups.setdefault((c.source, c.words), []).append(c)
    return {"checks": len(fam), "tested": sum(c.p is not None for c in fam),
            "holds": sum(c.verdict == "holds" for c in fam), "holds_holm": sum(c.holm_verdict == "holds" for c in fam),
            "fails": sum(c.verdict == "fails" for c in fam), "claims": len(groups),
            "claims_any_holm": sum(any(c.holm_verdict == "holds" for c in g) for g in groups.values()),
            "claims_all_holm": sum(all(c.holm_verdict == "holds" for c in g) for g in groups.values())}


def _reading(c: Claim) -> str:
    """A check's verdict with its family-wise one beside it where that differs."""
    txt = f"**{c.verdict}**"
    if c.holm_verdict is not None and c.holm_verdict != c.verdict:
        txt += f" (Holm: {c.holm_verdict})"
    return txt


def claims_markdown(claims: list[Claim], detail: bool = True, confidence: float = 0.95, header: bool = True) -> str:
    """The checks as Markdown: (with ``header``) a title, the counts per check and after Holm's correction, and
    what the verdicts mean, then per claim its source, the paper's words and either a table of every check
    (``detail``: verdict, one-sided p, Holm-adjusted p and family-wise verdict, numbers, why) or a line per
    comparison (each check's verdict, and its family-wise verdict in brackets where that differs)."""
    pct = f"{100 * check_confidence(confidence):g} %"
    counts = _counts_by_verdict(claims)
    fam = family_summary(claims)
    summary = (f"{len(claims)} checks, read per check: " + ", ".join(f"{v} {n}" for n, v in counts.items()) + ". "
               f"{fam['checks']} of them check the paper's claims of a difference, {fam['tested']} with a seed-level "
               f"test: {fam['holds']} hold per check and {fam['holds_holm']} after Holm's correction over those "
               f"{fam['tested']} ({fam['fails']} fail). Of the paper's {fam['claims']} claims of a difference quoted "
               f"below, {fam['claims_any_holm']} keep at least one check that holds after Holm, and "
               f"{fam['claims_all_holm']} every check.")
    lines = ["### The paper's claims, checked", "", summary, "",
             f"The training seed is the unit of replication: every interval is the {pct} Student t interval over "
             "seeds, and every comparison a seed-level test, Welch's t on the per-seed values, one-sided in the "
             f"claimed direction. holds: its p is at most {ALPHA:g} (for one of the paper's numbers: it lies inside "
             "our interval; for a goal: the whole interval meets it); fails: the intervals separate the other way "
             "(or the paper's number lies outside our interval, or the interval misses the goal); undecided: "
             "neither, so these seeds and episodes cannot tell; no data: a run is missing. In brackets, where it "
             "differs, the reading after Holm's correction over the family of the paper's claims of a difference "
             f"(adjusted p at most {ALPHA:g}), which keeps the chance of any false *holds* among them at 5 %; the "
             "checks of mergelab's own references are outside the family."] if header else []
    groups: dict[tuple, list[Claim]] = {}
    for c in claims:
        groups.setdefault((c.source, c.words), []).append(c)
    for (source, words), group in groups.items():
        lines += ["", f"**{source}**: {words}", ""] if lines else [f"**{source}**: {words}", ""]
        if detail:
            lines += [f"| check | where | verdict | p (one-sided) | Holm p | after Holm | numbers (mean [{pct} "
                      "interval]) | why |", "|---|---|---|---|---|---|---|---|"]
            lines += [f"| {c.compare} | {c.where} | **{c.verdict}** | {'—' if c.p is None else _p_text(c.p)} | "
                      f"{'—' if c.holm_p is None else _p_text(c.holm_p)} | "
                      f"{'—' if c.holm_verdict is None else c.holm_verdict} | {c.numbers} | {c.why} |" for c in group]
        else:
            comps = dict.fromkeys(c.compare for c in group)
            lines += [f"- {comp}: " + "; ".join(f"{c.where.replace(' density', '')} {_reading(c)}" for c in group
                                                 if c.compare == comp) for comp in comps]
    return "\n".join(lines) + "\n"


def claims_json(claims: list[Claim]) -> dict:
    """The checks as a JSON-ready dict: ``{"counts": {verdict: number}, "counts_holm": {verdict: number},
    "family": family_summary, "claims": [Claim fields]}`` (``counts_holm`` over the family only)."""
    fam = [c for c in claims if c.family]
    return {"counts": _counts_by_verdict(claims),
            "counts_holm": {v: sum(c.holm_verdict == v for c in fam) for v in VERDICTS},
            "family": family_summary(claims), "claims": [asdict(c) for c in claims]}


def _counts_by_verdict(claims: list[Claim]) -> dict[str, int]:
    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


__all__ = ["Claim", "GOALS", "ORDERS", "Order", "TRAINING", "VERDICTS", "cached_table", "check_claims",
           "claims_json", "claims_markdown", "family_summary", "fresh_reports", "training_collisions", "with_holm"]
