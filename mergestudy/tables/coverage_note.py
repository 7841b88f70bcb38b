"""How well a results table's interval covers: the check its footnote states.

The table's intervals over seeds are Student t intervals of a handful of per-seed values. How close they
come to their nominal coverage depends on how the seeds spread, so the table measures it on its own
runs: the spread between seeds of one cell (:data:`COVERAGE_REFERENCE`) sets simulated results of three
and five seeds (:func:`mergestudy.stats.coverage_check`), and the footnote says how often the t interval
and, for contrast, a Wilson interval of the episodes pooled over the seeds hold the truth.
"""

from __future__ import annotations

from typing import Iterable

from mergestudy.stats import coverage_check

RATE_SCALES = {"success_rate": 100.0, "collision_rate": 1.0}
"""The rates of a table and the scale of their reported numbers (success in %)."""
RATE_WORDS = {"success_rate": "success %", "collision_rate": "collision rate"}
"""How the footnote names them."""
COVERAGE_REFERENCE = ("sacd-lag-tm", "medium", "success_rate")
"""The cell whose spread between seeds the table's coverage check simulates: the paper's method's success
at the density it trains at (method, density, metric)."""
COVERAGE_SEEDS = (3, 5)
"""Seeds per simulated result in the coverage check (the campaign's groups have three or five)."""


def table_coverage(table: dict, reference: tuple[str, str, str] = COVERAGE_REFERENCE,
                   seeds: Iterable[int] = COVERAGE_SEEDS) -> dict | None:
    """How often the table's interval covers the truth on runs spread as ``reference``'s seeds are
    (:func:`mergestudy.stats.coverage_check` of that cell's per-seed rates): ``{"method", "density", "metric",
    "mean", "between_sd", "episodes", "coverage": {seeds: {"t", "wilson"}}}``, or None where the cell cannot
    set it (fewer than three seeds, unequal episodes, no spread)."""
    method, density, metric = reference
    row = next((r for r in table["methods"] if r["method"] == method), None)
    if row is None or density not in table["densities"] or metric not in RATE_SCALES:
        return None
    cell, scale = row["cells"][metric][density], RATE_SCALES[metric]
    per_seed = [v / scale for v in cell.get("per_seed") or []]
    if len(per_seed) < 3 or cell["n_episodes"] % len(per_seed):
        return None
    check = coverage_check(per_seed, cell["n_episodes"] // len(per_seed), seeds, table["confidence"])
    return None if check is None else {"method": method, "density": density, "metric": metric, **check}


def coverage_text(table: dict) -> str:
    """The footnote's sentences on the coverage of :func:`table_coverage` (``""`` where the table has none)."""
    cov = table.get("coverage")
    if not cov:
        return ""
    label = next(r["label"] for r in table["methods"] if r["method"] == cov["method"])
    ns = sorted(cov["coverage"], key=int)
    pct = lambda v: f"{100 * v:.0f} %"  # noqa: E731
    seeds = " and ".join(str(n) for n in ns)
    return (f" How well it covers: on simulated runs whose seeds spread as {label}'s {RATE_WORDS[cov['metric']]} at "
            f"{cov['density']} density does (a standard deviation of {100 * cov['between_sd']:.1f} points between "
            f"seeds beyond the evaluation noise, estimated from the committed evaluations; {cov['episodes']} episodes "
            f"per seed), the t interval holds the true mean in {' and '.join(pct(cov['coverage'][n]['t']) for n in ns)}"
            f" of results of {seeds} seeds, at a nominal {100 * table['confidence']:g} %; the Wilson interval of the "
            f"episodes pooled over the seeds, in {' and '.join(pct(cov['coverage'][n]['wilson']) for n in ns)}. "
            "(Its seeds' rates are skewed: most near 100 %, now and then one a few points lower; a t interval of "
            "three to five such values still falls short of its nominal coverage, and a pooled interval far short.)")


__all__ = ["COVERAGE_REFERENCE", "COVERAGE_SEEDS", "RATE_SCALES", "coverage_text", "table_coverage"]
