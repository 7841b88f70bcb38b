"""The README and the results document: their generated blocks are the files they quote, each command
replaces in each --readme file only the blocks it holds and keeps every other byte, and the README stays
short and types no result in its prose."""

import json
import re
import shutil
from pathlib import Path

import pytest

import mergelab
from mergestudy.reports import headline as H
from mergestudy.reports import markdown_blocks as M
from mergestudy.commands import dial as dial_command
from mergestudy.commands import table as table_command
from mergelab.ui import cli

ROOT = Path(mergelab.__file__).resolve().parents[1]
DATA = ROOT / "data"
RESULTS = DATA / "results"
README = ROOT / "README.md"
DOC = ROOT / "docs" / "results.md"
ALL_BLOCKS = (*table_command.TABLE_BLOCKS, *dial_command.DIAL_BLOCKS)


def _blocks() -> dict:
    """Every block of the two documents, from the committed files it quotes."""
    return {"headline.md": (RESULTS / "headline.md").read_text(),
            "table.md": (RESULTS / "table.md").read_text(),
            "claims.md": M.claims_list((RESULTS / "claims.md").read_text()),
            "sensitivity/sigma.md": M.report_body((DATA / "sensitivity" / "sigma.md").read_text()),
            "generalisation/generalisation.md":
                M.report_body((DATA / "generalisation" / "generalisation.md").read_text()),
            "dial/dial.md": M.report_body((DATA / "dial" / "dial.md").read_text()),
            "sensitivity/eta.md": M.report_body((DATA / "sensitivity" / "eta.md").read_text()),
            "dial-tight/dial.md": M.report_body((DATA / "dial-tight" / "dial.md").read_text())}




# ---------------------------------------------------------------- the committed documents
def test_the_committed_readme_holds_the_headline_block_only_in_step_with_the_headline(tmp_path):
    assert M.blocks_held(README.read_text(), ALL_BLOCKS) == ("headline.md",)
    copy = tmp_path / "README.md"
    shutil.copy(README, copy)
    assert M.update_file(copy, {"headline.md": _blocks()["headline.md"]}) is False  # nothing to change
    assert copy.read_bytes() == README.read_bytes()


def test_the_committed_results_document_holds_every_other_block_in_step_with_its_file(tmp_path):
    others = tuple(n for n in ALL_BLOCKS if n != "headline.md")
    assert M.blocks_held(DOC.read_text(), ALL_BLOCKS) == others
    copy = tmp_path / "results.md"
    shutil.copy(DOC, copy)
    assert M.update_file(copy, {n: _blocks()[n] for n in others}) is False
    assert copy.read_bytes() == DOC.read_bytes()


def test_the_committed_headline_is_made_from_the_committed_table_and_claims():
    table = json.loads((RESULTS / "table.json").read_text())
    family = json.loads((RESULTS / "claims.json").read_text())["family"]
    assert (RESULTS / "headline.md").read_text() == H.headline_markdown(table, family)


def test_the_headline_sets_each_density_of_sacd_lag_tm_beside_the_paper_with_coverage_and_holm():
    table = json.loads((RESULTS / "table.json").read_text())
    family = json.loads((RESULTS / "claims.json").read_text())["family"]
    text = H.headline_markdown(table, family)
    row = next(r for r in table["methods"] if r["method"] == "sacd-lag-tm")
    lines = text.splitlines()
    assert lines[0].startswith("| density | success %, ours | success %, paper | collision rate, ours |")
    for i, d in enumerate(table["densities"]):  # one row per density, in the table's order
        cells = [c.strip() for c in lines[2 + i].strip("|").split("|")]
        assert cells[0] == d and len(cells) == 1 + 2 * len(H.HEADLINE_METRICS)
        for j, m in enumerate(H.HEADLINE_METRICS):
            c = row["cells"][m][d]
            assert cells[1 + 2 * j].startswith(f"{c['mean']:.{ {'success_rate': 1, 'average_time': 2}.get(m, 3)}f} [")
            assert cells[1 + 2 * j].endswith("*") == c["paper_outside"]
            assert float(cells[2 + 2 * j]) == pytest.approx(c["paper"])
    cov = table["coverage"]["coverage"]
    assert (f"holds the true mean in {100 * cov['3']['t']:.0f} % and {100 * cov['5']['t']:.0f} % of results of 3 and "
            "5 seeds, at a nominal 95 %") in text
    assert (f"Of the paper's {family['claims']} claims of a difference, {family['claims_any_holm']} keep at least one "
            f"check that holds after Holm's correction") in text
    assert "claims" not in H.headline_markdown(table)  # without the claims, no sentence on them
    no_cov = H.headline_markdown({**table, "coverage": None}, family)
    assert "nominal" not in no_cov and no_cov.count("\n|") == 1 + len(table["densities"])
    assert H.headline_markdown({**table, "methods": []}) == "No runs of sacd-lag-tm in this table: no headline.\n"


