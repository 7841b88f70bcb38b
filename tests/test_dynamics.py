"""Tests of the kinematic bicycle model, its Jacobians and discretisation (mergelab.core.dynamics)."""

import numpy as np
import pytest
from highway_env.road.lane import StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

from mergelab.core import dynamics as D


def random_states(rng, n):
    X = np.column_stack([rng.uniform(-100, 100, n), rng.uniform(-10, 10, n),
                         rng.uniform(0, 35, n), rng.uniform(-np.pi, np.pi, n)])
    U = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-np.pi / 8, np.pi / 8, n)])
    return X, U


def finite_difference(X, U, h=1e-6):
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        A[:, j] = (D.f(X + e, U) - D.f(X - e, U)) / (2 * h)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        B[:, j] = (D.f(X, U + e) - D.f(X, U - e)) / (2 * h)
    return A, B


def rel_err(J, ref):
    return np.max(np.abs(J - ref) / np.maximum(np.abs(ref), 1.0))


def test_f_matches_the_model_equations():
    X = np.array([1.0, 2.0, 20.0, 0.3])
    U = np.array([1.5, 0.2])
    beta = np.arctan(0.5 * np.tan(0.2))
    expected = [20 * np.cos(0.3 + beta), 20 * np.sin(0.3 + beta), 1.5, 20 * np.sin(beta) / 2.5]
    np.testing.assert_allclose(D.f(X, U), expected, rtol=1e-12)


def test_jacobians_agree_with_finite_differences():
    rng = np.random.default_rng(0)
    X, U = random_states(rng, 200)
    A, B = D.jacobians(X, U)  # vectorised over the 200 states
    worst = 0.0
    for k in range(len(X)):
        A_fd, B_fd = finite_difference(X[k], U[k])
        worst = max(worst, rel_err(A[k], A_fd), rel_err(B[k], B_fd))
    assert worst <= 1e-5, worst


def test_zero_steering_entries_equal_the_general_ones():
    rng = np.random.default_rng(1)
    X, _ = random_states(rng, 50)
    np.testing.assert_allclose(D.jacobian_entries(X), D.jacobian_entries(X, np.zeros((50, 2))), atol=1e-14)


def test_paper_B_has_typos_that_finite_differences_reveal():
    rng = np.random.default_rng(2)
    X, U = random_states(rng, 50)
    U[:, 1] = rng.uniform(0.1, np.pi / 8, 50)
    paper = D.paper_B(X, U)
    ours = D.jacobians(X, U)[1]
    # The printed second row has the wrong sign: d/d delta of v sin(phi + beta) is +v cos(phi + beta) beta'.
    assert np.all(np.sign(paper[:, 1, 1]) == -np.sign(ours[:, 1, 1]))
    assert np.max(np.abs(paper - ours)) > 0.1
    # Finite differences side with our derivation, not with the printed matrix.
    A_fd, B_fd = finite_difference(X[0], U[0])
    assert rel_err(ours[0], B_fd) <= 1e-5 < rel_err(paper[0], B_fd)


def test_linearised_model_is_exact_on_its_reference():
    rng = np.random.default_rng(3)
    X, U = random_states(rng, 10)
    Ak, Bk, ck = D.linearise(X, U, 0.1)
    one_step = (Ak @ X[:, :, None])[:, :, 0] + (Bk @ U[:, :, None])[:, :, 0] + ck
    np.testing.assert_allclose(one_step, D.step(X, U, 0.1), atol=1e-10)
    np.testing.assert_allclose(Ak, np.eye(4) + D.jacobians(X, U)[0] * 0.1)


def test_linearise_rejects_bad_shapes():
    with pytest.raises(ValueError, match="X_ref"):
        D.linearise(np.zeros((10, 3)), np.zeros((10, 2)), 0.1)
    with pytest.raises(ValueError, match="U_ref"):
        D.linearise(np.zeros((10, 4)), np.zeros((9, 2)), 0.1)


def highway_env_rollout(x0, controls, dt):
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0, 0], [1000, 0]))
    road = Road(net)
    vehicle = Vehicle(road, x0[:2].copy(), heading=x0[3], speed=x0[2])
    out = []
    for a, delta in controls:
        vehicle.act({"acceleration": a, "steering": delta})
        vehicle.step(dt)
        out.append([*vehicle.position, vehicle.speed, vehicle.heading])
    return np.array(out)


def test_discrete_model_matches_highway_env_integration():
    rng = np.random.default_rng(4)
    for _ in range(20):
        x0 = np.array([rng.uniform(0, 100), rng.uniform(-5, 5), rng.uniform(5, 30), rng.uniform(-0.3, 0.3)])
        controls = np.column_stack([rng.uniform(-4.9, 4.9, 10), rng.uniform(-np.pi / 8, np.pi / 8, 10)])
        ours = D.rollout(x0, controls, 0.1)
        theirs = highway_env_rollout(x0, controls, 0.1)
        # highway-env's Vehicle.step is the same explicit-Euler step of the same model (l_f = l_r =
        # LENGTH / 2). Its only extra is clip_actions, which limits the acceleration when the speed
        # leaves [-40, 40] m/s: with speeds in [5, 30] and |a| <= 4.9 over 1 s it never acts, so the
        # two agree to floating-point rounding; 1e-9 leaves room for a different operation order.
        np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_linear_model_prediction_stays_close_to_highway_env_over_the_horizon():
    # The MPC predicts with the model linearised about a nominal trajectory; against the true
    # (nonlinear) integration the error is second order in the deviation from the nominal:
    # with heading deviations up to ~0.1 rad and speed deviations up to 1 m/s over N = 10 steps
    # the Taylor remainder is about v T dphi^2 / 2 + T dv dphi ~ 0.1 m, so 0.15 m is the bound.
    rng = np.random.default_rng(5)
    for _ in range(20):
        v0 = rng.uniform(15, 30)
        x0 = np.array([0.0, 0.0, v0, 0.0])
        controls = np.column_stack([rng.uniform(-1, 1, 10), rng.uniform(-0.01, 0.01, 10)])
        nominal = np.vstack([x0, D.rollout(x0, np.zeros((10, 2)), 0.1)])
        Ak, Bk, ck = D.linearise(nominal[:-1], np.zeros((10, 2)), 0.1)
        x, lin = x0, []
        for k in range(10):
            x = Ak[k] @ x + Bk[k] @ controls[k] + ck[k]
            lin.append(x)
        truth = highway_env_rollout(x0, controls, 0.1)
        assert np.max(np.abs(np.array(lin) - truth)[:, :2]) < 0.15
        assert np.max(np.abs(np.array(lin) - truth)[:, 2:]) < 1e-2
