"""The paper's result tables as data, to set beside ours (paper §VI; docs/modelling.md#evaluation).

Transcribed from ``paper/paper.tex``: the comparison with the constraint-free RL
methods (``table:rl``), with the Lattice planner (``table:lattice and ours``) and
the ablation study (``table:ablations``). Every method was trained at medium
density for 0.5 M environment steps (five seeds) and evaluated over 400 episodes
at each density. The paper does not say whether a cell is one seed's policy or a
mean over seeds; the numbers say it is a mean (0.003 x 400 = 1.2 collisions,
94.3 % x 400 = 377.2 successes, and the text's "average number of collisions
... 1.2, 2, and 2"). It gives no spread.

Numbering. mergelab's docs call these "Tables II–V" (docs/modelling.md#evaluation). Counted in the order
the LaTeX source places its captions (fuzzy rules, glossary, hyperparameters,
then these three), they are Tables IV, V and VI; :data:`PAPER_TABLES` keeps both
the LaTeX label and that number, so a reader can find the table either way.

Values are exactly as printed, including the paper's own inconsistencies: SACD
and SACD-λ-TM appear in two or three tables with the same numbers; the Lattice
table has no average cost (``None``); SACD-λ-Simple appears only in a training
curve figure, never in a table, so it has no row here. "Average time" is the
time of successful episodes, start to goal (docs/modelling.md#evaluation; the paper's prose says
"time to merge").
"""

from __future__ import annotations

from dataclasses import dataclass

from mergelab.sim.density import DENSITY_NAMES

METRICS = ("success_rate", "collision_rate", "average_cost", "average_time")
"""The four metrics of the paper's tables (success rate in %, collision rate as a fraction)."""
DENSITIES = DENSITY_NAMES[::-1]
"""Column order of the paper's tables, densest first (high, medium, low): also the order in which the
campaign evaluates and the study reads its evaluations."""
METRIC_LABELS = {"success_rate": "Success Rate (%)", "collision_rate": "Collision Rate",
                 "average_cost": "Average Cost", "average_time": "Average Time (s)"}


@dataclass(frozen=True)
class PaperRow:
    """One method's row of one of the paper's tables.

    Attributes
    ----------
    method : str
        mergelab's name for the method (``mergelab train --algo`` / ``evaluate --agent``).
    label : str
        The paper's name.
    table : str
        The LaTeX label of the table the row comes from.
    values : dict
        ``values[metric][density]`` (floats, or ``None`` where the table has no such column).
    """

    method: str
    label: str
    table: str
    values: dict

    def value(self, metric: str, density: str) -> float | None:
        """The printed number for ``metric`` at ``density`` (``None`` if the table lacks the column)."""
        _check(metric, density)
        return self.values[metric][density]


@dataclass(frozen=True)
class PaperTable:
    """A table of the paper: its LaTeX label, number (by source order), caption and rows."""

    label: str
    number: str
    caption: str
    rows: tuple[PaperRow, ...]


def _check(metric: str, density: str) -> None:
    if metric not in METRICS:
        raise ValueError(f"metric={metric!r}; expected one of {list(METRICS)}")
    if density not in DENSITIES:
        raise ValueError(f"density={density!r}; expected one of {list(DENSITIES)}")


def _row(table: str, method: str, label: str, success, collision, cost, time) -> PaperRow:
    """A row from the four (high, medium, low) triples as printed."""
    values = {}
    for metric, triple in zip(METRICS, (success, collision, cost, time)):
        values[metric] = dict(zip(DENSITIES, triple if triple is not None else (None, None, None)))
    return PaperRow(method, label, table, values)


_SACD = ((94.5, 97.5, 99.2), (0.010, 0.008, 0.005), (0.44, 0.25, 0.10), (11.59, 11.33, 10.82))
_TM = ((99.0, 99.5, 99.3), (0.003, 0.005, 0.005), (0.02, 0.02, 0.02), (11.87, 11.46, 10.96))

PAPER_TABLES: dict[str, PaperTable] = {
    t.label: t
    for t in (
        PaperTable("table:rl", "IV", "Comparison between the constraint-free RL methods and ours.", (
            _row("table:rl", "dueling-dqn", "Dueling DQN",
                 (87.0, 94.3, 99.0), (0.013, 0.005, 0.005), (0.50, 0.28, 0.08), (11.78, 11.47, 10.85)),
            _row("table:rl", "sacd", "SACD", *_SACD),
            _row("table:rl", "ppo", "PPO",
                 (99.5, 97.7, 99.2), (0.003, 0.018, 0.008), (0.01, 0.03, 0.01), (12.36, 11.62, 10.95)),
            _row("table:rl", "sacd-lag-tm", "SACD-λ-TM (ours)", *_TM),
        )),
        PaperTable("table:lattice and ours", "V", "Comparison between lattice-based method and ours.", (
            _row("table:lattice and ours", "lattice", "Lattice",
                 (98.5, 99.0, 97.3), (0.012, 0.010, 0.027), None, (10.44, 10.12, 9.93)),
            _row("table:lattice and ours", "sacd-lag-tm", "SACD-λ-TM (ours)", _TM[0], _TM[1], None, _TM[3]),
        )),
        PaperTable("table:ablations", "VI", "Ablation study.", (
            _row("table:ablations", "sacd", "SACD", *_SACD),
            _row("table:ablations", "sacd-lag", "SACD-λ",
                 (97.2, 97.3, 99.3), (0.003, 0.005, 0.005), (0.23, 0.13, 0.04), (12.08, 11.54, 10.99)),
            _row("table:ablations", "sacd-lag-m", "SACD-λ-M",
                 (98.3, 98.8, 98.9), (0.010, 0.008, 0.003), (0.02, 0.02, 0.02), (12.33, 11.58, 11.02)),
            _row("table:ablations", "sacd-lag-tm", "SACD-λ-TM (ours)", *_TM),
        )),
    )
}


def paper_methods() -> list[str]:
    """Every method with a row in some table, in the order of first appearance."""
    seen: list[str] = []
    for table in PAPER_TABLES.values():
        seen += [r.method for r in table.rows if r.method not in seen]
    return seen


def paper_row(method: str, table: str | None = None) -> PaperRow | None:
    """The paper's row for ``method``: from ``table`` if given, else the first table that has the
    method with an average-cost column (the fullest row). ``None`` if the paper has no such row.

    Raises
    ------
    ValueError
        If ``table`` is not one of :data:`PAPER_TABLES`.
    """
    if table is not None and table not in PAPER_TABLES:
        raise ValueError(f"table={table!r}; expected one of {list(PAPER_TABLES)}")
    tables = [PAPER_TABLES[table]] if table else list(PAPER_TABLES.values())
    rows = [r for t in tables for r in t.rows if r.method == method]
    full = [r for r in rows if r.values["average_cost"]["medium"] is not None]
    return (full or rows or [None])[0]


def paper_value(method: str, metric: str, density: str) -> float | None:
    """The paper's number for ``method``, ``metric`` and ``density`` (``None`` where it has none)."""
    _check(metric, density)
    row = paper_row(method)
    return None if row is None else row.value(metric, density)


__all__ = ["DENSITIES", "METRICS", "METRIC_LABELS", "PAPER_TABLES", "PaperRow", "PaperTable", "paper_methods",
           "paper_row", "paper_value"]
