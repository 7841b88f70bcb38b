"""How one comparison of two runs' numbers gets its verdict: the building blocks of
:mod:`mergestudy.claims.paper_claims` (the paper's claims as data) and :mod:`mergestudy.claims.study_claims` (its σ and
generalisation studies).

A comparison reads two cells of a results table (:func:`mergestudy.tables.results_table.results_table`, from cached
evaluations only: :func:`cached_table`) and says **holds** (the intervals separate in the claimed
direction), **fails** (they separate the other way), **undecided** (they overlap; the check says how many
seeds and episodes each side had) or **no data** (it names the missing runs): :func:`versus`,
:func:`order_claim`. :func:`goal_verdict` does the same for an interval against a fixed goal.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mergestudy.paper import tables as paper
from mergestudy.tables import results_table as R
from mergestudy.stats import separated

VERDICTS = ("holds", "fails", "undecided", "no data")
"""The four verdicts, in the order the summary counts them."""
METRIC_WORDS = {"success_rate": "success %", "collision_rate": "collision rate", "average_cost": "average cost",
                "average_time": "time (start to goal)", "average_time_to_merge": "time to merge"}
SHORT = {"success_rate": "success", "collision_rate": "collision", "average_cost": "cost", "average_time": "time",
         "average_time_to_merge": "merge"}
"""Metric names in claim ids."""
DIGITS = {"success_rate": 1, "collision_rate": 3, "average_cost": 3, "average_time": 2, "average_time_to_merge": 2}
"""Decimals of the numbers a check prints (as ``mergelab table`` prints them)."""
LABELS = {"gap": "gap driver", "lattice": "Lattice", "sacd-lag-simple": "SACD-λ-Simple", "eta0.1": "η = 0.1",
          "eta0.001": "η = 0.001", "risk10": "risk 10 %", "risk90": "risk 90 %", "horizon": "SACD-λ-TM, horizon shield"}
"""Names of runs that their table does not name well (a driver's or a study's directory name)."""


@dataclass(frozen=True)
class Claim:
    """One checked comparison.

    Attributes
    ----------
    id : str — stable name: claim, metric, partner, density (``"IV-success-ppo-high"``).
    source, words : str — where the paper says it (section, table) and its words, quoted or paraphrased.
    compare, where : str — what we compare (``"success % of SACD-λ-TM > PPO"``); the density or training budget.
    verdict : str — one of :data:`VERDICTS`.
    numbers, why : str — our numbers with intervals (the paper's where the claim is a number); the reason
        for the verdict (which intervals separate or overlap, seeds and episodes, which runs are missing).
    """

    id: str
    source: str
    words: str
    compare: str
    where: str
    verdict: str
    numbers: str
    why: str


@dataclass(frozen=True)
class Order:
    """A claim that ``a``'s metric is higher (``True`` beside it) or lower than each of ``against``'s; the runs
    live in ``part`` of the data root: ``results`` (the table given to :func:`check_claims`), ``sensitivity``
    or ``dial`` (their cached evaluations)."""

    id: str
    source: str
    words: str
    a: str
    against: tuple[str, ...]
    metrics: tuple[tuple[str, bool], ...]
    densities: tuple[str, ...] = paper.DENSITIES
    part: str = "results"



def fresh_reports(runs: list[R.Run], densities=paper.DENSITIES) -> dict:
    """The cached evaluations of ``runs`` (:func:`mergestudy.tables.results_table.load_evaluations`), leaving out any
    of an earlier policy (:func:`mergestudy.tables.results_table.evaluated_policy`: matched by the training metadata the
    report records, not by file times, which a fresh clone sets alike)."""
    reports, run_of = R.load_evaluations(runs, densities), {(r.method, r.seed): r for r in runs}
    return {k: rep for k, rep in reports.items() if run_of[k[:2]].agent or R.evaluated_policy(
        rep, R.eval_path(run_of[k[:2]], k[2]), run_of[k[:2]].path / "policy.pt")}


def cached_table(directory: str | os.PathLike, densities=paper.DENSITIES,
                 confidence: float = 0.95) -> tuple[dict, list[R.Run]]:
    """The results table of ``directory`` from its cached evaluations only (nothing is evaluated).

    Returns
    -------
    (table, skipped)
        :func:`mergestudy.tables.results_table.results_table` of the runs with a cached evaluation (empty when
        ``directory`` does not exist), and the runs left out because they have none.
    """
    directory = Path(directory)
    runs = R.discover_runs(directory) if directory.is_dir() else []
    reports = fresh_reports(runs, densities)
    have = [r for r in runs if any((r.method, r.seed, d) in reports for d in densities)]
    skipped = [r for r in runs if r not in have]
    return R.results_table(have, reports, densities, confidence=confidence), skipped


def find_row(table: dict, method: str) -> dict | None:
    return next((r for r in table["methods"] if r["method"] == method), None)


def run_label(table: dict, method: str) -> str:
    row, ref = find_row(table, method), paper.paper_row(method)
    return LABELS.get(method) or (row["label"] if row is not None and row["label"] != method else None) or (
        ref.label.replace(" (ours)", "") if ref is not None else method)


def sample_size(row: dict) -> str:
    seeds = [s for s in row["seeds"] if s is not None]
    eps = "/".join(str(e) for e in row["episodes"]) or "0"
    return (f"{len(seeds)} seed{'s' if len(seeds) != 1 else ''}" if seeds else "one run") + f" × {eps} episodes"


def cell_text(table: dict, method: str, cell: dict, metric: str) -> str:
    """``label mean [lo, hi] (seeds × episodes)``."""
    f = lambda v: f"{v:.{DIGITS[metric]}f}"  # noqa: E731
    txt = f"{run_label(table, method)} {f(cell['mean'])}" + (f" [{f(cell['lo'])}, {f(cell['hi'])}]" if cell["lo"]
                                                         is not None else "")
    return txt + f" ({sample_size(find_row(table, method))})"


def find_cell(table: dict, method: str, metric: str, density: str) -> dict | None:
    """The cell of ``method`` at ``density``, or None where it has no value."""
    row = find_row(table, method)
    cell = row["cells"][metric][density] if row is not None and density in table["densities"] else None
    return cell if cell is not None and cell["mean"] is not None else None


def versus(a: tuple, b: tuple, higher: bool, sizes: str) -> tuple[str, str]:
    """Verdict of "``a`` is higher (``higher``) or lower than ``b``" from two intervals ``(lo, hi)``."""
    if not separated(a, b):  # or one of them has no interval
        return "undecided", f"the intervals overlap ({sizes})" if None not in (*a, *b) else f"no interval ({sizes})"
    if (a[0] > b[1]) == higher:
        return "holds", "the intervals separate in the claimed direction"
    return "fails", "the intervals separate in the other direction"


def goal_verdict(lo: float | None, hi: float | None, op: str, value: float, sizes: str) -> tuple[str, str]:
    """Verdict of "the value is ``op`` (``>=`` or ``<=``) ``value``" from its interval."""
    if lo is None:
        return "undecided", f"no interval ({sizes})"
    meets, misses = (lo >= value, hi < value) if op == ">=" else (hi <= value, lo > value)
    if meets or misses:
        return "holds" if meets else "fails", f"the whole interval {'meets' if meets else 'misses'} the goal"
    return "undecided", f"the interval straddles the goal ({sizes})"


def no_data(head: dict, density: str, part: str, methods: list[str]) -> Claim:
    where = [f"{part}/{m}/" + ("" if m in ("gap", "lattice") else "seed<k>/") for m in methods]
    return Claim(**head, verdict="no data", numbers="—", why=f"no evaluation at {density} density in "
                 + " and ".join(where))


def order_claim(spec: Order, table: dict, b: str, metric: str, higher: bool, density: str) -> Claim:
    """One comparison of an :class:`Order` (``a`` against ``b``) from the cells of ``table``."""
    head = dict(id=f"{spec.id}-{SHORT[metric]}-{b}-{density}", source=spec.source, words=spec.words,
                compare=f"{METRIC_WORDS[metric]} of {run_label(table, spec.a)} {'>' if higher else '<'} "
                        f"{run_label(table, b)}", where=f"{density} density")
    ca, cb = find_cell(table, spec.a, metric, density), find_cell(table, b, metric, density)
    if ca is None or cb is None:
        return no_data(head, density, spec.part, [m for m, c in ((spec.a, ca), (b, cb)) if c is None])
    sizes = f"{sample_size(find_row(table, spec.a))} against {sample_size(find_row(table, b))}"
    verdict, why = versus((ca["lo"], ca["hi"]), (cb["lo"], cb["hi"]), higher, sizes)
    if verdict != "undecided" and "seeds_lo" in ca and "seeds_lo" in cb and not separated(
            (ca["seeds_lo"], ca["seeds_hi"]), (cb["seeds_lo"], cb["seeds_hi"])):
        why += "; the bootstrap over seeds of the per-seed rates overlaps (the seeds differ more than episodes do)"
    return Claim(**head, verdict=verdict, numbers=f"{cell_text(table, spec.a, ca, metric)}; "
                 f"{cell_text(table, b, cb, metric)}", why=why)


__all__ = ["Claim", "DIGITS", "LABELS", "METRIC_WORDS", "Order", "SHORT", "VERDICTS", "cached_table", "cell_text",
           "find_cell", "find_row", "fresh_reports", "goal_verdict", "no_data", "order_claim", "run_label",
           "sample_size", "versus"]
