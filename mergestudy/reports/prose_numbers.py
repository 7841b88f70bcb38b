"""The result-like numbers typed in the prose of a Markdown document or a notebook's Markdown cells, and
the check that each is recomputed from ``data/``, a stated constant or a listed non-result.

What counts as prose
--------------------
A document without (1) its generated blocks (a line ``<!-- generated ... -->`` to the next line
``<!-- end of ... -->``, as :mod:`mergestudy.reports.markdown_blocks` writes them), (2) its fenced code
blocks (a line starting with three backticks to the next such line), (3) its display and inline maths
(``$$ ... $$``, ``$ ... $``), (4) its inline code spans (single backticks, at most 1000 characters, line breaks allowed), (5) the targets of
its links (``](...)``), (6) its HTML comments and (7) web addresses and arXiv ids (``arXiv:2503.02624``). A notebook's prose is its Markdown cells only, joined with
a blank line, each cell's lines numbered from the cell's first line (``cell 3, line 2``). What is removed
is replaced by spaces or newlines, so that every line keeps its number and every number its column.

What counts as a result-like number
-----------------------------------
In the prose, a *number* is a run of digits, with thin-space-free groups of three digits after a space
(``50 000``), an optional decimal part and an optional leading minus (``-`` or ``−``) glued to it. It is
result-like when it

- has a decimal part (``0.02``, ``5.75``), unless it is part of a longer dotted run (a version ``2.13.0``,
  an arXiv id ``2503.02624`` is caught instead: see below) or follows ``§`` (a section ``§5.4``); or
- is followed by ``%`` (with or without a space): ``99 %``, ``95%``; or
- is followed by a unit of time or distance, ``s``, ``ms``, ``µs``, ``m``, ``m/s`` (``5 s``, ``70 m``); or
- is one side of a count ``N/M`` or ``N of M`` (``68/100``, ``21 of 6000``), both sides counted.

Other integers (lesson, section, equation and seed numbers, years, episode budgets such as
``400 episodes``) name or size things; they are not result-like. A number inside a word or an
identifier (``sigma10``, ``c_h``, ``2503.02624`` after ``abs/``) is not a number at all.

How a number is covered
-----------------------
A :class:`Quote` is a piece of text that must occur in the prose, with the numbers it types. Each number
of the prose must lie inside the occurrence of some quote, whose kind is

- ``"data"``: recomputed: ``value()`` reads ``data/`` and returns every number of the quote (result-like or
  not, so that the counts and levels it names are checked too), in order, each formatted with ``fmt`` (a
  format spec such as ``".3f"``, or a callable) and compared with the typed text;
- ``"constant"``: a stated constant, ``value()`` reads it from its home in code (the paper's tables,
  a library default) and it is compared the same way; ``reason`` says where it comes from;
- ``"non-result"``: a design parameter, a threshold or a definition; not compared; ``reason`` says why.

:func:`check` returns every problem: a number no quote covers, a quote that does not occur, a quote whose
typed numbers differ from its value.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

_NUMBER = re.compile(r"(?<![\w.§−-])([−-]?)(\d{1,3}(?: \d{3})+(?!\d)|\d+)(\.\d+)?(?![\w])")
_UNIT = re.compile(r"\s?(?:%|µs\b|ms\b|m/s\b|s\b|m\b)")
_COUNT_AFTER = re.compile(r"\s?/\s?\d|\s+of\s+\d")
_COUNT_BEFORE = re.compile(r"\d\s?/\s?$|\d\s+of\s+$")


@dataclass(frozen=True)
class Number:
    """A result-like number of a document's prose: its text as typed, where it starts, its line and the
    line's text."""
    text: str
    start: int
    line: str  # "line 12" or "cell 3, line 2"
    context: str


def _blank(match: re.Match) -> str:
    return re.sub(r"[^\n]", " ", match.group(0))


def prose(text: str) -> str:
    """``text`` with everything that is not prose blanked out (see the module's docstring); same length,
    same line breaks."""
    steps = [r"^<!-- generated [^\n]*-->\n.*?^<!-- end of [^\n]*-->$", r"<!--.*?-->", r"^\s*```.*?^\s*```",
             r"\$\$.*?\$\$", r"(?<![\\\w])\$[^$\n]+\$", r"`[^`]{1,1000}`", r"\]\([^)\s]*\)", r"<[^>\n]+>",
             r"https?://\S+", r"arXiv:\s?\S+"]
    for pattern in steps:
        text = re.sub(pattern, _blank, text, flags=re.S | re.M)
    return text


def numbers(text: str, line_names: Callable[[int], str] | None = None) -> list[Number]:
    """The result-like numbers of ``text``'s prose (the rule of the module's docstring), in order."""
    p = prose(text)
    lines = text.splitlines()
    out = []
    for m in _NUMBER.finditer(p):
        after, before = p[m.end():m.end() + 8], p[max(0, m.start() - 8):m.start()]
        decimal = m.group(3) is not None and not re.match(r"\.\d", p[m.end():m.end() + 2])
        if not (decimal or _UNIT.match(after) or _COUNT_AFTER.match(after) or _COUNT_BEFORE.search(before)):
            continue
        row = p.count("\n", 0, m.start())
        name = line_names(row) if line_names else f"line {row + 1}"
        out.append(Number(m.group(0), m.start(), name, lines[row].strip()))
    return out


