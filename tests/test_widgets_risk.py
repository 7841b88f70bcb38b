"""The risk dial widget's pure parts: the measured level nearest a risk, an episode's time to merge and
the picture of where the choice sits on the measured dial."""

import pytest

from mergelab.training import evaluation as E
from mergestudy.figures import risk_dial_widget as W


def _level(risk, cost, ttm, seeds=(0, 1, 2)):
    cell = lambda m: {"mean": m, "lo": None if m is None else m * 0.9, "hi": None if m is None else m * 1.1}  # noqa: E731
    return {"risk": risk, "seeds": list(seeds), "episodes": [50] * len(seeds), "cost": cell(cost),
            "time_to_merge": cell(ttm)}


TABLE = {"density": "medium", "confidence": 0.95, "risks": [10, 50, 90], "kinds": {
    "per-level": {"levels": [_level(10, 0.01, 5.9), None, _level(90, 0.03, 5.6)]},
    "conditioned": {"levels": [None, None, None]},
}}


@pytest.mark.parametrize("risk, level", [(0, 10), (29, 10), (50, 10), (51, 90), (100, 90)])
def test_the_nearest_measured_level_is_chosen(risk, level):
    pos = W.dial_position(TABLE, "per-level", risk)
    assert pos["risk"] == level  # 50 lies as near to 10 as to 90 but only 10 and 90 are measured: the lower wins
    assert (pos["cost"], pos["time_to_merge"]) == ((0.01, 5.9) if level == 10 else (0.03, 5.6))


def test_a_kind_without_measured_levels_has_no_position_and_bad_input_is_refused():
    assert W.dial_position(TABLE, "conditioned", 50) is None
    with pytest.raises(ValueError, match="kind='aggressive'"):
        W.dial_position(TABLE, "aggressive", 50)
    with pytest.raises(ValueError):
        W.dial_position(TABLE, "per-level", 150)


def test_time_to_merge_is_the_first_decision_on_the_main_lane():
    infos = [{"merged": False, "time": 0.1}, {"merged": True, "time": 5.3}, {"merged": True, "time": 5.4}]
    assert W.time_to_merge({"infos": infos}) == 5.3
    assert W.time_to_merge({"infos": infos[:1]}) is None


def test_the_picture_rings_the_chosen_level_and_marks_the_episode():
    png = W.pareto_png(TABLE, "per-level", 80, {"cost": 0.02, "time_to_merge": 5.7})
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
    assert W.pareto_png(TABLE, "conditioned", 80, {"cost": 0.0, "time_to_merge": None})[:8] == b"\x89PNG\r\n\x1a\n"


def test_one_more_policy_is_marked_where_it_lies_and_named_in_the_legend():
    import matplotlib.pyplot as plt

    from mergestudy.figures.dial_figures import mark_policy, plot_dial_pareto

    fig = plot_dial_pareto(TABLE)
    assert mark_policy(fig, {"cost": 0.08, "time_to_merge": 6.4}, "yours (risk 30 %, 600 steps)") is fig
    ax = fig.axes[0]
    stars = [line for line in ax.lines if line.get_marker() == "*"]
    assert len(stars) == 1 and (stars[0].get_xdata()[0], stars[0].get_ydata()[0]) == (0.08, 6.4)
    assert "yours (risk 30 %, 600 steps)" in [t.get_text() for t in ax.get_legend().get_texts()]
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 < 0.08 < x1 and y0 < 6.4 < y1  # the axes were widened to hold a point beyond the levels
    for bad in ({"cost": 0.01, "time_to_merge": None}, {"cost": float("nan"), "time_to_merge": 5.0}, {"cost": 0.01}):
        with pytest.raises(ValueError, match="cost|time_to_merge"):
            mark_policy(fig, bad, "bad")
    plt.close(fig)


def test_a_policy_trained_with_the_tight_merge_cost_is_driven_with_it(monkeypatch):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "data"
    tight = root / "dial-tight-pilot" / "dial-tight" / "risk10" / "seed0" / "policy.pt"
    paper = root / "dial" / "risk10" / "seed0" / "policy.pt"
    if not (tight.exists() and paper.exists()):
        pytest.skip("the committed dial policies are not in this checkout")
    reads, load = [], E.load_policy_file
    for module in (W, E):
        monkeypatch.setattr(module, "load_policy_file", lambda p: reads.append(p) or load(p))
    with_c_h = W.run_merge(10, seed=3, per_level={10: tight}, render=False)["summary"]
    assert reads == [tight]  # the file is read once, for both the policy and what it was trained with
    without = W.run_merge(10, seed=3, per_level={10: paper}, render=False)["summary"]
    assert with_c_h["merged"] and without["merged"]
    assert any("c_h" in i["cost_terms"] for i in with_c_h["infos"])
    assert not any("c_h" in i["cost_terms"] for i in without["infos"])
