"""The faster traffic simulation gives highway-env's results."""

import copy

import gymnasium as gym
import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle

import mergelab  # noqa: F401
from mergelab.core import actions as A
from mergelab.agents.policies import random_policy
from mergelab.sim.traffic import MainLaneIDMVehicle, MergeRoad


def scene(seed, **config):
    env = gym.make("mergelab/OnRampMerge-v0", config={"density": "high", **config})
    env.reset(seed=seed)
    pol = random_policy(seed)
    for _ in range(np.random.default_rng(seed).integers(0, 12)):
        _, _, te, tr, _ = env.step(pol(env.unwrapped))
        if te or tr:
            break
    return env.unwrapped


def test_fast_idm_command_equals_highway_env_idm():
    for seed in range(15):
        u = scene(seed)
        for v in u.traffic():
            assert isinstance(v, MainLaneIDMVehicle)
            if v.crashed:
                continue
            v.position = v.position + np.array([0.0, np.random.default_rng(seed).uniform(-0.5, 0.5)])
            v.heading = np.random.default_rng(seed + 1).uniform(-0.05, 0.05)
            u.road._acting = None
            v.act()
            fast = dict(v.action)
            IDMVehicle.act(v)  # highway-env's own IDM, on the same state
            slow = dict(v.action)
            assert np.isclose(fast["acceleration"], slow["acceleration"], rtol=1e-9, atol=1e-9)
            assert np.isclose(fast["steering"], slow["steering"], rtol=1e-9, atol=1e-9)


def test_neighbours_and_collisions_match_highway_env_road():
    for seed in range(10):
        u = scene(seed, controller="highway")  # the road is deep-copied below
        road = u.road
        for v in road.vehicles:
            if road.is_main(v.lane_index):
                ours = road.neighbour_vehicles(v)
                theirs = Road.neighbour_vehicles(road, v)  # plain search: same edge only
                # where the plain search finds a neighbour on the same edge, we find the same one
                for mine, plain in zip(ours, theirs):
                    if plain is not None:
                        assert mine is plain
        # one simulation step with our broad phase and with highway-env's loop: same crashes
        a, b = copy.deepcopy(road), copy.deepcopy(road)
        MergeRoad.step(a, 0.1)
        Road.step(b, 0.1)
        assert [v.crashed for v in a.vehicles] == [v.crashed for v in b.vehicles]
        for va, vb in zip(a.vehicles, b.vehicles):
            np.testing.assert_allclose(va.position, vb.position)


def test_main_lane_vehicles_see_across_edge_boundaries():
    u = scene(0)
    road = u.road
    traffic = sorted(u.traffic(), key=lambda v: v.position[0])
    rear, front = traffic[0], traffic[1]
    for i, v in enumerate(traffic[2:]):  # clear the stretch around the boundary
        v.position = np.array([1200.0 + 30 * i, 0.0])
    # put the pair on both sides of the merge-zone start (an edge boundary of the main line)
    start = u.geometry.merge_start
    rear.position = np.array([start - 6.0, 0.0])
    front.position = np.array([start + 6.0, 0.0])
    for v in (rear, front):
        v.on_state_update()
    assert rear.lane_index[:2] != front.lane_index[:2]
    ahead, _ = road.neighbour_vehicles(rear)
    assert ahead is front
    plain_ahead, _ = Road.neighbour_vehicles(road, rear)
    assert plain_ahead is not front  # highway-env's plain search misses it


def test_ego_does_not_turn_the_lane_end_into_a_lane_change():
    env = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
    env.reset(seed=4)
    u = env.unwrapped
    for _ in range(60):
        _, _, te, tr, info = env.step(A.IDLE)
        assert u.vehicle.target_lane_index != ("c", "d", 0) or info["merged"]
        if te or tr:
            break
    assert info["crashed"] and not info["merged"]