# ---------------------------------------------------------------- the README's own rules
README_LINES = 200
"""The most lines README.md may have: the set-up, the lessons, a short tour and one generated table."""
VERSION_BOUND = re.compile(r"(?:≥|<=|>=|==|~=|<|>)\s*$")
DECIMAL = re.compile(r"(?<![\w.§])\d+\.\d+(?!\.\d|\w)")
PERCENT = re.compile(r"\d+(?:\.\d+)?\s?%")


def _prose(text: str) -> str:
    """``text`` without its generated blocks, fenced code blocks, inline code spans and link targets."""
    text = re.sub(r"^<!-- generated [^\n]*-->\n.*?^<!-- end of [^\n]*-->$", "", text, flags=re.S | re.M)
    text = re.sub(r"^```.*?^```$", "", text, flags=re.S | re.M)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.sub(r"\]\([^)\s]*\)", "]", text)


def result_numbers(text: str) -> list[str]:
    """The result numbers of ``text``'s prose, by the rule that
    :func:`test_the_readme_is_short_and_its_prose_types_no_result` states."""
    prose = _prose(text)
    found = [m.group(0) for m in PERCENT.finditer(prose)]
    found += [m.group(0) for m in DECIMAL.finditer(prose) if not VERSION_BOUND.search(prose[:m.start()])]
    return found


def test_the_readme_is_short_and_its_prose_types_no_result():
    """README.md has at most 200 lines, and every number with a decimal point or a per cent sign that it
    shows comes from a generated block, so that no result is typed by hand and goes stale.

    The rule, precisely: take README.md without (1) its generated blocks, each from a line
    ``<!-- generated ... -->`` to the next line ``<!-- end of ... -->``, (2) its fenced code blocks, from a
    line starting with three backticks to the next such line, (3) its inline code spans (between single
    backticks on one line) and (4) the targets of its links, ``](...)``. What is left is the prose (tables
    written by hand included). The prose must hold no

    - per cent figure: digits, optionally a point and digits, then ``%`` with or without a space
      (``99.5 %``, ``95%``);
    - decimal number: digits, a point and digits (``0.02``, ``11.46``), except where it is part of a longer
      dotted run (a version such as 2.13.0, which the rule does not see as a decimal at all), follows a ``§``
      (a section number such as §5.4) or follows a comparison sign with optional spaces (a version bound
      such as ≥ 3.11 or ``>=2.3``).

    Integers (lesson numbers, seeds, episode counts) are allowed: they name things, they do not report them.
    """
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= README_LINES
    assert result_numbers(text) == []


@pytest.mark.parametrize("text, found", [
    ("success 99.5 % here", ["99.5 %", "99.5"]),
    ("a cost of 0.02.", ["0.02"]),
    ("95% of the time", ["95%"]),
    ("Python ≥ 3.11 and torch 2.13.0, see §5.4 and >=2.3", []),
    ("`0.57` in code and [a link](https://arxiv.org/abs/2503.02624)", []),
    ("<!-- generated by x: data/results/headline.md -->\n| 99.4 [98.4, 100.0] |\n"
     "<!-- end of data/results/headline.md -->\n", []),
    ("```python\nx = 0.0595  # 5 %\n```\n", []),
])
def test_the_prose_rule_finds_typed_results_and_lets_versions_code_and_blocks_pass(text, found):
    assert sorted(result_numbers(text)) == sorted(found)


