"""Tests of the OSQP MPC (mergelab.sim.mpc): bounds, QP optimality, closed loop, fallback, predict/execute."""

import math

import numpy as np
import pytest
from highway_env.road.lane import SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork
from scipy.optimize import lsq_linear

from mergelab.core import actions as A
from mergelab.core import dynamics as D
from mergelab.sim.mpc import MPC, MPCConfig, lane_centre, reference_states
from mergelab.sim.vehicles import EgoVehicle

DT = 0.1


def two_lane_road():
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [5000.0, 0.0], width=5.0))
    net.add_lane("a", "b", StraightLane([0.0, 5.0], [5000.0, 5.0], width=5.0))
    return Road(net, np_random=np.random.RandomState(0))


def make_ego(road, x=100.0, y=0.0, speed=20.0, heading=0.0, lane=0, mpc=None):
    ego = EgoVehicle(road, [x, y], heading, speed, target_lane_index=("a", "b", lane),
                     controller=mpc if mpc is not None else MPC())
    road.vehicles = [ego]
    return ego


def drive(ego, seconds):
    log = []
    for _ in range(int(round(seconds / DT))):
        ego.act()
        ego.step(DT)
        log.append([*ego.position, ego.speed, ego.heading, ego.action["acceleration"], ego.action["steering"]])
    return np.array(log)


# --------------------------------------------------------------------------- reference
def test_lane_centre_matches_highway_env_lanes():
    lanes = [StraightLane([3.0, 1.0], [103.0, 21.0]),
             SineLane([0.0, 8.25], [50.0, 8.25], 3.25, np.pi / 50, np.pi / 2)]
    s = np.linspace(0, 49, 12)
    for lane in lanes:
        pos, heading = lane_centre(lane, s)
        np.testing.assert_allclose(pos, [lane.position(si, 0.0) for si in s], atol=1e-12)
        np.testing.assert_allclose(heading, [lane.heading_at(si) for si in s], atol=1e-12)


def test_reference_advances_at_the_reference_speed():
    lane = StraightLane([0.0, 5.0], [500.0, 5.0])
    ref = reference_states(lane, np.array([10.0, 6.0]), 20.0, 10, DT)
    np.testing.assert_allclose(ref[:, 0], 10.0 + 2.0 * np.arange(1, 11))
    np.testing.assert_allclose(ref[:, 1:], np.tile([5.0, 20.0, 0.0], (10, 1)))


# --------------------------------------------------------------------------- the QP
def random_problem(rng, horizon=10):
    heading = rng.uniform(-0.3, 0.3)
    lane = StraightLane([0.0, 0.0], [1000 * math.cos(heading), 1000 * math.sin(heading)])
    if rng.uniform() < 0.5:
        lane = SineLane([0.0, 0.0], [60.0, 0.0], rng.uniform(1, 4), np.pi / 60, rng.uniform(0, np.pi))
    s0 = rng.uniform(0, 30)
    pos = lane.position(s0, rng.uniform(-5, 5))
    x0 = np.array([pos[0], pos[1], rng.uniform(5, 30), lane.heading_at(s0) + rng.uniform(-0.3, 0.3)])
    v_r = float(np.clip(x0[2] + rng.choice([-5.0, 0.0, 5.0]), 0, 30))
    return x0, reference_states(lane, pos, v_r, horizon, DT)


