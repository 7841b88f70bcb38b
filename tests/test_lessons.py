"""The lessons as sources: committed clean, linted, exercises wired to checks that reject wrong answers.

nbval runs every lesson with its solutions injected (lessons/conftest.py); here each check is run
on the placeholder and on every stored wrong answer, in a kernel that executes only the lesson
cells the check needs.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "lessons"))

from _exercises import CROSS, TICK, defined_names, exercises, lessons, read_solutions, run_candidates, \
    solution_file, tags, used_names  # noqa: E402

NOTEBOOKS = lessons()
IDS = [p.stem for p in NOTEBOOKS]
CITATION = "arXiv:2503.02624"


def test_there_are_seven_lessons():
    assert len(NOTEBOOKS) == 7, [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_is_committed_clean(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    ids = [c.get("id") for c in nb.cells]
    assert all(ids), f"{path.name}: cells without an id"
    assert len(set(ids)) == len(ids), f"{path.name}: duplicate cell ids"
    for i, c in enumerate(nb.cells):
        if c.cell_type == "code":
            assert not c.outputs, f"{path.name} cell {i} ({c.id}) was committed with outputs"
            assert c.execution_count is None, f"{path.name} cell {i} ({c.id}) has an execution count"
    assert "widgets" not in nb.metadata, f"{path.name}: widget state stored in the notebook metadata"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_lesson_text_speaks_to_a_learner(path):
    nb = nbformat.read(path, as_version=4)
    assert CITATION in nb.cells[0].source, f"{path.name}: the header does not cite the paper ({CITATION})"
    for i, c in enumerate(nb.cells):
        for word in (r"\bSPEC\b", r"\bissues?\b"):
            m = re.search(word, c.source, flags=re.IGNORECASE if "issue" in word else 0)
            assert m is None, f"{path.name} cell {i} ({c.id}) mentions {m.group(0)!r}: {c.source[:80]!r}..."


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_exercises_are_tagged_and_have_solutions(path):
    nb = nbformat.read(path, as_version=4)
    exs = exercises(path, nb)
    lesson = path.name[:2]
    assert exs, f"{path.name} has no exercise"
    assert [e.id for e in exs] == [f"{lesson}-{k}" for k in range(1, len(exs) + 1)], [e.id for e in exs]
    stored = read_solutions(solution_file(path))
    assert set(stored) == {e.id for e in exs}, f"solutions for {sorted(stored)}, exercises {[e.id for e in exs]}"
    checks = [i for i, c in enumerate(nb.cells) if "check" in tags(c)]
    assert checks == [e.check for e in exs], "each exercise cell is followed by its check cell, and only by it"
    for e in exs:
        assert nb.cells[e.check].metadata.get("exercise") == e.id, f"check cell of {e.id} carries another id"
        assert "..." in e.placeholder or "NotImplementedError" in e.placeholder, f"{e.id}: no placeholder"
        assert e.solution, f"{e.id}: empty solution"
        assert e.wrong and all(code for _, code in e.wrong), f"{e.id}: store at least one wrong answer"
        assert "check(" in nb.cells[e.check].source, f"{e.id}: the check cell does not call check(...)"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_no_lesson_cell_depends_on_an_answer(path):
    """A later cell that reads a name only an exercise cell defines would break a fresh 'Run all'."""
    nb = nbformat.read(path, as_version=4)
    answers: set[str] = set()
    lesson_defined: set[str] = set()
    for i, c in enumerate(nb.cells):
        if c.cell_type != "code":
            continue
        kind = {"exercise", "check"} & set(tags(c))
        if "exercise" in kind:
            ex = next(e for e in exercises(path, nb) if e.cell == i)
            answers |= defined_names(ex.solution) | defined_names(c.source)
            continue
        if not kind:
            leaked = (used_names(c.source) & answers) - lesson_defined
            assert not leaked, f"{path.name} cell {i} ({c.id}) reads {sorted(leaked)}, defined only by an answer"
            lesson_defined |= defined_names(c.source)


def _ruff(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *args], cwd=ROOT,
                          capture_output=True, text=True)


def test_lesson_code_passes_pyflakes_checks():
    pytest.importorskip("ruff", reason="ruff is in the test extra")
    notebooks = [str(p.relative_to(ROOT)) for p in NOTEBOOKS]
    res = _ruff("--select", "F", *notebooks, "lessons/checking.py", "lessons/_exercises.py", "lessons/conftest.py")
    assert res.returncode == 0, res.stdout + res.stderr
    # solution blocks run inside their lesson: its names are defined there (F821), and the blocks of
    # one exercise redefine the same names (F811)
    res = _ruff("--select", "F", "--ignore", "F821,F811", "lessons/solutions")
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_checks_reject_the_placeholder_and_every_wrong_answer(path):
    problems = []
    for r in run_candidates(path):
        label = f"{r['id']} {r['kind']}" + (f" ({r['why']})" if r["why"] else "")
        if r["kind"] == "setup":
            if r["exercise_error"]:
                problems.append(f"lesson {label} failed: {r['exercise_error']}")
            continue
        lines = r["check_output"].splitlines()
        want = TICK if r["kind"] == "solution" else CROSS
        if r["exercise_error"]:
            problems.append(f"{label}: the exercise cell raised {r['exercise_error']}")
        if r["check_error"]:
            problems.append(f"{label}: the check raised {r['check_error']}")
        elif len(lines) != 1 or not lines[0].startswith(want):
            problems.append(f"{label}: expected one line starting with {want}, got {r['check_output']!r}")
    assert not problems, "\n".join(problems)
