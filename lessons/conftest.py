"""nbval runs every lesson top to bottom with the stored solutions in its exercise cells.

Each cell tagged ``exercise`` gets the ``solution`` block of ``solutions/NN_*.py`` for its id, and
each cell tagged ``check`` must then print exactly one line starting with ``✓``: CI proves that
every solution passes its check. (tests/test_lessons.py proves that the checks reject the
placeholders and the stored wrong answers.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from _exercises import TICK, exercises

_EXPECT_TICK = """\
import contextlib as _contextlib, io as _io
_out = _io.StringIO()
with _contextlib.redirect_stdout(_out):
    exec(compile({source!r}, "<check {id}>", "exec"), globals())
print(_out.getvalue(), end="")
_lines = _out.getvalue().splitlines()
assert len(_lines) == 1 and _lines[0].startswith({tick!r}), "check {id} did not pass: " + repr(_out.getvalue())
"""


def pytest_collection_modifyitems(session, config, items):
    try:
        from nbval.plugin import IPyNbCell
    except ImportError:  # nbval not installed: the lessons are not collected at all
        return
    by_notebook: dict[Path, dict] = {}
    for item in items:
        if not isinstance(item, IPyNbCell):
            continue
        path = Path(str(item.fspath))
        if path not in by_notebook:
            by_notebook[path] = {"exercise": {}}
            for ex in exercises(path):
                if ex.solution is None:
                    raise pytest.UsageError(f"{path.name}: exercise {ex.id} has no solution in solutions/{path.stem}.py")
                by_notebook[path]["exercise"][ex.id] = ex
        cell = item.cell
        tags = cell.metadata.get("tags", [])
        if "exercise" in tags:
            cell.source = by_notebook[path]["exercise"][cell.metadata["exercise"]].solution
        elif "check" in tags:
            cell.source = _EXPECT_TICK.format(source=cell.source, id=cell.metadata.get("exercise"), tick=TICK)
