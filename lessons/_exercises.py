"""The lessons' exercises as data, for the tests (learners do not need this module).

An exercise cell carries the tag ``exercise`` and ``metadata["exercise"] = "NN-k"``; the code cell
after it is its check (tag ``check``, the same id). An exercise that asks the learner to write a
function the library already has is tagged ``implement`` too. ``solutions/NN_*.py`` holds, per id,
one ``# %% NN-k solution`` block, wrong answers ``# %% NN-k wrong: why | hint: text`` (``text``: a
piece of the hint its check must print; ``| hint: ...`` may be left out, then any ✗ will do) and,
for an ``implement`` exercise, ``# %% NN-k shortcut: how`` blocks that only call the library. Each
block is the code of the exercise cell. This module reads them, slices a notebook down to the cells
a check needs, and runs candidate answers through the check in a kernel.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field
from pathlib import Path

import nbformat

LESSONS = Path(__file__).resolve().parent
MARKER = re.compile(r"^# %% (?P<id>\d\d-\d+) (?P<kind>solution|wrong|shortcut)(?:: (?P<why>.*?))?"
                    r"(?: \| hint: (?P<hint>.*))?$")
TICK, CROSS = "✓", "✗"


@dataclass
class Answer:
    """A stored answer that its check must reject."""

    kind: str  # "wrong" or "shortcut"
    why: str  # the mistake
    hint: str  # a piece of the hint the check must print for it ("" if any ✗ will do)
    code: str


@dataclass
class Exercise:
    """One exercise: its id, cell positions in the notebook and the stored answers."""

    id: str
    cell: int  # index of the exercise cell in nb.cells
    check: int  # index of its check cell
    placeholder: str
    solution: str | None = None
    wrong: list[Answer] = field(default_factory=list)  # wrong answers and library shortcuts
    implement: bool = False  # tagged "implement": the check must refuse the library function


def lessons() -> list[Path]:
    return sorted(LESSONS.glob("[0-9][0-9]_*.ipynb"))


def solution_file(notebook: Path) -> Path:
    return LESSONS / "solutions" / f"{notebook.stem}.py"


def tags(cell) -> list[str]:
    return list(cell.get("metadata", {}).get("tags", []))


def read_solutions(path: Path) -> dict[str, dict]:
    """``{id: {"solution": code, "wrong": [Answer, ...]}}`` from a solutions file."""
    out: dict[str, dict] = {}
    current: list[str] | None = None
    for line in path.read_text().splitlines():
        m = MARKER.match(line)
        if m:
            entry = out.setdefault(m["id"], {"solution": None, "wrong": []})
            current = []
            if m["kind"] == "solution":
                if entry["solution"] is not None:
                    raise ValueError(f"{path.name}: two solutions for exercise {m['id']}")
                entry["solution"] = current
            else:
                entry["wrong"].append((m["kind"], m["why"] or "", m["hint"] or "", current))
        elif current is not None:
            current.append(line)
        elif line.startswith("# %%"):
            raise ValueError(f"{path.name}: marker {line!r} is not '# %% NN-k solution', "
                             f"'# %% NN-k wrong: why | hint: text' or '# %% NN-k shortcut: how'")
    for entry in out.values():
        if entry["solution"] is not None:
            entry["solution"] = "\n".join(entry["solution"]).strip("\n")
        entry["wrong"] = [Answer(kind, why, hint, "\n".join(code).strip("\n"))
                          for kind, why, hint, code in entry["wrong"]]
    return out


def exercises(notebook: Path, nb=None) -> list[Exercise]:
    """The exercises of a notebook, with their stored solution and wrong answers."""
    nb = nb if nb is not None else nbformat.read(notebook, as_version=4)
    stored = read_solutions(solution_file(notebook)) if solution_file(notebook).exists() else {}
    found = []
    for i, cell in enumerate(nb.cells):
        if "exercise" not in tags(cell):
            continue
        ex_id = cell.metadata.get("exercise")
        nxt = next((j for j in range(i + 1, len(nb.cells)) if nb.cells[j].cell_type == "code"), None)
        entry = stored.get(ex_id, {"solution": None, "wrong": []})
        found.append(Exercise(ex_id, i, nxt if nxt is not None else -1, cell.source, entry["solution"],
                              entry["wrong"], "implement" in tags(cell)))
    return found


# --- which earlier cells a check needs -------------------------------------------------------------

def _bound(targets, out: set[str]) -> None:
    for t in targets:
        if isinstance(t, ast.Name):
            out.add(t.id)
        elif isinstance(t, (ast.Tuple, ast.List)):
            _bound(t.elts, out)
        elif isinstance(t, ast.Starred):
            _bound([t.value], out)
        elif isinstance(t, (ast.Attribute, ast.Subscript)):  # obj.x = ... / obj[k] = ... changes obj
            base = t.value
            while isinstance(base, (ast.Attribute, ast.Subscript)):
                base = base.value
            if isinstance(base, ast.Name):
                out.add(base.id)


def defined_names(source: str) -> set[str]:
    """Names a cell binds (or changes by item/attribute assignment) at the top level."""
    return defined_names_of(ast.parse(source).body)


def defined_names_of(statements) -> set[str]:
    out: set[str] = set()

    def visit(stmts):
        for s in stmts:
            if isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                out.add(s.name)
            elif isinstance(s, (ast.Import, ast.ImportFrom)):
                for a in s.names:
                    out.add((a.asname or a.name).split(".")[0])
            elif isinstance(s, ast.Assign):
                _bound(s.targets, out)
            elif isinstance(s, (ast.AnnAssign, ast.AugAssign)):
                _bound([s.target], out)
            elif isinstance(s, (ast.For, ast.AsyncFor)):
                _bound([s.target], out)
            elif isinstance(s, (ast.With, ast.AsyncWith)):
                _bound([w.optional_vars for w in s.items if w.optional_vars is not None], out)
            for child in ("body", "orelse", "finalbody"):
                if not isinstance(s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    visit(getattr(s, child, []) or [])
            for h in getattr(s, "handlers", []) or []:
                if h.name:
                    out.add(h.name)
                visit(h.body)
        for node in ast.walk(ast.Module(body=list(stmts), type_ignores=[])):
            if isinstance(node, ast.NamedExpr):
                _bound([node.target], out)

    visit(statements)
    return out


def _stored(nodes) -> set[str]:
    out: set[str] = set()
    for node in nodes:
        for n in ast.walk(node):
            if isinstance(n, ast.Name) and isinstance(n.ctx, (ast.Store, ast.Del)):
                out.add(n.id)
            elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                out.add(n.name)
            elif isinstance(n, (ast.Import, ast.ImportFrom)):
                out |= {(a.asname or a.name).split(".")[0] for a in n.names}
            elif isinstance(n, ast.ExceptHandler) and n.name:
                out.add(n.name)
    return out


def _free(node) -> set[str]:
    """Names ``node`` reads from the enclosing scope (a function's own locals and arguments excluded)."""
    if isinstance(node, ast.Name):
        return {node.id} if isinstance(node.ctx, ast.Load) else set()
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
        a = node.args
        params = {x.arg for x in [*a.posonlyargs, *a.args, *a.kwonlyargs, a.vararg, a.kwarg] if x is not None}
        body = node.body if isinstance(node.body, list) else [node.body]
        inner = set().union(*(_free(b) for b in body)) - params - _stored(body)
        outer = [*a.defaults, *(d for d in a.kw_defaults if d is not None), *getattr(node, "decorator_list", [])]
        return inner | set().union(*(_free(o) for o in outer))
    if isinstance(node, (ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)):
        targets = _stored([g.target for g in node.generators])
        return set().union(*(_free(c) for c in ast.iter_child_nodes(node))) - targets
    return set().union(*(_free(c) for c in ast.iter_child_nodes(node)))


def used_names(source: str) -> set[str]:
    """The names a cell reads that it has not bound itself before (function bodies included: they
    read globals when they are called)."""
    free: set[str] = set()
    bound: set[str] = set()
    for stmt in ast.parse(source).body:
        own = defined_names_of([stmt])
        free |= _free(stmt) - bound - (own if isinstance(stmt, (ast.For, ast.With, ast.FunctionDef)) else set())
        bound |= own
    return free


def _statements(source: str) -> list[tuple[str, set[str], set[str], bool]]:
    """``(code, defined, used, side_effect)`` for each top-level statement of a cell."""
    out = []
    for stmt in ast.parse(source).body:
        code = ast.get_source_segment(source, stmt)
        defined = defined_names_of([stmt])
        plain = isinstance(stmt, (ast.Import, ast.ImportFrom, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))
        out.append((code, defined, used_names(code), not defined and not plain))
    return out


def needed_statements(nb, before: int, sources: list[str]) -> dict[int, set[int]]:
    """``{cell index: statement indices}`` of the code before cell ``before`` that ``sources`` need.

    A statement is needed when it defines a name that is read later (transitively); once a cell has
    a needed statement, its statements that define nothing (calls for their effect, such as
    ``torch.set_num_threads(1)``) run too. Imports nobody reads are left out: they are most of the
    time a check would otherwise spend. Exercise and check cells are never included: no lesson
    cell may depend on an answer.
    """
    needed: set[str] = set().union(*(used_names(s) for s in sources))
    keep: dict[int, set[int]] = {}
    for i in range(before - 1, -1, -1):
        cell = nb.cells[i]
        if cell.cell_type != "code" or {"exercise", "check"} & set(tags(cell)):
            continue
        stmts = _statements(cell.source)
        chosen: set[int] = set()
        wanted = set(needed)
        changed = True
        while changed:
            changed = False
            for j in range(len(stmts) - 1, -1, -1):
                _, defined, used, side_effect = stmts[j]
                if j not in chosen and (defined & wanted or (chosen and side_effect)):
                    chosen.add(j)
                    wanted |= used
                    changed = True
        if chosen:
            keep[i] = chosen
            bound: set[str] = set()
            for j in sorted(chosen):  # what the chosen statements read before the cell itself binds it
                needed |= stmts[j][2] - bound
                bound |= stmts[j][1]
    return keep


# --- running candidates through a check -------------------------------------------------------------

def _stdout(cell) -> str:
    return "".join(o.get("text", "") for o in cell.get("outputs", []) if o.get("output_type") == "stream"
                   and o.get("name") == "stdout")


def _error(cell) -> str | None:
    for o in cell.get("outputs", []):
        if o.get("output_type") == "error":
            return f"{o.get('ename')}: {o.get('evalue')}"
    return None


KERNEL_STARTUP_S = 300
"""Seconds a candidates' kernel may take to start (nbclient's default is 60)."""


def run_candidates(notebook: Path, timeout: int = 600) -> list[dict]:
    """Run, in one kernel, only the lesson code the checks need, and every candidate answer through its check.

    For each exercise the candidates are: the placeholder, each stored wrong answer and shortcut, and
    the solution (last, so that the next exercise starts from a solved state). Returns one record per
    candidate: ``{"id", "kind", "why", "hint", "exercise_error", "check_error", "check_output"}``
    (kind: "placeholder", "wrong", "shortcut" or "solution"); a lesson cell run to set the checks up
    gives a record of kind ``"setup"`` whose ``exercise_error`` is its error.
    """
    from nbclient import NotebookClient

    nb = nbformat.read(notebook, as_version=4)
    exs = exercises(notebook, nb)
    setup: dict[int, set[int]] = {}
    for ex in exs:
        codes = [ex.placeholder, nb.cells[ex.check].source, *(w.code for w in ex.wrong)]
        if ex.solution:
            codes.append(ex.solution)
        for i, chosen in needed_statements(nb, ex.cell, codes).items():
            setup.setdefault(i, set()).update(chosen)
    cells, plan = [], []
    by_cell = {ex.cell: ex for ex in exs}
    for i, cell in enumerate(nb.cells):
        if i in setup:
            stmts = _statements(cell.source)
            cells.append(nbformat.v4.new_code_cell("\n".join(stmts[j][0] for j in sorted(setup[i]))))
            plan.append((f"cell {i}", "setup", "", "", len(cells) - 1))
        if i in by_cell:
            ex = by_cell[i]
            candidates = [("placeholder", "", "", ex.placeholder), *((w.kind, w.why, w.hint, w.code) for w in ex.wrong)]
            if ex.solution is not None:
                candidates.append(("solution", "", "", ex.solution))
            for kind, why, hint, code in candidates:
                cells.append(nbformat.v4.new_code_cell(code))
                cells.append(nbformat.v4.new_code_cell(nb.cells[ex.check].source))
                plan.append((ex.id, kind, why, hint, len(cells) - 2))
    run = nbformat.v4.new_notebook(cells=cells, metadata=nb.metadata)
    # the kernel may take longer than nbclient's default minute to start while the other test worker is busy
    NotebookClient(run, timeout=timeout, startup_timeout=KERNEL_STARTUP_S, allow_errors=True, kernel_name="python3",
                   resources={"metadata": {"path": str(notebook.parent)}}).execute()
    return [{"id": ex_id, "kind": kind, "why": why, "hint": hint, "exercise_error": _error(run.cells[k]),
             "check_error": None if kind == "setup" else _error(run.cells[k + 1]),
             "check_output": "" if kind == "setup" else _stdout(run.cells[k + 1])}
            for ex_id, kind, why, hint, k in plan]
