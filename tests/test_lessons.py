"""The lessons as sources: committed clean, linted, exercises wired to checks that reject wrong answers.

nbval runs every lesson with its solutions injected (lessons/conftest.py); here each check is run
on the placeholder and on every stored wrong answer and library shortcut, in a kernel that executes
only the lesson cells the check needs. The lessons in ``HINTED`` hold every exercise to the full
standard: at least two wrong answers, each with the hint its check must print, a shortcut for
every ``implement`` exercise, and no number in a check cell; a lesson joins by being added there
(by its number, or by its file stem where two lessons share a number).
"""

from __future__ import annotations

import ast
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
from checking import SHORTCUT  # noqa: E402

NOTEBOOKS = lessons()
IDS = [p.stem for p in NOTEBOOKS]
CITATION = "arXiv:2503.02624"
HINTED = {"01", "02", "03", "04", "05", "06", "07", "08"}
"""Lessons whose every wrong answer names the hint it must get (the others need only a ✗): a number
names every lesson of that number, a file stem one lesson."""
MIN_FUNCTION_LINES = 5
"""An ``implement`` exercise asks for a piece of the paper: a function of at least this many lines."""


def hinted(path: Path) -> bool:
    """Whether the lesson at ``path`` is held to the full standard (see ``HINTED``)."""
    return path.name[:2] in HINTED or path.stem in HINTED


def test_there_are_eight_lessons():
    assert len(NOTEBOOKS) == 8, [p.name for p in NOTEBOOKS]


MAX_WORDS = 3150
"""A lesson's markdown stays at about 3 000 words or fewer (a reading of about half an hour)."""


def _markdown(nb) -> list[str]:
    return ["".join(c.source) if isinstance(c.source, str) else "".join(c.source)
            for c in nb.cells if c.cell_type == "markdown"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_lesson_states_its_times_and_stays_short(path):
    """The top of a lesson says how long it takes to read and to run; its markdown is a lesson's length."""
    text = _markdown(nbformat.read(path, as_version=4))
    top = " ".join(text[:2]).lower()
    assert "reading" in top and re.search(r"(comput|running|run all)", top), f"{path.name}: no reading and running time at the top"
    assert re.search(r"\d+\s*(s\b|seconds?|minutes?|min\b)", top), f"{path.name}: the times at the top name no duration"
    words = sum(len(t.split()) for t in text)
    assert words <= MAX_WORDS, f"{path.name}: {words} words of markdown (at most about 3 000)"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_no_lesson_reads_the_claims(path):
    """The campaign's verdicts are the results document's: no lesson's code reads the claims files or module."""
    nb = nbformat.read(path, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert not re.search(r"claims\.(md|json)|mergestudy\.claims|from mergestudy import claims", code), path.name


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
        wrong = [w for w in e.wrong if w.kind == "wrong"]
        shortcuts = [w for w in e.wrong if w.kind == "shortcut"]
        assert wrong and all(w.code for w in e.wrong), f"{e.id}: store at least one wrong answer"
        assert re.search(r"\bcheck\w*\(", nb.cells[e.check].source), f"{e.id}: the check cell calls no check"
        assert not shortcuts or e.implement, f"{e.id}: a shortcut is stored, but the cell is not tagged implement"
        if hinted(path):
            assert len(wrong) >= 2 and all(w.hint for w in wrong), \
                f"{e.id}: store at least two wrong answers, each with '| hint: <what its check must say>'"
            assert not e.implement or shortcuts, f"{e.id} is tagged implement: store a '# %% {e.id} shortcut' block"


@pytest.mark.parametrize("path", [p for p in NOTEBOOKS if hinted(p)], ids=lambda p: p.stem)
def test_checks_hold_no_answers_and_implement_asks_for_a_function(path):
    nb = nbformat.read(path, as_version=4)
    for e in exercises(path, nb):
        numbers = [n.value for n in ast.walk(ast.parse(nb.cells[e.check].source))
                   if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) and not isinstance(n.value, bool)]
        assert not numbers, f"{e.id}: the check cell holds numbers {numbers}; keep answers out of the notebook"
        if e.implement:
            funcs = [s for s in ast.parse(e.solution).body if isinstance(s, ast.FunctionDef)]
            assert funcs, f"{e.id} is tagged implement, but its solution defines no function"
            body = [line for line in ast.get_source_segment(e.solution, funcs[0]).splitlines()[1:]
                    if line.strip() and not line.strip().startswith("#")]
            assert len(body) >= MIN_FUNCTION_LINES, f"{e.id}: the solution's function has {len(body)} lines"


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
    checks = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "lessons").glob("checking*.py"))
    res = _ruff("--select", "F", *notebooks, *checks, "lessons/_exercises.py", "lessons/conftest.py")
    assert res.returncode == 0, res.stdout + res.stderr
    # solution blocks run inside their lesson: its names are defined there (F821), and the blocks of
    # one exercise redefine the same names (F811)
    res = _ruff("--select", "F", "--ignore", "F821,F811", "lessons/solutions")
    assert res.returncode == 0, res.stdout + res.stderr


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_checks_reject_the_placeholder_and_every_wrong_answer(path):
    """✓ (one line) for the solution; ✗ lines only for the placeholder, each wrong answer (one of its
    lines holding its hint) and each library shortcut (refused as one)."""
    problems = []
    for r in run_candidates(path):
        label = f"{r['id']} {r['kind']}" + (f" ({r['why']})" if r["why"] else "")
        if r["kind"] == "setup":
            if r["exercise_error"]:
                problems.append(f"lesson {label} failed: {r['exercise_error']}")
            continue
        lines = r["check_output"].splitlines()
        if r["exercise_error"]:
            problems.append(f"{label}: the exercise cell raised {r['exercise_error']}")
        if r["check_error"]:
            problems.append(f"{label}: the check raised {r['check_error']}")
        elif r["kind"] == "solution":
            if len(lines) != 1 or not lines[0].startswith(TICK):
                problems.append(f"{label}: expected one line starting with {TICK}, got {r['check_output']!r}")
        elif not lines or not all(line.startswith(CROSS) for line in lines):
            problems.append(f"{label}: expected only lines starting with {CROSS}, got {r['check_output']!r}")
        else:
            expect = SHORTCUT if r["kind"] == "shortcut" else r["hint"]
            if expect and not any(expect in line for line in lines):
                problems.append(f"{label}: no line says {expect!r}: {r['check_output']!r}")
    assert not problems, "\n".join(problems)
