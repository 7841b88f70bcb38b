"""The headline: the paper's method beside the paper at each density, in a few lines.

The README quotes one table and two sentences, all generated, so that its prose types no result: the
results table's cells of SACD-λ-TM (success %, collision rate, average cost, time start to goal; each
ours as mean [interval over seeds] beside the paper's number), one density per row; how well the
table's interval covers (its footnote's simulation, :mod:`mergestudy.tables.coverage_note`); and how many
of the paper's claims of a difference keep a check that survives Holm's correction
(:func:`mergestudy.claims.paper_claims.family_summary`). ``mergelab table DIR --claims`` writes it to
``DIR/headline.md``; the README holds it as a generated block.
"""

from __future__ import annotations

import os
from pathlib import Path

from mergestudy.tables import results_table as R

HEADLINE_METHOD = "sacd-lag-tm"
"""The method of the headline: the paper's SACD-λ-TM."""
HEADLINE_METRICS = ("success_rate", "collision_rate", "average_cost", "average_time")
"""Its columns, the paper's four metrics (time: start to goal, the paper's "average time")."""
HEADLINE_FILE = "headline.md"
"""The file ``mergelab table DIR --claims`` writes the headline to, in ``DIR``."""
_WORDS = {"success_rate": "success %", "collision_rate": "collision rate", "average_cost": "cost",
          "average_time": "time s"}


def headline_markdown(table: dict, family: dict | None = None, method: str = HEADLINE_METHOD) -> str:
    """The headline as Markdown: a table with a row per density of ``table`` (a
    :func:`mergestudy.tables.results_table.results_table`) and, per metric of :data:`HEADLINE_METRICS`,
    ``method``'s cell (mean [interval], starred where the paper's number lies outside it) and the paper's
    number; what the numbers are and, where ``table`` has one, its coverage check; then, where ``family``
    (:func:`mergestudy.claims.paper_claims.family_summary`) is given, how many of the paper's claims of a
    difference keep a check that holds after Holm's correction."""
    row = next((r for r in table["methods"] if r["method"] == method), None)
    if row is None:
        return f"No runs of {method} in this table: no headline.\n"
    pct = f"{100 * table['confidence']:g} %"
    head = ["density"] + [f"{_WORDS[m]}{part}" for m in HEADLINE_METRICS for part in (", ours", ", paper")]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for d in table["densities"]:
        cells = [d]
        for m in HEADLINE_METRICS:
            c = row["cells"][m][d]
            cells += [R.cell_text(c, m), R.paper_text(c["paper"], m)]
        lines.append("| " + " | ".join(cells) + " |")
    n = R.n_seeds(row)
    eps = "/".join(str(e) for e in row["episodes"])
    ours = (f"the mean over {n} training seeds [the Student t {pct} interval over seeds]" if n > 1 else
            f"one run's mean [its {pct} interval over episodes]")
    paper = f"its {row['paper_table'].split(' (')[0]}" if row["paper_table"] else "its text"
    note = (f"{row['label']}, ours: {ours}, {eps} evaluation episodes per density and seed; paper: {paper} (400 "
            "episodes, five seeds, no spread given). \\* the paper's number lies outside our interval. Time s is "
            "start to goal." + _coverage(table))
    lines += ["", note]
    if family:
        lines += ["", f"Of the paper's {family['claims']} claims of a difference, {family['claims_any_holm']} keep at "
                      f"least one check that holds after Holm's correction over the family of their "
                      f"{family['tested']} seed-level checks, and {family['claims_all_holm']} every check (of those "
                      f"{family['tested']} checks, {family['holds']} hold on their own test, {family['holds_holm']} "
                      "after Holm)."]
    return "\n".join(lines) + "\n"


def _coverage(table: dict) -> str:
    """The sentence on the coverage check of the table's footnote (``""`` where the table has none)."""
    cov = table.get("coverage")
    if not cov:
        return ""
    label = next((r["label"] for r in table["methods"] if r["method"] == cov["method"]), cov["method"])
    ns = sorted(cov["coverage"], key=int)
    got = " and ".join(f"{100 * cov['coverage'][n]['t']:.0f} %" for n in ns)
    return (f" On simulated runs whose seeds spread as {label}'s {_WORDS.get(cov['metric'], cov['metric'])} at "
            f"{cov['density']} density does, this t interval holds the true mean in {got} of results of "
            f"{' and '.join(str(n) for n in ns)} seeds, at a nominal {100 * table['confidence']:g} %.")


def write_headline(out: str | os.PathLike, table: dict, family: dict | None = None) -> Path:
    """Write :func:`headline_markdown` to ``out/headline.md`` atomically; returns its path."""
    from mergelab.training.checkpoint import atomic_write_text

    return atomic_write_text(Path(out) / HEADLINE_FILE, headline_markdown(table, family))


__all__ = ["HEADLINE_FILE", "HEADLINE_METHOD", "HEADLINE_METRICS", "headline_markdown", "write_headline"]