def independent_solution(mpc, x0, ref):
    """The same QP built independently: states as affine functions of the controls (from
    dynamics.linearise about the nominal [x0, X_r(1..N-1)]), cost on the states, by lsq_linear."""
    cfg, N = mpc.config, mpc.config.horizon
    nominal = np.vstack([x0, ref[:-1]])
    Ak, Bk, ck = D.linearise(nominal, np.zeros((N, 2)), cfg.dt)
    # X_{k+1} = F_k x0 + sum_j G_kj U_j + h_k
    G = np.zeros((N, 4, N, 2))
    h = np.zeros((N, 4))
    x = x0.copy()
    for k in range(N):
        x = Ak[k] @ x + ck[k]
        h[k] = x
        for j in range(k):
            G[k, :, j] = Ak[k] @ G[k - 1, :, j]
        G[k, :, k] = Bk[k]
    q = np.sqrt(np.diag(cfg.Q))
    p = np.sqrt(np.diag(cfg.P))
    M = np.vstack([(q[None, :, None, None] * G).reshape(4 * N, 2 * N), np.kron(np.eye(N), np.diag(p))])
    b = np.concatenate([(q * (ref - h)).ravel(), np.zeros(2 * N)])
    box = np.tile(cfg.u_max, N)
    res = lsq_linear(M, b, bounds=(-box, box), method="trf", tol=1e-12, lsmr_tol="auto", max_iter=5000)
    return res.x.reshape(N, 2), float(np.sum((M @ res.x - b) ** 2))


def test_osqp_agrees_with_an_independent_dense_solution():
    rng = np.random.default_rng(0)
    mpc = MPC()
    worst = 0.0
    for _ in range(40):
        x0, ref = random_problem(rng)
        sol = mpc.solve(x0, ref)
        assert sol.solved, sol.status
        _, obj = independent_solution(mpc, x0, ref)
        worst = max(worst, abs(sol.objective - obj) / max(1.0, abs(obj)))
        # the objective OSQP reports is the objective of its controls
        assert mpc.objective(x0, ref, sol.controls) == pytest.approx(sol.objective, rel=1e-3, abs=1e-3)
        dense = mpc.solve_dense(x0, ref)
        assert dense.objective == pytest.approx(obj, rel=1e-6, abs=1e-6)
    assert worst <= 1e-3, worst


def test_solve_controls_respect_bounds_and_osqp_is_set_up_once():
    rng = np.random.default_rng(1)
    mpc = MPC()
    solver = mpc._solver
    solver.setup = lambda *a, **k: pytest.fail("OSQP set up again")  # noqa: ARG005
    for _ in range(50):
        x0, ref = random_problem(rng)
        sol = mpc.solve(x0, ref)
        assert sol.solved
        tol = 10 * mpc.config.eps_abs
        assert np.all(np.abs(sol.controls) <= mpc.config.u_max + tol)
    assert mpc._solver is solver and mpc.solve_count == 50


def test_execute_respects_bounds_over_1000_random_states_and_actions():
    rng = np.random.default_rng(2)
    road = two_lane_road()
    mpc = MPC()
    ego = make_ego(road, mpc=mpc)
    cfg = mpc.config
    for _ in range(1000):
        lane = int(rng.integers(2))
        ego.position = np.array([rng.uniform(50, 4000), 5.0 * lane + rng.uniform(-3, 3)])
        ego.speed = rng.uniform(0, 30)
        ego.heading = rng.uniform(-0.5, 0.5)
        ego.target_lane_index = ("a", "b", lane)
        ego.decide(int(rng.integers(A.N_ACTIONS)))
        a, delta = mpc.execute(ego)
        assert abs(a) <= cfg.a_max and abs(delta) <= cfg.delta_max
        predicted = mpc.predict(ego, int(rng.integers(A.N_ACTIONS)))
        assert predicted.shape == (cfg.horizon, 4) and np.all(np.isfinite(predicted))
    assert mpc.fallback_count == 0


# --------------------------------------------------------------------------- closed loop
def test_settles_on_the_lane_centre_from_one_metre_offset():
    ego = make_ego(two_lane_road(), y=1.0, lane=0)
    log = drive(ego, 4.0)
    assert np.all(np.abs(log[30:, 1]) < 0.05)  # settled after 3 s
    assert np.min(log[:, 1]) > -0.2  # at most a small overshoot
    assert np.all(np.abs(log[:, 5]) <= np.pi / 8)


