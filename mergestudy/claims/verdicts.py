"""How one comparison of two runs' numbers gets its verdict: the building blocks of
:mod:`mergestudy.claims.paper_claims` (the paper's claims as data) and :mod:`mergestudy.claims.study_claims` (its σ and
generalisation studies).

A comparison reads two cells of a results table (:func:`mergestudy.tables.results_table.results_table`, from cached
evaluations only: :func:`cached_table`), whose intervals are t intervals over training seeds, and tests it at
the level of the seed (:func:`cell_test`: Welch's t test on the two cells' per-seed values, one-sided in the
claimed direction; a side of one run contributes its evaluation noise). It says **holds** (the test's
one-sided p is at most :data:`mergestudy.stats.ALPHA`), **fails** (the two intervals separate the other
way), **undecided** (neither: these seeds and episodes cannot tell; the check says how many there are) or
**no data** (it names the missing runs): :func:`versus`, :func:`order_claim`. :func:`goal_verdict` reads an
interval against a fixed goal. A check of one of the paper's claims of a difference is in the *family*
that :func:`mergestudy.claims.paper_claims.check_claims` corrects with Holm's procedure.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mergestudy.paper import tables as paper
from mergestudy.tables import results_table as R
from mergestudy.stats import ALPHA, SeedTest, separated, welch_test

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
        for the verdict (the test's p, which intervals separate, seeds and episodes, which runs are missing).
    p : float or None — the one-sided p of the seed-level test, where the check has one.
    test : str — which test gave ``p`` (``""`` for none).
    family : bool — whether the check is one of the paper's claims of a difference, corrected together
        with the others by Holm's procedure.
    holm_p : float or None — the Holm-adjusted p (family checks with a p).
    holm_verdict : str or None — the verdict read at the family-wise level: **holds** where ``holm_p`` is at
        most :data:`mergestudy.stats.ALPHA`, **fails** as the per-check verdict does (intervals separated the
        other way do not depend on how many checks were made), otherwise **undecided**; None outside the
        family.
    """

    id: str
    source: str
    words: str
    compare: str
    where: str
    verdict: str
    numbers: str
    why: str
    p: float | None = None
    test: str = ""
    family: bool = False
    holm_p: float | None = None
    holm_verdict: str | None = None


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
    paper: bool = True
    """Whether the claim is the paper's (its checks join the family that Holm's procedure corrects)."""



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


def p_text(p: float) -> str:
    """A p-value as a check prints it: two significant digits, ``< 0.0001`` below that."""
    return "< 0.0001" if p < 1e-4 else f"{p:.2g}"


def p_is(p: float) -> str:
    """``= 0.21`` or ``< 0.0001``: a p-value after the letter p."""
    txt = p_text(p)
    return txt if txt.startswith("<") else f"= {txt}"


def cell_test(ca: dict, cb: dict, higher: bool) -> SeedTest | None:
    """Welch's t test of "``ca`` is higher (``higher``) or lower than ``cb``" on the two cells' per-seed values
    (:func:`mergestudy.stats.welch_test`); a cell of one run enters with its evaluation noise (its per-episode
    standard deviation). None where a side has neither two seeds nor an episode spread."""
    sides = []
    for c in (ca, cb):
        per_seed = c.get("per_seed") or []
        if len(per_seed) >= 2:
            sides.append((per_seed, None, None))
        elif len(per_seed) == 1 and c.get("episode_sd") is not None and c.get("n_episodes", 0) >= 2:
            sides.append((per_seed, c["episode_sd"], c["n_episodes"]))
        else:
            return None
    (a, sa, na), (b, sb, nb) = sides
    return welch_test(a, b, "greater" if higher else "less", a_sd=sa, a_n=na, b_sd=sb, b_n=nb)


def versus(a: tuple, b: tuple, higher: bool, sizes: str, test: SeedTest | None = None,
           test_name: str = "Welch's t over seeds") -> tuple[str, str]:
    """Verdict of "``a`` is higher (``higher``) or lower than ``b``" from a seed-level ``test`` and the two
    intervals ``(lo, hi)``: holds where the test's one-sided p is at most :data:`mergestudy.stats.ALPHA`,
    fails where the intervals separate the other way, else undecided."""
    said = f"one-sided p {p_is(test.p)} ({test_name})" if test is not None else "no seed-level test"
    if test is not None and test.p <= ALPHA:
        return "holds", said + (", and the intervals separate" if separated(a, b) else ", though the intervals "
                                "overlap")
    if separated(a, b) and (a[0] > b[1]) != higher:
        return "fails", "the intervals separate in the other direction"
    if None in (*a, *b):
        return "undecided", f"{said}; no interval ({sizes})"
    return "undecided", f"{said}; the intervals {'overlap' if not separated(a, b) else 'separate'} ({sizes})"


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
                        f"{run_label(table, b)}", where=f"{density} density", family=spec.paper)
    ca, cb = find_cell(table, spec.a, metric, density), find_cell(table, b, metric, density)
    if ca is None or cb is None:
        return no_data(head, density, spec.part, [m for m, c in ((spec.a, ca), (b, cb)) if c is None])
    sizes = f"{sample_size(find_row(table, spec.a))} against {sample_size(find_row(table, b))}"
    test = cell_test(ca, cb, higher)
    name = "Welch's t over seeds" if min(len(ca["per_seed"]), len(cb["per_seed"])) >= 2 else \
        "Welch's t, a run of one seed entering with its evaluation noise"
    verdict, why = versus((ca["lo"], ca["hi"]), (cb["lo"], cb["hi"]), higher, sizes, test, name)
    return Claim(**head, verdict=verdict, numbers=f"{cell_text(table, spec.a, ca, metric)}; "
                 f"{cell_text(table, b, cb, metric)}", why=why, p=None if test is None else test.p,
                 test="" if test is None else name)


__all__ = ["Claim", "DIGITS", "LABELS", "METRIC_WORDS", "Order", "SHORT", "VERDICTS", "cached_table", "cell_test",
           "cell_text", "find_cell", "find_row", "fresh_reports", "goal_verdict", "no_data", "order_claim", "p_is", "p_text",
           "run_label", "sample_size", "versus"]
