"""The ``mergelab`` parser is built without the heavy libraries, so ``mergelab --help`` starts at once."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("torch", "highway_env", "matplotlib", "gymnasium.envs.box2d", "pandas", "osqp")

PROBE = """
import sys
import mergelab.ui.cli as c
parser = c.build_parser()
parser.format_help()
print(",".join(m for m in {heavy!r} if m in sys.modules))
"""


def test_build_parser_imports_no_heavy_module():
    out = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY)], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "", f"build_parser() imported {out.stdout.strip()}"


@pytest.mark.parametrize("argv", [["train", "--help"], ["evaluate", "--help"]])
def test_subcommand_help_lists_the_deferred_choices(argv, capsys):
    """A subcommand's own help still names its methods / agents (read when that help is shown)."""
    from mergelab.ui import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    assert exit_.value.code == 0
    text = "".join(capsys.readouterr().out.split())  # argparse wraps lines, also at hyphens
    if argv[0] == "train":
        from mergelab.training.methods import METHODS

        assert all(f"{name}:" in text for name in METHODS) and "methods:" in text
    else:
        from mergelab.training.evaluation import AGENTS
        from mergelab.training.seeds import FINAL_EVAL_SEED_BASE

        assert all(name in text for name in AGENTS) and f"default{FINAL_EVAL_SEED_BASE}" in text


def test_deferred_choices_still_reject_bad_values(capsys):
    from mergelab.ui import cli

    with pytest.raises(SystemExit) as exit_:
        cli.main(["train", "--algo", "no-such-method"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "--algo" in err and "no-such-method" in err and "sacd-lag-tm" in err


def _parsers(parser):
    """``parser`` and every subcommand's parser below it."""
    import argparse

    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _parsers(sub)


def test_every_deferred_choice_of_every_command_resolves():
    """Each deferred list of choices names a module attribute that exists and is not empty (a stale one
    breaks that command's ``--help`` and every value given to its option)."""
    from mergelab.ui import cli
    from mergelab.ui.deferred import DeferredChoices

    found = []
    for parser in _parsers(cli.build_parser()):
        for action in parser._actions:
            if isinstance(action.choices, DeferredChoices):
                found.append((parser.prog, action.dest, len(list(action.choices))))
    assert len(found) >= 5 and all(n > 0 for _, _, n in found), found
