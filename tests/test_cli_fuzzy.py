"""The faces of the fuzzy module: the ``mergelab fuzzy`` subcommand and the lesson-02 widget panel."""

from __future__ import annotations

import pytest

from mergelab.ui.cli import main


def test_worked_example_prints_steps_and_eta(capsys):
    assert main(["fuzzy", "--density", "0.57", "--risk", "45"]) == 0
    out = capsys.readouterr().out
    assert "conservative 0.2500" in out and "low 0.6500" in out
    assert "small 0.2500  medium 0.3500  large 0.6500" in out
    assert "eta = 0.0594" in out


def test_plot_is_saved(tmp_path, capsys):
    png = tmp_path / "agg.png"
    assert main(["fuzzy", "--density", "0.57", "--risk", "45", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000


@pytest.mark.parametrize("argv, text", [
    (["--density", "0.4", "--risk", "45"], "--density 0.4: expected a finite number in [0.5, 1]"),
    (["--density", "0.6", "--risk", "101"], "--risk 101.0: expected a finite number in [0, 100]"),
    (["--density", "nan", "--risk", "45"], "--density nan: expected a finite number"),
    (["--density", "0.6", "--risk", "45", "--resolution", "0"], "--resolution 0: expected an integer in 3..1000000"),
    (["--density", "0.6", "--risk", "45", "--plot", "."], "--plot '.': expected a file path"),
    (["--density", "0.6", "--risk", "45", "--plot", "out.txt"], "expected a file name ending in one of"),
])
def test_bad_input_is_a_clean_error(argv, text, capsys):
    assert main(["fuzzy", *argv]) == 2
    assert text in capsys.readouterr().err


# --------------------------------------------------------------------------- the widget panel (lesson 02)
def test_panel_builds_headless_and_follows_the_library():
    from mergelab.core import fuzzy
    from mergelab.ui.widgets.fuzzy_panel import FuzzyPanel

    panel = FuzzyPanel(surface_n=11)
    assert panel.eta == pytest.approx(fuzzy.cost_limit(0.57, 45))
    panel.density.value, panel.risk.value = 0.9, 10.0
    assert panel.eta == pytest.approx(fuzzy.cost_limit(0.9, 10.0))
    panel.rule.value = ("conservative", "high")
    assert panel.consequent.value == "small"
    panel.consequent.value = "large"  # edit one rule of Table I
    assert panel.system.rules[("conservative", "high")] == "large"
    assert panel.eta == pytest.approx(fuzzy.DEFAULT.with_rule("conservative", "high", "large").cost_limit(0.9, 10.0))
    assert "crimson" in panel.table.value
    panel.reset.click()
    assert panel.system is fuzzy.DEFAULT and panel.consequent.value == "small"


def test_panel_reports_when_no_rule_fires():
    from mergelab.core.fuzzy import FuzzyCostLimit
    from mergelab.ui.widgets.fuzzy_panel import FuzzyPanel

    panel = FuzzyPanel(surface_n=11)
    panel.set_system(FuzzyCostLimit(rules={("aggressive", "low"): "large"}))
    assert panel.eta is None and "no rule fires" in panel.readout.value
