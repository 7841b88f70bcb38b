"""The shields side by side: the rows the measuring functions return."""

import pytest

from mergestudy.studies import shields_compared as R


def test_collision_table_rows():
    rows = R.collision_table(("none", "mpc", "horizon"), episodes=4)
    assert [r["shield"] for r in rows] == ["none", "mpc", "horizon"]
    for r in rows:
        lo, hi = r["collision_ci"]
        assert r["collision_rate"] == r["collisions"] / 4 and lo <= r["collision_rate"] <= hi
        assert sum(r["interventions_by_situation"].values()) == pytest.approx(4 * r["interventions_per_episode"])
    assert rows[0]["interventions_by_situation"] == {} and rows[0]["no_safe_action"] == 0
    assert set(rows[1]["interventions_by_situation"]) <= {"1", "2", "3"}
    assert set(rows[2]["interventions_by_situation"]) <= {"merge", "rear", "front", "obstacle", "unexpected"}
    assert "horizon" in R.format_collisions(rows)


def test_theorem1_table_rows():
    (row,) = R.theorem1_table(("horizon",), n_states=2, n_rollouts=1)
    assert row["n_states"] == 2 and row["ci"][0] <= row["fraction"] <= row["ci"][1]
    assert sum(v["states"] for v in row["by_situation"].values()) == 2
    assert "Q_c(s, a_safe)" in R.format_theorem1([row])