# ---------------------------------------------------------------- blocks
def test_a_new_table_replaces_only_its_block(tmp_path):
    doc = tmp_path / "results.md"
    old = DOC.read_text()
    doc.write_text(old)
    assert M.update_file(doc, {"table.md": "| a | b |\n|---|---|\n| 1 | 2 |\n"}) is True
    new = doc.read_text()
    assert M.block(new, "table.md") == "\n| a | b |\n|---|---|\n| 1 | 2 |\n\n"
    head = old[:old.index("table.md -->\n")]
    tail = old[old.index("<!-- end of data/results/table.md -->"):]
    assert new.startswith(head) and new.endswith(tail)


def test_a_file_without_the_markers_is_refused_and_untouched(tmp_path):
    f = tmp_path / "x.md"
    f.write_text("# title\n<!-- end of data/results/table.md -->\n<!-- generated by x: data/results/table.md -->\n")
    before = f.read_bytes()
    with pytest.raises(ValueError, match="no block generated from table.md"):
        M.update_file(f, {"table.md": "t"})
    assert f.read_bytes() == before


def test_a_block_is_named_by_its_path_under_the_root_not_by_its_file_name():
    text = "<!-- generated by x: data/dial-tight/dial.md -->\nT\n<!-- end of data/dial-tight/dial.md -->\n"
    assert M.blocks_held(text, dial_command.DIAL_BLOCKS) == ("dial-tight/dial.md",)
    assert M.blocks_held(text, ("dial.md",)) == ("dial.md",)  # a bare file name matches either
    sub = "<!-- generated by x: data/results/subtable.md -->\n<!-- end of data/results/subtable.md -->\n"
    assert M.blocks_held(sub, ("table.md",)) == ()
    with pytest.raises(ValueError, match="no block generated from headline.md"):  # a start without its end
        M.blocks_held("<!-- generated by x: data/results/headline.md -->\n", ("headline.md",))


def test_update_files_writes_nothing_when_one_file_lacks_a_block(tmp_path):
    a, b = tmp_path / "a.md", tmp_path / "b.md"
    a.write_text("<!-- generated by x: table.md -->\nOLD\n<!-- end of table.md -->\n")
    b.write_text("# no blocks\n")
    with pytest.raises(ValueError, match="claims.md"):
        M.update_files({a: {"table.md": "NEW"}, b: {"claims.md": "NEW"}})
    assert "OLD" in a.read_text() and b.read_text() == "# no blocks\n"
    assert M.update_files({a: {"table.md": "NEW"}, b: {}}) == {a: True, b: False}
    assert M.block(a.read_text(), "table.md") == "\nNEW\n\n"


def test_report_body_drops_the_heading_and_demotes_the_rest():
    body = M.report_body("### The risk dial\n\nWritten by x.\n\n#### Goals\n\n| a |\n")
    assert body == "Written by x.\n\n##### Goals\n\n| a |\n"


# ---------------------------------------------------------------- mergelab table --readme, more than once
def _results_copy(tmp_path) -> Path:
    """SACD-λ-TM's committed runs with their cached evaluations, alone in ``tmp_path/results``."""
    out = tmp_path / "results"
    for seed in sorted((RESULTS / "sacd-lag-tm").glob("seed*")):
        (out / "sacd-lag-tm" / seed.name).mkdir(parents=True)
        for f in ("policy.pt", "config.json", *(p.name for p in seed.glob("eval_*.json"))):
            shutil.copy(seed / f, out / "sacd-lag-tm" / seed.name / f)
    return out


def _two_files(tmp_path) -> tuple[Path, Path]:
    readme, doc = tmp_path / "README.md", tmp_path / "results.md"
    readme.write_text("# r\n\nintro\n\n<!-- generated by x: data/results/headline.md -->\nOLD-HEADLINE\n"
                      "<!-- end of data/results/headline.md -->\n\nafter\n")
    doc.write_text("# d\n\n<!-- generated by x: data/results/table.md -->\nOLD-TABLE\n"
                   "<!-- end of data/results/table.md -->\n\nbetween\n\n"
                   "<!-- generated by x: data/results/claims.md -->\nOLD-CLAIMS\n"
                   "<!-- end of data/results/claims.md -->\n\n<!-- generated by x: data/sensitivity/sigma.md -->\n"
                   "OLD-SIGMA\n<!-- end of data/sensitivity/sigma.md -->\n")
    return readme, doc


