"""Every code block of the README and the results document works as written: each ``python`` block runs
in a fresh interpreter in an empty folder, and each ``mergelab`` command line of a ``bash`` block parses (its
subcommand exists and its arguments are accepted; nothing is run)."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from mergelab.ui.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = (ROOT / "README.md", ROOT / "docs" / "results.md")


def blocks(language: str, documents=DOCUMENTS) -> list[str]:
    return [block for doc in documents
            for block in re.findall(rf"^```{language}\n(.*?)^```", doc.read_text(), flags=re.S | re.M)]


def command_lines() -> list[str]:
    lines = []
    for block in blocks("bash"):
        for line in block.splitlines():
            for part in line.split("&&"):
                part = part.split("#")[0].strip()
                if part.startswith("mergelab "):
                    lines.append(part)
    return lines


def test_the_documents_have_code_to_check():
    assert blocks("python", DOCUMENTS[:1]) and command_lines()
    assert any("--readme README.md --readme docs/results.md" in line for line in command_lines())


@pytest.mark.parametrize("number", range(len(blocks("python"))))
def test_each_python_block_runs(number, tmp_path):
    code = blocks("python")[number]
    env = {**os.environ, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "offscreen"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]


@pytest.mark.parametrize("line", command_lines())
def test_each_mergelab_command_line_parses(line):
    argv = shlex.split(line)[1:]
    args = build_parser(argv[0]).parse_args(argv)
    assert callable(getattr(args, "func", None))
