"""The two packages' layers: ``mergelab`` (the method) never imports ``mergestudy`` (the evidence), the
study reaches the method only through public names, each package is layered inside, and no import cycle
exists.

Layers, lowest first. mergelab: core (math), sim (simulation), agents (deciding), training (one run),
bench (its speed) and ui (faces). mergestudy: paper and stats, tables, experiments, claims and studies,
reports and figures, commands. Every ``import`` and ``from ... import`` counts, at module level or
inside a function.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("mergelab", "mergestudy")
LAYERS = {
    "mergelab": (("core",), ("sim",), ("agents",), ("training",), ("bench", "ui")),
    "mergestudy": (("paper", "stats"), ("tables",), ("experiments",), ("claims", "studies"),
                   ("reports", "figures"), ("commands",)),
}
METHOD_ONLY_LESSONS = ("01", "02", "03", "04")
"""The lessons before the action shield build the method and read no campaign: they import only mergelab
(lesson 05 checks Theorem 1 with the study's Monte Carlo, ``mergestudy.studies.theorem1``)."""


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}


def imports(tree: ast.AST) -> list[tuple[str, str | None]]:
    """``(module, name)`` for every import in ``tree`` (``name`` None for ``import module``)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out += [(node.module, a.name) for a in node.names]
    return out


def import_graph() -> dict[str, set[str]]:
    """``module -> modules of both packages it imports`` (a package's import counts as its ``__init__``)."""
    mods = modules()
    graph = {}
    for name, path in mods.items():
        deps = set()
        for module, item in imports(ast.parse(path.read_text())):
            for target in (module, f"{module}.{item}" if item else None):
                if target in mods and target != name:
                    deps.add(target)
        graph[name] = deps
    return graph


def layer(module: str) -> tuple[str, int] | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None
    for i, names in enumerate(LAYERS[parts[0]]):
        if parts[1] in names:
            return parts[0], i
    return None


def test_every_module_has_a_layer():
    loose = [m for m in modules() if m.count(".") and layer(m) is None]
    assert loose == [], f"modules outside every layer: {loose}"


def test_the_method_never_imports_the_study():
    found = [(m, d) for m, deps in import_graph().items() if m.startswith("mergelab") for d in deps
             if d.startswith("mergestudy")]
    found += [(m, mod) for m, p in modules().items() if m.startswith("mergelab")
              for mod, _ in imports(ast.parse(p.read_text())) if mod.split(".")[0] == "mergestudy"]
    assert found == [], found


def test_no_module_imports_a_higher_layer():
    upward = []
    for m, deps in import_graph().items():
        for d in deps:
            lm, ld = layer(m), layer(d)
            if lm and ld and lm[0] == ld[0] and ld[1] > lm[1]:
                upward.append((m, d))
    assert upward == [], upward


def private_uses(path: Path) -> list[str]:
    """Underscore names this file takes from another module: ``from m import _x`` or ``alias._x``."""
    tree = ast.parse(path.read_text())
    found, aliases = [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] in PACKAGES:
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    found.append(f"from {node.module} import {a.name}")
                aliases.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES:
                    aliases.add(a.asname or a.name.split(".")[0])
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            root = node.value
            while isinstance(root, ast.Attribute):
                root = root.value
            if isinstance(root, ast.Name) and root.id in aliases:
                found.append(f"{ast.unparse(node)}")
    return found


def test_no_module_uses_another_modules_private_names():
    found = {m: uses for m, p in modules().items() if (uses := private_uses(p))}
    assert found == {}, found


def test_no_import_cycle():
    graph, state, cycles = import_graph(), {}, []

    def visit(m, stack):
        state[m] = "open"
        for d in sorted(graph[m]):
            if state.get(d) == "open":
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycles == [], cycles


@pytest.mark.parametrize("number", METHOD_ONLY_LESSONS)
def test_early_lessons_import_only_the_method(number):
    notebooks = sorted((REPO / "lessons").glob(f"{number}_*.ipynb"))
    assert notebooks, f"no lesson {number}"
    for notebook in notebooks:
        code = "\n".join("".join(c["source"]) for c in json.loads(notebook.read_text())["cells"]
                         if c["cell_type"] == "code")
        code = "\n".join(line for line in code.splitlines() if not line.lstrip().startswith(("%", "!")))
        study = [mod for mod, _ in imports(ast.parse(code)) if mod.split(".")[0] == "mergestudy"]
        assert study == [], f"{notebook.name} imports {study}"


def test_modules_stay_small():
    """About 500 lines at most: a module reads top to bottom like the lesson that teaches it."""
    long = {m: n for m, p in modules().items() if (n := len(p.read_text().splitlines())) > 550}
    assert long == {}, long


def test_no_two_modules_share_a_basename():
    """A module's file name says what it holds; two files of one name could be taken for each other.
    (Subcommand modules are named for their subcommand and ``__init__`` files for their package.)"""
    seen: dict[str, list[str]] = {}
    for m, p in modules().items():
        if p.name != "__init__.py" and ".commands." not in m:
            seen.setdefault(p.stem, []).append(m)
    assert {k: v for k, v in seen.items() if len(v) > 1} == {}