def test_cli_table_fills_in_each_file_the_blocks_it_holds(tmp_path, capsys):
    out = _results_copy(tmp_path)
    readme, doc = _two_files(tmp_path)
    before_readme = readme.read_text()
    assert cli.main(["table", str(out), "--jobs", "1", "--claims", "--readme", str(readme), "--readme", str(doc)]) == 0
    printed = capsys.readouterr().out
    assert f"updated: {readme} (its headline.md blocks)" in printed
    assert f"updated: {doc} (its table.md, claims.md blocks)" in printed
    headline = (out / "headline.md").read_text()
    assert headline.startswith("| density |") and "| medium |" in headline
    new_readme, new_doc = readme.read_text(), doc.read_text()
    assert M.block(new_readme, "headline.md") == "\n" + headline + "\n"
    assert new_readme.replace(M.block(new_readme, "headline.md"), "OLD-HEADLINE\n") == before_readme
    assert M.block(new_doc, "table.md") == "\n" + (out / "table.md").read_text() + "\n"
    assert M.block(new_doc, "claims.md") == "\n" + M.claims_list((out / "claims.md").read_text()).strip("\n") + "\n\n"
    assert "OLD-SIGMA" in new_doc  # no σ runs beside this copy: that block is left as it was
    assert headline.strip() not in new_doc and "OLD-TABLE" not in new_doc
    assert new_doc.startswith("# d\n\n") and "\nbetween\n" in new_doc
    capsys.readouterr()
    assert cli.main(["table", str(out), "--jobs", "1", "--claims", "--readme", str(readme), "--readme", str(doc)]) == 0
    assert readme.read_text() == new_readme  # a second run changes nothing but the files' dates
    assert f"unchanged: {readme}" in capsys.readouterr().out


def _refused(argv, capsys, *texts) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(t in err[0] for t in texts), err
    return err[0]


def test_cli_table_refuses_a_readme_before_any_work_and_writes_nothing(tmp_path, capsys):
    out = _results_copy(tmp_path)
    readme, doc = _two_files(tmp_path)
    plain, broken = tmp_path / "plain.md", tmp_path / "broken.md"
    plain.write_text("# nothing generated here\n")
    broken.write_text("<!-- generated by x: data/results/table.md -->\nno end\n")
    texts = {p: p.read_bytes() for p in (readme, doc, plain, broken)}
    base = ["table", str(out), "--jobs", "1", "--claims"]
    _refused(base + ["--readme", str(readme), "--readme", str(plain)], capsys, "--readme", str(plain),
             "holds none of the blocks this command writes", "headline.md")
    _refused(base + ["--readme", str(broken), "--readme", str(readme)], capsys, "--readme", str(broken),
             "no block generated from table.md")
    _refused(base + ["--readme", str(readme), "--readme", str(readme)], capsys, "--readme", "given twice")
    _refused(base + ["--readme", str(tmp_path / "nope.md")], capsys, "--readme", "expected an existing Markdown file")
    _refused(["table", str(out), "--jobs", "1", "--readme", str(readme)], capsys, "--readme", "give --claims too")
    _refused(["table", str(out), "--jobs", "1", "--methods", "sacd-lag-tm", "--stem", "headline"], capsys,
             "--stem", "headline.md")
    assert {p: p.read_bytes() for p in texts} == texts
    assert sorted(p.name for p in out.iterdir()) == ["sacd-lag-tm"]  # no table, claims or headline written


def test_cli_readme_without_blocks_is_refused_before_any_work_on_the_committed_results(tmp_path, capsys):
    f = tmp_path / "plain.md"
    f.write_text("# nothing generated here\n")
    before = {p: p.stat().st_mtime_ns for p in RESULTS.glob("*.md")}
    _refused(["table", str(RESULTS), "--jobs", "1", "--claims", "--readme", str(f)], capsys, "--readme", str(f),
             "holds none of the blocks")
    assert {p: p.stat().st_mtime_ns for p in RESULTS.glob("*.md")} == before  # table.md, claims.md untouched


