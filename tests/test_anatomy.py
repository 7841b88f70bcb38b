"""What a dial has to trade: the split of an evaluation's cost, and the gaps the traffic offers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mergestudy.studies.dial_scenes import cost_anatomy, gap_spread, main_lane_gaps

DATA = Path(__file__).resolve().parents[1] / "data"


def _row(cost, success):
    return {"cost": cost, "success": success}


def test_cost_anatomy_splits_the_cost_between_failed_and_successful_episodes():
    rows = [_row(0.0, True), _row(0.0, True), _row(0.1, True), _row(1.0, False)]
    a = cost_anatomy(rows)
    assert a["episodes"] == 4
    assert a["average_cost"] == pytest.approx(1.1 / 4)
    assert a["failure_rate"] == pytest.approx(0.25)
    assert a["from_failed"] == pytest.approx(1.0 / 1.1)
    assert a["success_cost"] == pytest.approx(0.1 / 3)
    assert a["success_cost_positive"] == pytest.approx(1 / 3)


def test_cost_anatomy_edge_cases_and_bad_rows():
    free = cost_anatomy([_row(0.0, True), _row(0.0, True)])
    assert free["from_failed"] is None and free["success_cost"] == 0.0 and free["success_cost_positive"] == 0.0
    failed = cost_anatomy([_row(0.6, False)])
    assert failed["from_failed"] == 1.0 and failed["success_cost"] is None and failed["success_cost_positive"] is None
    for bad in ([], [{"cost": 0.1}], [{"cost": "a lot", "success": True}]):
        with pytest.raises(ValueError):
            cost_anatomy(bad)


def test_cost_anatomy_agrees_with_a_committed_evaluation():
    report = json.loads((DATA / "dial" / "risk90" / "seed1" / "eval_medium.json").read_text())
    a = cost_anatomy(report["per_episode"])
    m = report["metrics"]
    assert a["episodes"] == m["episodes"]
    assert a["average_cost"] == pytest.approx(m["average_cost"])
    assert a["failure_rate"] == pytest.approx(1 - m["success_rate"] / 100)
    assert 0 < a["from_failed"] <= 1


def test_gaps_at_reset_follow_the_spacing_rule():
    from mergelab.sim.factory import make_env

    env = make_env(0.8, None, None, None)
    try:
        for seed in (0, 1, 2):
            env.reset(seed=seed)
            u = env.unwrapped
            gaps, heads = main_lane_gaps(env, window=(-1e4, 1e4))  # every pair of cars
            length = u.traffic()[0].LENGTH
            assert len(gaps) == len(u.initial_gaps)
            # d = d_s + v_rear / rho, centre to centre; placed from the leader backwards
            assert np.sort(gaps + length) == pytest.approx(np.sort(u.initial_gaps))
            assert heads.min() >= 1 / u.rho  # bumper gap / v_rear = (d_s - length) / v_rear + 1 / rho
            near, _ = main_lane_gaps(env)  # the window around the merge zone keeps fewer
            assert 0 < len(near) < len(gaps)
    finally:
        env.close()


def test_gap_spread_reports_each_step_and_refuses_bad_input():
    out = gap_spread(0.8, scenes=3, at_steps=(4, 0))
    assert [r["step"] for r in out] == [0, 4] and [r["time_s"] for r in out] == [0.0, 2.0]
    for r in out:
        assert r["scenes"] == 3
        assert 0 < r["gap_min_m"] <= r["gap_max_m"]
        assert 0 < r["headway_min_s"] <= r["headway_max_s"]
        assert 1.0 <= r["ratio_median"] <= r["ratio_p90"]
    assert out[0]["headway_min_s"] >= 1 / 0.8
    for kwargs in ({"scenes": 0}, {"at_steps": ()}, {"at_steps": (1, 1)}, {"at_steps": (-1,)}, {"at_steps": 3},
                   {"seed_base": -5}, {"density": "dense"}):
        with pytest.raises(ValueError):
            gap_spread(**{"scenes": 1, **kwargs})


def test_the_frontier_drives_the_scene_it_is_given_and_names_its_files(tmp_path):
    from mergestudy.studies.dial_scenes import cut_in_frontier, frontier_name, write_frontier

    paper = cut_in_frontier(tolerances=[4.0], episodes=4)
    jittered = cut_in_frontier(tolerances=[4.0], episodes=4, env_config={"gap_jitter": 0.6})
    assert paper[0]["episodes"] == jittered[0]["episodes"] == 4
    # the same seeds in other scenes: the merges differ
    assert (paper[0]["time_to_merge_s"], paper[0]["headway_mean_s"]) != \
        (jittered[0]["time_to_merge_s"], jittered[0]["headway_mean_s"])
    assert frontier_name() == "frontier" and frontier_name(0.6) == "frontier-gaps0.6"
    paths = write_frontier(tmp_path, episodes=2, gap_jitter=0.3)
    assert paths["md"].name == "frontier-gaps0.3.md" and json.loads(paths["json"].read_text())["gap_jitter"] == 0.3
    assert "U[0.7, 1.3]" in paths["md"].read_text()
    with pytest.raises(ValueError, match="gap_jitter"):
        cut_in_frontier(tolerances=[4.0], episodes=2, env_config={"gap_jitter": 2.0})
