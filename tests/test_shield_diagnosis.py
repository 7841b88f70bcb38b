"""Why the paper's situation 1 stays silent: a LEFT into a vehicle beside the ego, condition by condition."""

import gymnasium as gym
import numpy as np
import pytest

import mergelab  # noqa: F401  (registers the env)
from mergelab.core import actions as A
from mergelab.sim.situation1 import diagnose_situation_1, situation_1_conditions
from mergelab.sim.horizon_shield import HorizonShield
from mergelab.sim.shield import ActionShield, ShieldParams
from mergelab.ui.widgets.shield_panel import stage

# The ego on the acceleration lane at 702 m, 20 m/s; a main-lane car right beside it at the same speed.
BESIDE = dict(ego_x=702.0, ego_lane="merge", ego_speed=20.0, others=[(702.0, 20.0), (640.0, 20.0)])


@pytest.fixture(scope="module")
def env():
    return gym.make("mergelab/OnRampMerge-v0", config={"density": "medium"})


def test_rule_1_misses_a_left_into_the_vehicle_beside_because_of_the_lateral_test(env):
    c = diagnose_situation_1(stage(env, **BESIDE))
    assert not c.fired
    assert ActionShield("mpc").check(stage(env, **BESIDE), A.LEFT) == (A.LEFT, None)
    # (a) the stretch holds: 0.5 s ahead the ego is at 712 m, inside [702, 722] which the car sweeps
    assert c.in_stretch[0] and c.ego_x == pytest.approx(712.0, abs=0.5)
    # (b) the lateral test fails, by little: the MPC has moved the ego from y = 5 to y ~ 2.1 in 0.5 s
    assert not c.within_d_y[0]
    assert c.ego_y == pytest.approx(2.1, abs=0.1) and c.ego_y > c.d_y
    assert c.ego_lateral_speed < -5.0  # still closing at more than 5 m/s
    # one step later the path is within d_y, and the footprints (5 m x 2 m, the ego turned) already touch at sigma
    assert c.first_within_d_y[0] == c.sigma + 1
    assert 1 <= c.first_overlap[0] <= c.sigma
    assert c.path_y[-1] < 0.5  # after 1 s the ego is on the main lane, where the car is
    assert "(b)" in c.explain(0) and "fails" in c.explain(0)


@pytest.mark.parametrize("params", [ShieldParams(sigma=8), ShieldParams(d_y=3.0)])
def test_a_later_sigma_or_a_wider_d_y_brings_rule_1_to_life(env, params):
    c = diagnose_situation_1(stage(env, **BESIDE), params)
    assert c.fired and c.fires[0] and not c.fires[1]  # the car far behind stays clear
    assert ActionShield("mpc", params).check(stage(env, **BESIDE), A.LEFT) == (A.SLOWER, 1)


def test_the_horizon_shield_replaces_that_left(env):
    d = HorizonShield().decide(stage(env, **BESIDE), A.LEFT)
    assert d.executed != A.LEFT and d.situation == "merge" and d.culprit == 0
    assert not d.unavoidable and d.assessments[d.executed].safe


def test_situation_1_conditions_on_a_constructed_path():
    # The ego moves 1 m/step along x and 0.5 m/step toward y = 0 from y = 5; one car at x0 = 0, y = 0, 10 m/s.
    k = np.arange(1, 11)
    path = np.stack([k * 1.0, 5.0 - 0.5 * k, np.full(10, 10.0), np.full(10, -0.05)], axis=1)
    cars = {"x0": np.array([0.0]), "y0": np.array([0.0]), "vx": np.array([10.0])}
    c = situation_1_conditions(path, cars)
    assert c.ego_x == 5.0 and c.ego_y == 2.5 and c.in_stretch[0] and not c.within_d_y[0]
    assert c.first_within_d_y[0] == 6  # y_6 = 2.0
    assert situation_1_conditions(path, cars, ShieldParams(d_y=2.5)).fired
    with pytest.raises(ValueError, match="predicted_left has shape"):
        situation_1_conditions(path[:3], cars)
