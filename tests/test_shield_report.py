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


def test_the_command_refuses_a_bad_argument_in_one_line_before_any_episode(tmp_path, capsys):
    out = tmp_path / "rows.json"
    for argv, flag in ((["collisions", "--shields", "none,nope"], "--shields"),
                       (["theorem1", "--states", "0"], "--states"),
                       (["theorem1", "--max-episodes", "-1"], "--max-episodes")):
        with pytest.raises(SystemExit) as err:
            R.main([*argv, "--json", str(out)])
        assert err.value.code == 2
        last = capsys.readouterr().err.strip().splitlines()[-1]
        assert flag in last, last
    assert not out.exists()


def test_the_command_measures_the_agent_it_is_given_and_records_how(tmp_path):
    import json

    out = tmp_path / "rows.json"
    assert R.main(["collisions", "--shields", "none", "--agent", "idle", "--episodes", "2", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["command"].endswith("collisions --shields none --agent idle --episodes 2 --json " + str(out))
    assert {"commit", "date", "cores", "wall_time_s"} <= set(doc)
    (row,) = doc["rows"]
    assert row["agent"] == "idle" and row["episodes"] == 2 and row["shield"] == "none"
    rows = R.theorem1_table(("mpc",), n_states=1, n_rollouts=1, agent="random", max_episodes=3)
    assert rows[0]["agent"] == "random" and rows[0]["max_episodes"] == 3 and rows[0]["n_states"] == 1
    # the gap driver rarely meets the shield: in three episodes it never does, and the check says so
    with pytest.raises(ValueError, match="never intervened in 3 episodes"):
        R.theorem1_table(("mpc",), n_states=1, n_rollouts=1, agent="gap", max_episodes=3)
    with pytest.raises(ValueError, match="nope"):
        R.theorem1_table(("mpc",), agent="nope")
