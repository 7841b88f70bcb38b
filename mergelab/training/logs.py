"""Logging for training runs: CSV tables that resume byte for byte, reading them back, and the provenance
of a run.

Every number is written in its shortest round-trip text (``repr(float)``), so a resumed run that
rewrites its log from memory produces the same bytes as an uninterrupted one.
"""

from __future__ import annotations

import csv
import io
import math
import os
import platform
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import torch

from mergelab.training import checkpoint as ckpt


def nanmean(values) -> float:
    """Mean of ``values``, ``nan`` when there are none."""
    return float(np.mean(values)) if len(values) else math.nan


def _format(value) -> str:
    if value is None:
        return "nan"
    if isinstance(value, (bool, np.bool_, int, np.integer)):
        return str(int(value))
    return repr(float(value))  # shortest round-trip text: a resumed run writes the same bytes


def write_csv(path: Path, columns: tuple[str, ...], rows: list[dict]) -> None:
    """(Re)write a CSV from the rows in memory, atomically (a resumed run drops rows after its checkpoint)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        w.writerow([_format(row[c]) for c in columns])
    ckpt.atomic_write_text(path, buf.getvalue())


def append_csv(path: Path, columns: tuple[str, ...], row: dict) -> None:
    """Append one row to a CSV written by :func:`write_csv`."""
    with open(path, "a", encoding="utf-8", newline="") as f:
        csv.writer(f, lineterminator="\n").writerow([_format(row[c]) for c in columns])
        f.flush()


def provenance(threads: int) -> dict:
    """Commit, date, machine, threads (for ``config.json`` and reports)."""
    return {"commit": ckpt.git_commit(), "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "cores": os.cpu_count(), "torch_threads": threads, "torch": torch.__version__,
            "python": platform.python_version(), "platform": platform.platform()}


def read_log(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A ``log.csv`` as column arrays (empty cells and ``nan`` as NaN)."""
    rows = list(csv.DictReader(io.StringIO(Path(path).read_text())))
    if not rows:
        return {}

    def num(text: str) -> float:
        try:
            return float(text)
        except (TypeError, ValueError):
            return math.nan

    return {k: np.array([num(r[k]) for r in rows]) for k in rows[0]}
