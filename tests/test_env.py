"""The on-ramp merge environment (SPEC §1)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mergelab  # noqa: F401  (registers the env)
from mergelab.core import actions as A
from mergelab.sim.density import sample_density
from mergelab.sim.env import GEOMETRY, OnRampMergeEnv
from mergelab.agents.policies import GapMergePolicy, always, random_policy, run_episode


def make(**config):
    return gym.make("mergelab/OnRampMerge-v0", config=config)


def test_env_checker_passes():
    env = make()
    check_env(env.unwrapped, skip_render_check=True)


def test_geometry_on_the_built_road():
    env = make()
    env.reset(seed=3)
    u = env.unwrapped
    net = u.road.network
    main = [net.get_lane(("a", "b", 0)), net.get_lane(("b", "c", 0)), net.get_lane(("c", "d", 0))]
    accel = net.get_lane(("b", "c", 1))
    assert all(lane.width == 5.0 for lane in main + [accel])
    assert accel.length == pytest.approx(70.0)
    assert accel.position(0, 0)[1] - main[1].position(0, 0)[1] == pytest.approx(5.0)
    assert accel.position(0, 0)[0] == pytest.approx(main[1].position(0, 0)[0])  # beside the main lane
    # ego starts on the ramp, 80 m along the road before the merge zone
    ramp = net.get_lane(("j", "k", 0)).length + net.get_lane(("k", "b", 0)).length
    assert u.vehicle.lane_index == ("j", "k", 0)
    assert ramp == pytest.approx(80.0)
    assert GEOMETRY.merge_start - u.vehicle.position[0] == pytest.approx(80.0)
    assert GEOMETRY.goal_x - GEOMETRY.merge_end == pytest.approx(30.0)
    # the obstacle closes the acceleration lane at its end
    (obstacle,) = u.road.objects
    np.testing.assert_allclose(obstacle.position, accel.position(70.0, 0.0))
    # eleven IDM vehicles on the main lane, no lane changes
    traffic = u.traffic()
    assert len(traffic) == 11
    assert all(abs(v.position[1]) < 1e-9 and not v.enable_lane_change for v in traffic)
    leader = max(v.position[0] for v in traffic)
    gap0 = 12.0 + max(v.speed for v in traffic) / 0.5
    assert abs(leader - GEOMETRY.merge_end) <= gap0


def test_observation_has_ego_row_and_relative_rows():
    env = make()
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    rows = obs.reshape(9, 5)
    ego = u.vehicle
    assert rows[0, 0] == 1.0
    assert rows[0, 1] == pytest.approx((ego.position[0] - GEOMETRY.merge_end) / 200.0, abs=1e-6)
    assert rows[0, 2] == pytest.approx(ego.position[1] / 15.0, abs=1e-6)
    assert rows[0, 3] == pytest.approx(ego.speed / 30.0, abs=1e-6)
    present = rows[1:, 0] == 1.0
    assert present.any()
    # relative rows are nearest first and zero when absent
    d = np.hypot(rows[1:, 1][present] * 100, rows[1:, 2][present] * 15)
    assert np.all(np.diff(d) >= -1e-4)
    assert np.all(rows[1:][~present] == 0.0)
    assert obs.dtype == np.float32 and np.all(np.abs(obs) <= 1.0)


def test_same_seed_same_episode_and_different_seeds_differ():
    def rollout(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        pol = random_policy(123)
        out = [obs]
        rewards, costs = [], []
        done = False
        while not done:
            obs, r, te, tr, info = env.step(pol(env.unwrapped))
            out.append(obs)
            rewards.append(r)
            costs.append(info["cost"])
            done = te or tr
        return np.array(out), np.array(rewards), np.array(costs)

    a, b, c = rollout(5), rollout(5), rollout(6)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert a[0].shape != c[0].shape or not np.array_equal(a[0], c[0])


def test_never_merging_hits_the_obstacle():
    env = make(density="low")
    res = run_episode(env, always(A.IDLE), seed=1)
    last = res["infos"][-1]
    assert res["terminated"] and res["crashed"]
    assert last["cost_terms"]["c_a"] == 1.0
    assert not res["success"] and not res["merged"]
    # nothing but the obstacle was there to hit: the ego stayed off the main lane until the crash,
    # no traffic vehicle crashed, and the crash came at the end of the acceleration lane
    assert not any(i["on_main_lane"] for i in res["infos"][:-1])
    assert not any(v.crashed for v in env.unwrapped.traffic())
    assert GEOMETRY.merge_end - 10 <= env.unwrapped.vehicle.position[0] <= GEOMETRY.merge_end + 10


def test_waiting_for_a_gap_reaches_the_goal_with_rewards_paid_once():
    env = make(density="low")
    res = run_episode(env, GapMergePolicy(), seed=0)
    assert res["success"] and res["terminated"] and not res["crashed"]
    r_s = [i["rewards"]["r_s"] for i in res["infos"]]
    r_g = [i["rewards"]["r_g"] for i in res["infos"]]
    assert sorted(r_s)[-1] == 5.0 and sum(x > 0 for x in r_s) == 1
    assert r_g[-1] == 10.0 and sum(x > 0 for x in r_g) == 1
    assert env.unwrapped.vehicle.position[0] >= GEOMETRY.goal_x


def test_right_on_the_ramp_costs_unexpected_decision():
    env = make()
    env.reset(seed=0)
    _, _, _, _, info = env.step(A.RIGHT)
    assert info["cost_terms"]["c_u"] == 0.5
    env.reset(seed=0)
    _, _, _, _, info = env.step(A.IDLE)
    assert info["cost_terms"]["c_u"] == 0.0


def test_occupied_target_lane_costs_hard_to_merge():
    env = make(density="low")
    env.reset(seed=0)
    u = env.unwrapped
    # drive to the merge zone, then put a main-lane vehicle right beside the ego at its speed
    while not u.in_merge_zone():
        env.step(A.IDLE)
    x = u.vehicle.position[0]
    for i, v in enumerate(u.traffic()):  # clear the scene ...
        v.position = np.array([x - 200.0 - 30.0 * i, 0.0])
    assert u.decision_cost_terms(A.IDLE)["c_r_occupied"] == 0.0
    other = u.traffic()[0]  # ... then occupy the target lane beside the ego
    other.position = np.array([u.vehicle.position[0] + 2.0, 0.0])
    other.speed = u.vehicle.speed + 0.5
    other.heading = 0.0
    terms = u.decision_cost_terms(A.IDLE)
    assert terms["c_r_occupied"] == 0.1
    other.speed = u.vehicle.speed + 3.0  # beside, but clearly faster: not occupying
    assert u.decision_cost_terms(A.IDLE)["c_r_occupied"] == 0.0


@pytest.mark.parametrize("density", ["low", "medium", "high"])
def test_random_episodes_run_and_costs_are_nonnegative(density):
    env = make(density=density)
    pol = random_policy(7)
    n_eps = 200
    for seed in range(n_eps):
        res = run_episode(env, pol, seed=seed)
        assert all(i["cost"] >= 0 for i in res["infos"])
        assert all(min(i["cost_terms"].values()) >= 0 for i in res["infos"])


def test_spacing_matches_ds_plus_v_over_rho():
    env = make(density=0.6)
    errors = []
    for seed in range(20):
        env.reset(seed=seed)
        u = env.unwrapped
        traffic = sorted(u.traffic(), key=lambda v: -v.position[0])
        for front, rear in zip(traffic[:-1], traffic[1:]):
            expected = 12.0 + rear.speed / 0.6
            errors.append(front.position[0] - rear.position[0] - expected)
    assert np.max(np.abs(errors)) < 1e-9


def test_density_presets_draw_from_their_ranges():
    rng = np.random.default_rng(0)
    low = [sample_density("low", rng) for _ in range(2000)]
    high = [sample_density("high", rng) for _ in range(2000)]
    med = [sample_density("medium", rng) for _ in range(2000)]
    assert 0.5 <= min(low) and max(low) < 0.7
    assert 0.8 < min(high) and max(high) <= 1.0
    assert 0.5 <= min(med) and max(med) <= 1.0 and min(med) < 0.55 and max(med) > 0.95


@pytest.mark.parametrize("config, words", [
    ({"densty": "low"}, ["densty", "allowed"]),
    ({"density": 1.3}, ["density", "1.3", "[0.5, 1]"]),
    ({"density": float("nan")}, ["density", "nan"]),
    ({"density": "rush-hour"}, ["rush-hour", "low", "medium", "high"]),
    ({"controller": "pid"}, ["controller", "pid", "mpc"]),
    ({"cost": {"c_a": 2}}, ["c_a", "cost"]),
])
def test_bad_config_raises_naming_the_problem(config, words):
    with pytest.raises(ValueError) as err:
        OnRampMergeEnv(config=config)
    for w in words:
        assert w in str(err.value)


def test_truncated_at_30_seconds():
    env = make(density="low")

    def crawl(u):  # stay behind, slowly, never merge: crawl along the ramp
        return A.SLOWER if u.vehicle.speed > 1.0 else A.IDLE

    res = run_episode(env, crawl, seed=0)
    assert res["truncated"] and not res["terminated"]
    assert res["time"] == pytest.approx(30.0) and res["steps"] == 60


def test_mpc_switches_take_booleans_only():
    import gymnasium as gym

    gym.make("mergelab/OnRampMerge-v0", config={"mpc": {"reuse_solutions": False, "polish": True}}).close()
    for key in ("reuse_solutions", "polish"):
        with pytest.raises(ValueError, match=f"mpc.{key}=3; expected True or False"):
            gym.make("mergelab/OnRampMerge-v0", config={"mpc": {key: 3}})


def test_waiting_reward_is_off_by_default_and_charged_only_before_the_merge():
    paper = run_episode(make(density="low"), GapMergePolicy(), seed=0)
    timed = run_episode(make(density="low", reward={"waiting": -0.25}), GapMergePolicy(), seed=0)
    assert all(i["rewards"]["r_t"] == 0.0 for i in paper["infos"])
    # the reward changes nothing that happens: the same decisions, the same scene
    assert [i["time"] for i in timed["infos"]] == [i["time"] for i in paper["infos"]]
    assert [i["merged"] for i in timed["infos"]] == [i["merged"] for i in paper["infos"]]
    merged = [i["merged"] for i in timed["infos"]]
    first = merged.index(True)
    r_t = [i["rewards"]["r_t"] for i in timed["infos"]]
    assert first > 0 and r_t[:first] == [-0.25] * first and not any(r_t[first:])
    assert np.isclose(timed["return"] - paper["return"], -0.25 * first)


def test_gap_jitter_zero_is_the_papers_scene_and_a_jitter_varies_the_gaps_within_it():
    paper, even, spread = make(density=0.6).unwrapped, make(density=0.6, gap_jitter=0.0).unwrapped, \
        make(density=0.6, gap_jitter=0.5).unwrapped
    ratios = []
    for seed in range(10):
        for env in (paper, even, spread):
            env.reset(seed=seed)
        assert [v.position[0] for v in even.traffic()] == [v.position[0] for v in paper.traffic()]
        traffic = sorted(spread.traffic(), key=lambda v: -v.position[0])
        for front, rear in zip(traffic[:-1], traffic[1:]):
            ratios.append((front.position[0] - rear.position[0] - 12.0) / (rear.speed / 0.6))
    assert 0.5 <= min(ratios) < 0.7 and 1.3 < max(ratios) <= 1.5  # U[1 - s, 1 + s] of v_rear / rho
    with pytest.raises(ValueError, match="gap_jitter"):
        OnRampMergeEnv(config={"gap_jitter": 1.0})