def test_tracks_a_speed_step_within_the_acceleration_bound():
    ego = make_ego(two_lane_road(), speed=20.0)
    ego.decide(A.FASTER)
    assert ego.target_speed == 25.0
    log = drive(ego, 6.0)
    assert np.all(np.abs(log[:, 4]) <= 0.5 * 9.81)
    assert abs(log[-1, 2] - 25.0) < 0.5
    assert np.max(log[:, 2]) < 25.5  # no overshoot
    ego.decide(A.SLOWER)
    log = drive(ego, 8.0)
    assert np.all(np.abs(log[:, 4]) <= 0.5 * 9.81)
    assert abs(log[-1, 2] - ego.target_speed) < 0.5


def test_left_reaches_the_other_lane_centre_within_three_seconds():
    ego = make_ego(two_lane_road(), y=5.0, lane=1, speed=22.0)
    ego.decide(A.LEFT)
    assert ego.target_lane_index == ("a", "b", 0)
    log = drive(ego, 3.0)
    assert np.abs(log[-1, 1]) < 0.2
    assert np.all(np.abs(log[:, 5]) <= np.pi / 8) and np.all(np.abs(log[:, 4]) <= 0.5 * 9.81)


def test_left_from_the_acceleration_lane_in_the_environment():
    gym = pytest.importorskip("gymnasium")
    import mergelab.sim.registration  # noqa: F401

    env = gym.make("mergelab/OnRampMerge-v0", config={"controller": "mpc", "density": 0.5})
    env.reset(seed=3)
    ego = env.unwrapped.vehicle
    assert isinstance(ego.controller, MPC)
    for _ in range(20):
        if ego.lane_index == ("b", "c", 1):
            break
        env.step(A.IDLE)
    assert ego.lane_index == ("b", "c", 1)
    ys = []
    for _ in range(6):  # 3 s of decisions
        env.step(A.LEFT if not ys else A.IDLE)
        ys.append(ego.position[1])
        if info_crashed(env):
            break
    assert min(abs(y) for y in ys) < 0.25, ys
    env.close()


def info_crashed(env):
    return bool(env.unwrapped.vehicle.crashed)


# --------------------------------------------------------------------------- predict / execute
def test_predict_does_not_change_the_vehicle_and_agrees_with_execute():
    road = two_lane_road()
    mpc = MPC()
    ego = make_ego(road, y=5.0, lane=1, speed=21.0, mpc=mpc)
    before = (ego.position.copy(), ego.speed, ego.heading, ego.target_lane_index, ego.target_speed)
    for action in range(A.N_ACTIONS):
        predicted = mpc.predict(ego, action)
        after = (ego.position.copy(), ego.speed, ego.heading, ego.target_lane_index, ego.target_speed)
        np.testing.assert_array_equal(before[0], after[0])
        assert before[1:] == after[1:]
        # executing the same decision solves the same QP: the same predicted states
        probe = make_ego(road, y=5.0, lane=1, speed=21.0, mpc=mpc)
        probe.decide(action)
        mpc.execute(probe)
        np.testing.assert_allclose(mpc.last_solution.states, predicted, atol=1e-2)
        road.vehicles = [ego]
    left = mpc.predict(ego, A.LEFT)
    right = mpc.predict(ego, "RIGHT")  # no lane to the right: stays
    assert left[-1, 1] < 3.0 and abs(right[-1, 1] - 5.0) < 0.1
    faster = mpc.predict(ego, A.FASTER)
    assert faster[-1, 2] > 21.0 + 1.0
    with pytest.raises(ValueError, match="action"):
        mpc.predict(ego, 7)


# --------------------------------------------------------------------------- fallback
def test_failed_solve_returns_the_fallback_and_counts_it():
    mpc = MPC(MPCConfig(max_iter=1))
    ego = make_ego(two_lane_road(), y=1.0, speed=20.0, heading=0.05, mpc=mpc)
    a, delta = mpc.execute(ego)
    assert mpc.fallback_count == 1 and mpc.last_status != "solved"
    assert a == pytest.approx(-mpc.config.fallback_brake)
    assert -mpc.config.delta_max <= delta < 0  # steers back toward the lane centre (y = 0)
    predicted = mpc.predict(ego, A.IDLE)
    assert mpc.fallback_count == 2
    assert np.all(np.diff(predicted[:, 2]) < 0)  # braking
    assert abs(predicted[-1, 1]) < 1.0