def notebook_markdown(path: str | Path) -> tuple[str, Callable[[int], str]]:
    """A notebook's Markdown cells joined by blank lines, and a function naming the cell and line of a
    0-based line of that text."""
    cells = json.loads(Path(path).read_text(encoding="utf-8"))["cells"]
    parts, names = [], []
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "markdown":
            continue
        src = "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]
        for j, _ in enumerate(src.split("\n")):
            names.append(f"cell {i}, line {j + 1}")
        names.append(f"after cell {i}")
        parts.append(src)
    return "\n\n".join(parts), lambda row: names[row] if row < len(names) else f"line {row + 1}"


@dataclass(frozen=True)
class Quote:
    """Text of a document's prose and the numbers it types (see the module's docstring).

    ``doc`` is the document's path from the repository's root; ``text`` must occur in its prose (exactly,
    after runs of white space are made one space); ``kind`` is ``"data"``, ``"constant"`` or
    ``"non-result"``; ``value`` returns the quote's numbers in order (a number or a sequence); ``fmt``
    formats each (a format spec or a callable, one for all or a sequence, one per number; a value that is
    already a string is compared as it is)."""
    doc: str
    text: str
    kind: str = "data"
    value: Callable[[], object] | None = None
    fmt: object = None
    reason: str = ""
    every: bool = field(default=True)  # cover every occurrence of the text (False: the first only)


def _squash(s: str) -> tuple[str, list[int]]:
    """``s`` with each run of white space one space, and the index in ``s`` of each character kept."""
    out, idx, prev_space = [], [], False
    for i, ch in enumerate(s):
        if ch.isspace():
            if prev_space:
                continue
            out.append(" ")
            prev_space = True
        else:
            out.append(ch)
            prev_space = False
        idx.append(i)
    return "".join(out), idx


def _norm(s: str) -> str:
    return s.replace("−", "-").replace(" ", "")


def _formatted(quote: Quote) -> list[str]:
    values = quote.value()
    values = list(values) if isinstance(values, (list, tuple)) else [values]
    fmts = quote.fmt if isinstance(quote.fmt, (list, tuple)) else [quote.fmt] * len(values)
    out = []
    for v, f in zip(values, fmts):
        if isinstance(v, str):  # a value the reader has already formatted
            out.append(v)
        elif callable(f):
            out.append(f(v))
        elif f is None:
            out.append(str(v))
        else:
            out.append(format(v, f))
    return [_norm(s) for s in out]


def check(docs: dict[str, tuple[str, Callable[[int], str] | None]], quotes: Iterable[Quote]) -> list[str]:
    """Every problem of the documents ``docs`` (``path -> (text, line_names)``) against ``quotes``:
    an uncovered result-like number, a quote not found, a recomputed or constant quote whose typed
    numbers differ from its value. One line each, naming the document and the line."""
    problems = []
    by_doc: dict[str, list[Quote]] = {}
    for q in quotes:
        by_doc.setdefault(q.doc, []).append(q)
    for doc, (text, names) in docs.items():
        found = numbers(text, names)
        every_number = [(m.start(), m.group(0)) for m in _NUMBER.finditer(prose(text))]
        squashed, idx = _squash(prose(text))
        covered: set[int] = set()
        for q in by_doc.get(doc, []):
            target = re.sub(r"\s+", " ", q.text)
            spans = [m.start() for m in re.finditer(re.escape(target), squashed)]
            if not spans:
                problems.append(f"{doc}: quoted text not found in its prose: {q.text!r}")
                continue
            if not q.every:
                spans = spans[:1]
            for s in spans:
                lo, hi = idx[s], idx[s + len(target) - 1] + 1
                inside = [n for n in found if lo <= n.start < hi]
                covered.update(n.start for n in inside)
                if q.kind == "non-result":
                    if not q.reason:
                        problems.append(f"{doc}: non-result {q.text!r} has no reason")
                    continue
                try:
                    want = _formatted(q)
                except Exception as err:  # a reader that fails is a problem, not a crash
                    problems.append(f"{doc}: {q.text!r}: its value could not be computed: {err!r}")
                    continue
                typed = [_norm(t) for start, t in every_number if lo <= start < hi]
                if typed != want:
                    where = inside[0].line if inside else "?"
                    problems.append(f"{doc}, {where}: {q.text!r} types {typed} but {q.kind} gives {want}")
        for n in found:
            if n.start not in covered:
                problems.append(f"{doc}, {n.line}: result-like number {n.text!r} is not covered: {n.context}")
    return problems


__all__ = ["Number", "Quote", "check", "notebook_markdown", "numbers", "prose"]
