"""The package's layers: no module imports a layer above its own, and no import cycle exists.

Layers, lowest first: core (math), sim (simulation), agents (deciding), run (orchestration), ui (faces).
Every ``import`` and ``from ... import`` in the package counts, at module level or inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1] / "mergelab"
LAYERS = ("core", "sim", "agents", "run", "ui")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """``module -> modules of mergelab it imports`` (a package's import counts as its ``__init__``)."""
    modules = {module_name(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            deps |= {t for t in targets if t in modules and t != name}
        graph[name] = deps
    return graph


def layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def test_no_module_imports_a_higher_layer():
    upward = [(m, d) for m, deps in import_graph().items() for d in deps
              if layer(m) is not None and layer(d) is not None and layer(d) > layer(m)]
    assert upward == [], upward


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


def import_levels() -> int:
    """Length of the longest chain of imports (the number of levels of the import graph)."""
    graph, memo = import_graph(), {}

    def depth(m, seen=()):
        if m in memo:
            return memo[m]
        memo[m] = 1 + max((depth(d, seen + (m,)) for d in graph[m] if d not in seen), default=0)
        return memo[m]

    return max(depth(m) for m in graph)


def test_modules_stay_small():
    """About 500 lines at most: a module reads top to bottom like the lesson that teaches it."""
    long = {module_name(p): n for p in ROOT.rglob("*.py") if (n := len(p.read_text().splitlines())) > 550}
    assert long == {}, long


if __name__ == "__main__":
    print("import levels:", import_levels())