def test_solver_errors_and_bad_states_never_reach_the_environment():
    mpc = MPC()
    ego = make_ego(two_lane_road(), mpc=mpc)

    class Broken:  # stands in for OSQP's workspace: every call raises
        def __getattr__(self, name):
            raise RuntimeError("solver exploded")

    mpc._osqp = Broken()
    a, delta = mpc.execute(ego)
    assert mpc.fallback_count == 1 and "solver exploded" in mpc.last_status
    assert abs(a) <= mpc.config.a_max and abs(delta) <= mpc.config.delta_max
    ego2 = make_ego(two_lane_road(), mpc=MPC())
    ego2.speed = float("nan")
    ego2.controller.execute(ego2)
    assert ego2.controller.fallback_count == 1
    ego2.act()  # the vehicle's own act: no exception either
    assert ego2.controller.fallback_count == 2


def test_fallback_stops_at_zero_speed():
    mpc = MPC()
    a, _ = mpc.fallback_control(np.array([0.0, 0.0, 0.2, 0.0]), 0.0, 0.0)
    assert a == pytest.approx(-2.0)  # v / dt: brakes to 0, not backwards


# --------------------------------------------------------------------------- config
@pytest.mark.parametrize("kwargs, name", [({"horizon": 0}, "horizon"), ({"dt": -0.1}, "dt"),
                                          ({"q_y": -1.0}, "q_y"), ({"p_delta": 0.0}, "p_delta"),
                                          ({"fallback_brake": 99.0}, "fallback_brake"),
                                          ({"delta_max": 2.0}, "delta_max")])
def test_config_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MPCConfig(**kwargs)


def test_solve_rejects_bad_shapes():
    mpc = MPC()
    with pytest.raises(ValueError, match="x0"):
        mpc.solve(np.zeros(3), np.zeros((10, 4)))
    with pytest.raises(ValueError, match="ref_states"):
        mpc.solve(np.zeros(4), np.zeros((9, 4)))


def test_other_horizons_work():
    mpc = MPC(MPCConfig(horizon=4))
    ego = make_ego(two_lane_road(), y=1.0, mpc=mpc)
    assert mpc.predict(ego, A.IDLE).shape == (4, 4)
    drive(ego, 1.0)
    assert mpc.fallback_count == 0


def test_a_new_vehicle_replays_the_same_episode():
    # The warm start is state; the MPC resets it when it sees a new vehicle (a new episode),
    # so the same episode twice gives the same controls (gymnasium's determinism check).
    mpc = MPC()
    logs = []
    for _ in range(2):
        ego = make_ego(two_lane_road(), y=5.0, lane=1, mpc=mpc)
        ego.decide(A.LEFT)
        logs.append(drive(ego, 1.5))
    np.testing.assert_allclose(logs[0], logs[1], rtol=0, atol=1e-9)
    no_reset = MPC()
    no_reset.reset = lambda: None  # keeps the warm start of the previous episode
    logs2 = []
    for _ in range(2):
        ego = make_ego(two_lane_road(), y=5.0, lane=1, mpc=no_reset)
        ego.decide(A.LEFT)
        logs2.append(drive(ego, 1.5))
    assert np.max(np.abs(logs2[0] - logs2[1])) > 1e-9  # the warm start does matter


def test_an_env_with_its_mpc_can_be_deep_copied_to_branch_an_episode():
    import copy

    import gymnasium as gym

    import mergelab  # noqa: F401

    env = gym.make("mergelab/OnRampMerge-v0")
    env.reset(seed=0)
    for _ in range(3):
        env.step(3)
    branch = copy.deepcopy(env.unwrapped)
    assert branch.vehicle.controller is not env.unwrapped.vehicle.controller
    assert branch.predictor is branch.vehicle.controller  # one MPC serves predict and execute
    for _ in range(6):
        a, b = env.step(1)[0], branch.step(1)[0]
        np.testing.assert_allclose(a, b, atol=1e-6)
