"""Shared by the lesson builders: collect markdown and code cells, write a clean notebook.

A builder script does ``md, code, write = nbtools.builder()``, calls ``md(...)`` and
``code(...)`` in lesson order, and ends with ``write(OUT)``. Notebooks are written
without outputs (they are executed by nbval in the tests and by the learner).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

METADATA = {
    "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
    "language_info": {"name": "python"},
}


def builder():
    """``(md, code, write)`` over a fresh list of cells; ``md.cells`` is that list."""
    cells: list = []

    def md(text: str) -> None:
        cells.append(new_markdown_cell(text.strip("\n")))

    def code(text: str) -> None:
        cells.append(new_code_cell(text.strip("\n")))

    def write(out: Path, solutions: tuple[Path, str] | None = None) -> None:
        for i, cell in enumerate(cells):  # stable ids: regenerating a lesson changes only what changed
            cell["id"] = f"cell-{i:03d}"
        nb = new_notebook(cells=cells, metadata=METADATA)
        nbformat.validate(nb)
        nbformat.write(nb, out)
        print(f"wrote {out} ({len(cells)} cells)")
        if solutions is not None:
            path, text = solutions
            path.write_text(text)
            print(f"wrote {path}")

    md.cells = cells
    return md, code, write
