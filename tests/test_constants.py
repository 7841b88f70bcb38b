"""Each constant has one home: a public constant is assigned at module level in exactly one module of
the two packages, the shield, density, seed and run-file constants live where their homes say, and no
module spells out a copy of their values (the shield or density names, a seed band, ``2**32``).

The packages are read with ``ast``, not imported, so a copy is found wherever it is written.
"""

from __future__ import annotations

import ast
import functools
import re
from collections import defaultdict
from pathlib import Path

import pytest

from mergelab.sim.density import DENSITY_NAMES
from mergelab.sim.shield_names import PREDICTORS, SHIELDS
from mergelab.training.config import SHIELD_CHOICES
from mergelab.training.run_files import RUN_FILES

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("mergelab", "mergestudy")
HOMES = {
    # shields
    "PREDICTORS": "mergelab.sim.shield_names", "SHIELDS": "mergelab.sim.shield_names",
    "SHIELD_CHOICES": "mergelab.training.config",
    "SITUATIONS": "mergelab.sim.shield", "HORIZON_SITUATIONS": "mergelab.sim.horizon_shield",
    # densities
    "DENSITY_PRESETS": "mergelab.sim.density", "DENSITY_NAMES": "mergelab.sim.density",
    "DENSITIES": "mergestudy.paper.tables", "DENSITY_HELP": "mergelab.ui.arguments",
    # seed bands
    **{name: "mergelab.training.seeds" for name in (
        "EXAMPLE_SEED_BASE", "FINAL_EVAL_SEED_BASE", "CONFIRMATORY_SEED_BASE", "GAP_SEED_BASE",
        "FRONTIER_SEED_BASE", "EVAL_SEED_BASE", "SEED_BOUND", "SEED_BANDS", "REPORT_SEEDS")},
    # a run directory's files
    **{name: "mergelab.training.run_files" for name in (
        "CONFIG_FILE", "LOG_FILE", "EVAL_LOG_FILE", "CHECKPOINT_FILE", "POLICY_FILE", "RUN_FILES",
        "SEED_DIR_PREFIX")},
    "COLLECTED_FILES": "mergestudy.experiments.collect",
    "SWEEP_STATUS_FILE": "mergestudy.experiments.sweep", "CAMPAIGN_STATUS_FILE": "mergestudy.experiments.campaign",
    # presets: the campaigns (the methods are the registry, mergelab.training.methods.METHODS)
    "CAMPAIGN_PRESETS": "mergestudy.experiments.campaign",
}
"""Where each constant of the shields, densities, seed bands and run files is defined."""
TWO_MEANINGS = {"DIGITS": {"mergestudy.claims.verdicts", "mergestudy.studies.risk_dial"}}
"""Names still defined in two modules with two meanings (the paper metrics' digits and the dial's);
the test fails once either is renamed, so that this list only shrinks."""


def module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@functools.cache
def trees() -> dict[str, ast.Module]:
    return {module_name(p): ast.parse(p.read_text()) for pkg in PACKAGES for p in sorted((REPO / pkg).rglob("*.py"))}


def module_constants(tree: ast.Module) -> set[str]:
    """Upper-case names assigned at module level (``X = ...``, ``X: T = ...``, ``X, Y = ...``)."""
    names = set()
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        for target in targets:
            for n in ast.walk(target):
                if isinstance(n, ast.Name) and n.id.isupper() and not n.id.startswith("_"):
                    names.add(n.id)
    return names


@functools.cache
def definitions() -> dict[str, frozenset[str]]:
    found = defaultdict(set)
    for module, tree in trees().items():
        for name in module_constants(tree):
            found[name].add(module)
    return {name: frozenset(mods) for name, mods in found.items()}


def test_every_public_constant_is_assigned_in_one_module():
    twice = {name: mods for name, mods in definitions().items() if len(mods) > 1}
    assert twice == TWO_MEANINGS, "constants assigned in several modules (import them from one home instead)"


@pytest.mark.parametrize("name", sorted(HOMES))
def test_each_constant_lives_in_its_home(name):
    assert definitions().get(name) == {HOMES[name]}


def docstring_nodes(tree: ast.AST) -> set[int]:
    """ids of the string constants that are docstrings (of modules, classes, functions, attributes)."""
    return {id(node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)}


COPIES = {"the shields' names": set(SHIELDS), "the predictors' names": set(PREDICTORS),
          "no shield and the shields": {"none", *SHIELDS}, "the shield options": set(SHIELD_CHOICES),
          "the density presets": set(DENSITY_NAMES), "the run files": set(RUN_FILES)}
SPELLED = re.compile(r"\b(low\W{1,3}medium\W{1,3}high|high\W{1,3}medium\W{1,3}low|mpc\W{1,3}simple|none\W{1,3}mpc)\b")
"""The names of a home written out in a string of code (a help text, a message)."""


def copies_in(module: str, tree: ast.Module) -> list[str]:
    home_of = {"the shields' names": "mergelab.sim.shield_names", "the predictors' names": "mergelab.sim.shield_names",
               "the density presets": "mergelab.sim.density"}
    docs, found = docstring_nodes(tree), []
    for node in ast.walk(tree):
        elts = node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else \
            [k for k in node.keys if k is not None] if isinstance(node, ast.Dict) else None
        if elts:
            strings = [e.value for e in elts if isinstance(e, ast.Constant) and isinstance(e.value, str)]
            for what, names in COPIES.items():
                if len(strings) == len(elts) and set(strings) == names and home_of.get(what) != module:
                    found.append(f"{module}:{node.lineno}: a copy of {what}")
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs \
                and SPELLED.search(node.value):
            found.append(f"{module}:{node.lineno}: {node.value[:60]!r} spells out the names")
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow) and module != "mergelab.training.seeds" \
                and [getattr(node.left, "value", None), getattr(node.right, "value", None)] == [2, 32]:
            found.append(f"{module}:{node.lineno}: 2**32 (mergelab.training.seeds.SEED_BOUND)")
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args.args[len(node.args.args) - len(node.args.defaults):] + node.args.kwonlyargs
            defaults = node.args.defaults + [d for d in node.args.kw_defaults]
            for arg, default in zip(args, defaults):
                if arg.arg == "seed_base" and isinstance(default, ast.Constant) and type(default.value) is int:
                    found.append(f"{module}:{node.lineno}: {node.name}({arg.arg}={default.value!r}): a seed band "
                                 "of mergelab.training.seeds")
    return found


def test_no_module_spells_out_a_copy_of_a_home():
    found = [c for module, tree in trees().items() for c in copies_in(module, tree)]
    assert found == []


def test_the_check_finds_copies():
    """The scan above is not vacuous: it finds each kind of copy in a module written to have them."""
    tree = ast.parse('PAPER = ("mpc", "simple")\nD = {"high": 1, "medium": 2, "low": 3}\n'
                     'H = "one of low, medium, high"\nB = 2**32\ndef f(seed_base=100000): ...\n')
    assert len(copies_in("mergestudy.somewhere", tree)) == 5


def test_help_offers_every_shield_and_density():
    """``--help`` builds its choices from the homes: every shield and density preset is offered."""
    import argparse

    from mergelab.ui import cli

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("evaluate", "render", "train"):
        shield = next(a for a in sub.choices[command]._actions if "--shield" in a.option_strings)
        assert set(SHIELDS) <= set(shield.choices), command
        density = next(a for a in sub.choices[command]._actions if "--density" in a.option_strings)
        assert all(d in density.help for d in DENSITY_NAMES), command
