"""Tests for mergelab.agents.lattice: polynomials, constructed gaps, whole episodes, bounds, timing."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import mergelab.sim.registration  # noqa: F401  (registers mergelab/OnRampMerge-v0)
from mergelab.core import actions as A
from mergelab.agents.lattice import (LatticeConfig, LatticePlanner, Plan, quartic_longitudinal,
                                     quintic_lateral, ramp_centre)
from mergelab.agents.policies import run_episode
from mergelab.sim.traffic import MainLaneIDMVehicle


# --- polynomials --------------------------------------------------------------------

def test_quartic_meets_its_end_conditions_and_holds_speed():
    t = np.round(np.arange(0, 6.01, 0.01), 10)
    s, v, a, j = quartic_longitudinal(100.0, 20.0, 1.0, np.array([2.0, 4.0]), np.array([25.0, 10.0]), t)
    assert s[:, 0] == pytest.approx([100.0, 100.0])
    assert v[:, 0] == pytest.approx([20.0, 20.0]) and a[:, 0] == pytest.approx([1.0, 1.0])
    for row, T, vT in ((0, 2.0, 25.0), (1, 4.0, 10.0)):
        k = int(round(T / 0.01))
        assert v[row, k] == pytest.approx(vT, abs=1e-9) and a[row, k] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(v[row, k:], vT) and np.allclose(a[row, k:], 0.0)
        assert np.allclose(np.diff(s[row, k:]), vT * 0.01)
    # derivatives agree with finite differences
    assert np.allclose(np.gradient(s[0], t)[5:-5], v[0, 5:-5], atol=1e-3)


def test_quartic_with_hold_keeps_the_speed_first():
    t = np.round(np.arange(0, 6.01, 0.1), 10)
    s, v, a, _ = quartic_longitudinal(0.0, 20.0, 2.0, np.array([2.0]), np.array([10.0]), t, hold=0.5)
    assert np.allclose(v[0, t <= 0.5], 20.0) and np.allclose(a[0, t < 0.5], 0.0)
    assert np.allclose(s[0, t <= 0.5], 20.0 * t[t <= 0.5])
    assert v[0, t == 2.5][0] == pytest.approx(10.0) and np.allclose(v[0, t >= 2.5], 10.0)
    assert np.all(np.diff(v[0]) <= 1e-12)  # monotone braking from 20 to 10


def test_quintic_meets_its_end_conditions():
    tau = np.round(np.arange(-1.0, 5.01, 0.01), 10)[None, :].repeat(2, 0)
    d, d1, d2, _ = quintic_lateral(np.array([5.0, 2.0]), np.array([0.0, -3.0]), np.array([0.0, 1.0]), 0.0,
                                   np.array([2.5, 1.0]), tau)
    start = int(round(1.0 / 0.01))
    assert d[:, start] == pytest.approx([5.0, 2.0]) and d1[:, start] == pytest.approx([0.0, -3.0])
    assert d[0, :start] == pytest.approx(np.full(start, 5.0))  # held before the start
    for row, T in ((0, 2.5), (1, 1.0)):
        k = start + int(round(T / 0.01))
        assert d[row, k] == pytest.approx(0.0, abs=1e-9) and d1[row, k] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(d[row, k:], 0.0)
    # the 5 m lane change of 2.5 s peaks at 5.77 * 5 / T^2 of lateral acceleration
    assert np.abs(d2[0]).max() == pytest.approx(5.7735 * 5 / 2.5**2, rel=1e-2)


def test_ramp_centre_follows_the_road(env):
    g = env.unwrapped.geometry
    lane = env.unwrapped.road.network.get_lane(("k", "b", 0))
    xs = np.linspace(g.ramp_start + g.ramp_straight, g.merge_start, 7)
    ys = [lane.position(x - xs[0], 0.0)[1] for x in xs]
    assert ramp_centre(xs, g) == pytest.approx(ys, abs=1e-6)
    assert ramp_centre(np.array([g.ramp_start, g.merge_end]), g) == pytest.approx(
        [g.lane_width + 2 * g.ramp_amplitude, g.lane_width])


def test_bad_config_raises():
    with pytest.raises(ValueError, match="end_times"):
        LatticeConfig(end_times=(1.0, 9.0))
    with pytest.raises(ValueError, match="end_speeds"):
        LatticeConfig(end_speeds=(-2.0, 10.0))
    with pytest.raises(ValueError, match="a_max"):
        LatticeConfig(a_max=0.0)
    with pytest.raises(ValueError, match="config"):
        LatticePlanner({"horizon": 5})


# --- constructed scenes -------------------------------------------------------------

@pytest.fixture
def env():
    e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
    yield e
    e.close()


def _scene_in_merge_zone(env, gap: float, seed: int = 3):
    """The ego on the acceleration lane, two main-lane vehicles beside it with a bumper ``gap`` centred on it."""
    base = env.unwrapped
    env.reset(seed=seed)
    base.road.vehicles = [base.vehicle]
    while not base.in_merge_zone():
        env.step(A.IDLE)
    ego = base.vehicle
    x, v = float(ego.position[0]), float(ego.speed)
    half = gap / 2 + ego.LENGTH / 2
    main = base.road.network.get_lane(("b", "c", 0))
    for dx in (half, -half):
        other = MainLaneIDMVehicle(base.road, main.position(x + dx - main.start[0], 0.0), heading=0.0, speed=v)
        other.target_speed = v
        base.road.vehicles.append(other)
    return base


def test_merges_through_a_40m_gap_without_collision(env):
    base = _scene_in_merge_zone(env, gap=40.0)
    planner = LatticePlanner()
    plan = planner.plan(base)
    assert isinstance(plan, Plan)
    assert plan.reason == "merge now" and plan.action == A.LEFT
    assert plan.merges and plan.merge_time == 0.0 and plan.n_feasible > 0
    for _ in range(8):
        _, _, terminated, truncated, info = env.step(planner(base))
        assert not info["crashed"]
        if terminated or truncated:
            break
    assert base.is_merged() and info["merged"] and not info["crashed"]
    pos, _ = base.traffic_arrays()
    x = base.vehicle.position[0]
    assert pos[:, 0].min() < x < pos[:, 0].max()  # it went into the gap, between the two


def test_refuses_an_8m_gap(env):
    base = _scene_in_merge_zone(env, gap=8.0)
    planner = LatticePlanner()
    plan = planner.plan(base)
    assert plan.action != A.LEFT
    assert not (plan.merges and plan.merge_time == 0.0)
    pos, vel = base.traffic_arrays()
    if plan.merges:  # a later merge must not be into the small gap
        k = int(round(plan.merge_time / planner.config.dt))
        x_then = pos[:, 0] + vel[:, 0] * plan.t[k]
        assert not (x_then.min() < plan.s[k] < x_then.max())
    # and the same scene with the gap opened is merged into at once: the gap decides
    base = _scene_in_merge_zone(env, gap=40.0)
    assert planner.plan(base).action == A.LEFT


def test_planner_reads_no_traffic_as_free_road(env):
    base = _scene_in_merge_zone(env, gap=40.0)
    base.road.vehicles = [base.vehicle]
    plan = LatticePlanner().plan(base)
    assert plan.reason == "merge now" and plan.rejected["collision"] == 0


# --- whole episodes -----------------------------------------------------------------

class _Recording(LatticePlanner):
    """Keeps every plan, to check the bounds of the chosen trajectories."""

    def __init__(self, config=None):
        super().__init__(config)
        self.plans = []

    def plan(self, env):
        p = super().plan(env)
        self.plans.append(p)
        return p


@pytest.mark.parametrize("seed", [0, 1])
def test_low_density_episode_reaches_the_goal(env, seed):
    planner = _Recording()
    result = run_episode(env, planner, seed=seed)
    assert result["success"] and result["goal_reached"] and not result["crashed"]
    assert A.LEFT in result["actions"]
    # every chosen trajectory keeps the longitudinal acceleration bound and never reverses
    a_max = planner.config.a_max
    chosen = [p for p in planner.plans if p.n_feasible]
    assert chosen
    for p in chosen:
        assert np.abs(p.a).max() <= a_max + 1e-9
        assert p.v.min() >= -0.1
        assert np.isfinite(p.cost) and p.n_feasible <= p.n_candidates
    # planning time is measured per decision
    assert len(planner.planning_times) == planner.decisions == result["steps"]
    stats = planner.timing()
    assert stats["n"] == result["steps"] and 0 < stats["median"] <= stats["p95"] <= stats["max"]
    assert all(p.planning_time_s > 0 for p in planner.plans)


def test_no_feasible_candidate_falls_back_to_slower(env):
    base = env.unwrapped
    env.reset(seed=0)
    base.road.vehicles = [base.vehicle]
    while not base.in_merge_zone():
        env.step(A.IDLE)
    # a main lane packed bumper to bumper beside and around the ego, at its speed
    ego = base.vehicle
    main = base.road.network.get_lane(("b", "c", 0))
    for dx in np.arange(-60.0, 61.0, 7.0):
        other = MainLaneIDMVehicle(base.road, main.position(ego.position[0] + dx - main.start[0], 0.0),
                                   heading=0.0, speed=float(ego.speed))
        base.road.vehicles.append(other)
    planner = LatticePlanner(LatticeConfig(end_speeds=(float(ego.speed),)))  # no speed to stop with
    plan = planner.plan(base)
    assert plan.reason == "no feasible candidate" and plan.action == A.SLOWER
    assert planner.fallbacks == 1 and plan.n_feasible == 0 and plan.cost == float("inf")
