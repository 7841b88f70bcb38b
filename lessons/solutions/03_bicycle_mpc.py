"""Solutions to the exercises of lesson 03 (the bicycle model and MPC).

Run: .venv/bin/python lessons/solutions/03_bicycle_mpc.py  (it checks itself).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork

from mergelab.core import actions as A
from mergelab.core import dynamics as D
from mergelab.sim.mpc import MPC, MPCConfig
from mergelab.sim.vehicles import EgoVehicle


# Exercise 1: the input Jacobian. beta' = l_r L / (L^2 cos^2 delta + l_r^2 sin^2 delta), L = l_f + l_r.
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / l_r]])


# Exercise 2: a ten times heavier steering weight delays the correction (1.0 s -> 1.5 s to come within
# 0.25 m of the new centre) and, because the correction comes late, overshoots more (0.15 m -> 0.51 m).
takes_longer = True
overshoots_more = True


# Exercise 3: overshoot of LEFT by horizon N: 2.15, 1.37, 0.81, 0.47, 0.29, 0.21 (N = 7), 0.17, 0.15, 0.15 m.
smallest_horizon = 7


def two_lane_road():
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [5000.0, 0.0], width=5.0))
    net.add_lane("a", "b", StraightLane([0.0, 5.0], [5000.0, 5.0], width=5.0))
    return Road(net, np_random=np.random.RandomState(0))


def lane_change(config, seconds=5.0, speed=22.0):
    road = two_lane_road()
    ego = EgoVehicle(road, [100.0, 5.0], 0.0, speed, target_lane_index=("a", "b", 1), controller=MPC(config))
    road.vehicles = [ego]
    ego.decide(A.LEFT)
    ys = []
    for _ in range(int(seconds / 0.1)):
        ego.act()
        ego.step(0.1)
        ys.append(ego.position[1])
    ys = np.array(ys)
    return 0.1 * (1 + np.flatnonzero(np.abs(ys) < 0.25)[0]), max(0.0, -ys.min())


if __name__ == "__main__":
    rng = np.random.default_rng(0)
    for _ in range(20):
        X = np.array([0.0, 0.0, rng.uniform(0, 30), rng.uniform(-np.pi, np.pi)])
        U = np.array([rng.uniform(-4, 4), rng.uniform(-np.pi / 8, np.pi / 8)])
        assert np.allclose(my_B(X, U), D.jacobians(X, U)[1], atol=1e-12)
    default, heavy = lane_change(MPCConfig()), lane_change(MPCConfig(p_delta=1000.0))
    assert takes_longer == (heavy[0] > default[0]) and overshoots_more == (heavy[1] > default[1])
    assert smallest_horizon == next(N for N in range(2, 11) if lane_change(MPCConfig(horizon=N))[1] < 0.25)
    print("lesson 03 solutions: all correct")