# ---------------------------------------------------------------- mergelab dial --readme, more than once
def test_cli_dial_fills_in_each_file_the_blocks_it_holds(tmp_path, capsys):
    if not (DATA / "dial-tight").is_dir():
        pytest.skip("no dial-tight runs committed")
    one, two = tmp_path / "one.md", tmp_path / "two.md"
    one.write_text("# one\n\n<!-- generated by x: data/dial/dial.md -->\nOLD-DIAL\n<!-- end of data/dial/dial.md -->\n")
    two.write_text("# two\n\n<!-- generated by x: data/dial-tight/dial.md -->\nOLD-TIGHT\n"
                   "<!-- end of data/dial-tight/dial.md -->\n\n<!-- generated by x: data/sensitivity/eta.md -->\n"
                   "<!-- end of data/sensitivity/eta.md -->\n")
    out = tmp_path / "reports"
    assert cli.main(["dial", str(DATA), "--out", str(out), "--readme", str(one), "--readme", str(two)]) == 0
    printed = capsys.readouterr().out
    assert f"updated: {one} (its dial/dial.md blocks)" in printed
    assert f"updated: {two} (its sensitivity/eta.md, dial-tight/dial.md blocks)" in printed
    a, b = one.read_text(), two.read_text()
    assert "OLD-DIAL" not in a and "Cost counted: the paper's cost." in a and "tight-merge term c_h" not in a
    assert a.startswith("# one\n\n<!-- generated by x: data/dial/dial.md -->\n\nWritten by")
    assert "OLD-TIGHT" not in b and "Cost counted: the paper's cost plus the tight-merge term c_h" in b
    assert M.block(b, "sensitivity/eta.md") == "\n" + M.report_body((out / "eta.md").read_text()).strip("\n") + "\n\n"
    tight = M.report_body((out / "dial-tight.md").read_text())
    assert M.block(b, "dial-tight/dial.md") == "\n" + tight.strip("\n") + "\n\n"


def test_cli_dial_refuses_a_file_without_its_blocks_before_any_work(tmp_path, capsys):
    one = tmp_path / "one.md"
    one.write_text("<!-- generated by x: data/dial/dial.md -->\n<!-- end of data/dial/dial.md -->\n")
    plain = tmp_path / "plain.md"
    plain.write_text("# nothing\n<!-- generated by x: data/results/table.md -->\n"
                     "<!-- end of data/results/table.md -->\n")
    before = one.read_bytes()
    _refused(["dial", str(DATA), "--out", str(tmp_path / "r2"), "--readme", str(one), "--readme", str(plain)], capsys,
             "--readme", str(plain), "holds none of the blocks", "dial/dial.md")
    assert not (tmp_path / "r2").exists() and one.read_bytes() == before


def test_the_readme_says_how_long_training_your_own_takes_as_the_committed_benchmark_measured():
    """The README's minutes and seeds for training your own are the committed ``mergelab bench pass``
    medians (run wall time, minutes rounded), its seed count and its missed caps."""
    bench = json.loads((DATA / "speed" / "bench_pass.json").read_text())
    text = " ".join(README.read_text(encoding="utf-8").split())
    m = re.search(r"took a median of about (\d+) minutes over (\d+) seeds with the two-core collection, the "
                  r"minibatch of (\d+), the (\w+) products and the checks in chunks of (\d+) scenes that lesson 06 "
                  r"uses \((\d+) of the (\d+) seeds did not pass within (\d+) 000 steps\) and about (\d+) minutes "
                  r"with the paper's one-core loop", text)
    assert m, "the README's sentence on training your own is missing or reworded"
    minutes_async, seeds, batch, precision, chunk, missed, seeds_again, cap_k, minutes_sync = m.groups()
    minutes_async, seeds, batch, chunk, missed, seeds_again, cap_k, minutes_sync = map(
        int, (minutes_async, seeds, batch, chunk, missed, seeds_again, cap_k, minutes_sync))
    assert bench["settings"]["async_agent"] == {"batch_size": batch, "update_precision": precision}
    assert bench["settings"]["async_chunk_episodes"] == chunk
    assert minutes_async == round(bench["async"]["median_run_wall_time"] / 60)
    assert minutes_sync == round(bench["sync"]["median_run_wall_time"] / 60)
    assert seeds == seeds_again == bench["settings"]["seeds"] == bench["async"]["seeds"]
    assert missed == bench["async"]["missed_cap"] and 1000 * cap_k == bench["settings"]["cap"]
    assert bench["cores"] == 2 and "2 cores" in text
