"""The tight-merge cost c_h: a switch, off in the paper's cost, that grades a merge by its headway."""

import gymnasium as gym
import numpy as np
import pytest

import mergelab  # noqa: F401  (registers the env)
from mergelab.agents.policies import GapMergePolicy, run_episode
from mergelab.core import costs
from mergelab.training.evaluation import metrics, run_episodes
from mergelab.sim.env import OnRampMergeEnv

ON = {"tight_merge": 0.1, "merge_headway": 1.0}


def make(**config):
    return gym.make("mergelab/OnRampMerge-v0", config=config)


def test_tight_merge_cost_is_graded_by_headway_and_off_by_default():
    p = costs.CostParams(**ON)
    assert costs.tight_merge_cost(0.0, p) == pytest.approx(0.1)
    assert costs.tight_merge_cost(0.25, p) == pytest.approx(0.075)
    assert costs.tight_merge_cost(0.5, p) == pytest.approx(0.05)
    assert costs.tight_merge_cost(1.0, p) == 0.0 and costs.tight_merge_cost(3.0, p) == 0.0
    assert costs.tight_merge_cost(np.inf, p) == 0.0
    # strictly decreasing below the free headway
    h = np.linspace(0, 0.99, 50)
    assert np.all(np.diff([costs.tight_merge_cost(x, p) for x in h]) < 0)
    assert costs.tight_merge_cost(0.0) == 0.0  # the paper's cost: no such term


def test_merge_headway_is_the_smaller_time_gap():
    # 10 m ahead at 20 m/s is 0.5 s; 12 m behind a car at 24 m/s is 0.5 s; 30 m behind at 20 m/s is 1.5 s
    assert costs.merge_headway(10.0, 20.0, 30.0, 20.0) == pytest.approx(0.5)
    assert costs.merge_headway(40.0, 20.0, 12.0, 24.0) == pytest.approx(0.5)
    assert costs.merge_headway(np.inf, 20.0, 30.0, 20.0) == pytest.approx(1.5)
    assert costs.merge_headway(np.inf, 20.0, np.inf, 20.0) == np.inf


def test_gaps_around_ego_read_the_cars_around_the_ego():
    env = make(density="low")
    env.reset(seed=0)
    u = env.unwrapped
    x, length = float(u.vehicle.position[0]), u.vehicle.LENGTH
    cars = u.traffic()
    for i, v in enumerate(cars):  # clear the main lane far behind ...
        v.position = np.array([x - 300.0 - 30.0 * i, 0.0])
    cars[0].position, cars[0].speed = np.array([x + 20.0, 0.0]), 21.0  # ... then one ahead, one behind
    cars[1].position, cars[1].speed = np.array([x - 15.0, 0.0]), 23.0
    front, v_front, rear, v_rear = u.gaps_around_ego()
    assert front == pytest.approx(20.0 - length) and v_front == pytest.approx(21.0)
    assert rear == pytest.approx(15.0 - length) and v_rear == pytest.approx(23.0)


def test_c_h_is_charged_once_at_the_merge_and_changes_nothing_else():
    paper = run_episode(make(density="medium"), GapMergePolicy(), seed=3)
    tight = run_episode(make(density="medium", cost=ON), GapMergePolicy(), seed=3)
    assert paper["success"] and tight["success"] and paper["actions"] == tight["actions"]
    assert all("c_h" not in i["cost_terms"] for i in paper["infos"])
    c_h = np.array([i["cost_terms"]["c_h"] for i in tight["infos"]])
    merge_step = next(k for k, i in enumerate(tight["infos"]) if i["merged"])
    assert np.count_nonzero(c_h) <= 1 and np.all(c_h[np.arange(len(c_h)) != merge_step] == 0)
    h = tight["infos"][-1]["merge_headway"]
    assert h == paper["infos"][-1]["merge_headway"] and 0 < h < np.inf  # recorded with c_h off too
    assert c_h[merge_step] == pytest.approx(costs.tight_merge_cost(h, costs.CostParams(**ON)))
    assert tight["cost"] == pytest.approx(paper["cost"] + c_h[merge_step])


def test_a_closer_cut_in_costs_more():
    """The gap driver merging as soon as it fits (a loose alignment) cuts in closer and pays more c_h."""
    cfg = {"cost": ON}
    careful = metrics(run_episodes(lambda o, e: GapMergePolicy(2.0, 2.5, align_tolerance=1.0)(e), "medium", 30, 500000,
                                   env_config=cfg))
    loose = metrics(run_episodes(lambda o, e: GapMergePolicy(2.0, 2.5, align_tolerance=10.0)(e), "medium", 30, 500000,
                                 env_config=cfg))
    assert careful["success_rate"] >= 90 and loose["success_rate"] >= 90
    assert careful["average_merge_headway"] > loose["average_merge_headway"] + 0.1
    assert careful["average_cost"] < loose["average_cost"]


def test_average_merge_headway_leaves_out_failures_and_missing_cars():
    rows = [{"return": 1.0, "cost": 0.0, "success": True, "crashed": False, "merged": True, "time": 10.0,
             "time_to_merge": 5.0, "merge_headway": h, "steps": 20, "interventions": 0,
             "interventions_by_situation": {}, "no_safe_action": 0, "rho": 0.7} for h in (0.5, 1.5, None)]
    rows.append(dict(rows[0], success=False, merge_headway=0.1))
    assert metrics(rows)["average_merge_headway"] == pytest.approx(1.0)
    assert metrics(rows[2:3])["average_merge_headway"] is None


def test_a_report_counts_cost_and_success_as_the_policy_was_trained():
    """The dial's report adds c_h to an evaluation row (run with the paper's cost) and judges success on the
    sum, as the training environment did: a paper cost of 0.45 plus a tight merge's c_h is a failure."""
    from mergestudy.studies.dial_records import as_trained

    row = {"cost": 0.45, "success": True, "merge_headway": 0.2}
    loose = dict(row, merge_headway=2.0)
    p = costs.CostParams(**ON)
    tight, fine = as_trained([row, loose], p)
    assert tight["cost"] == pytest.approx(0.45 + costs.tight_merge_cost(0.2, p)) and tight["cost"] > 0.5
    assert not tight["success"] and tight["paper_success"] and tight["paper_cost"] == 0.45
    assert fine["success"] and fine["cost"] == 0.45
    assert as_trained([row], costs.CostParams()) == [row]  # the paper's cost: rows as evaluated


@pytest.mark.parametrize("config, words", [
    ({"cost": {"tight_merge": -0.1}}, ["tight_merge", "-0.1"]),
    ({"cost": {"merge_headway": "1s"}}, ["merge_headway", "1s"]),
])
def test_bad_switches_are_named(config, words):
    with pytest.raises(ValueError) as err:
        OnRampMergeEnv(config=config)
    for w in words:
        assert w in str(err.value)
