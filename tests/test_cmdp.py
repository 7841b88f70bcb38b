"""Tests of mergelab.core.cmdp: exact LP optimum, fixed penalty, primal-dual, imperfect dual ascent."""

import numpy as np
import pytest

from mergelab.core.cmdp import (
    MergeToyConfig,
    TabularCMDP,
    deterministic_policies,
    fixed_penalty,
    merge_toy_cmdp,
    occupancy,
    policy_evaluation,
    primal_dual,
    random_cmdp,
    solve_lp,
)

INSTANCES = [merge_toy_cmdp(), random_cmdp(3, 2, seed=0), random_cmdp(4, 2, seed=1), random_cmdp(3, 3, seed=2)]


@pytest.fixture(scope="module")
def toy():
    return merge_toy_cmdp()


@pytest.fixture(scope="module")
def toy_lp(toy):
    return solve_lp(toy)


# ------------------------------------------------------------------ evaluation
def test_policy_evaluation_matches_the_truncated_series(toy):
    rng = np.random.default_rng(0)
    pi = rng.dirichlet(np.ones(toy.n_actions), size=toy.n_states)
    P_pi = np.einsum("sa,sat->st", pi, toy.P)
    dist, j_r, j_c = toy.mu0.copy(), 0.0, 0.0
    for t in range(400):  # gamma**400 ~ 5e-19
        j_r += toy.gamma**t * dist @ (pi * toy.r).sum(1)
        j_c += toy.gamma**t * dist @ (pi * toy.c).sum(1)
        dist = dist @ P_pi
    assert policy_evaluation(toy, pi) == pytest.approx((j_r, j_c), abs=1e-12)
    d = occupancy(toy, pi)
    assert d.sum() == pytest.approx(1 / (1 - toy.gamma))
    assert np.sum(toy.r * d) == pytest.approx(j_r, abs=1e-12)


# ------------------------------------------------------------------------ the LP
@pytest.mark.parametrize("cmdp", INSTANCES, ids=["toy", "rand3x2", "rand4x2", "rand3x3"])
def test_lp_optimum_is_feasible_and_beats_every_feasible_deterministic_policy(cmdp):
    lp = solve_lp(cmdp)
    assert lp.j_c <= cmdp.eta + 1e-8
    feasible = [policy_evaluation(cmdp, pi) for pi in deterministic_policies(cmdp)]
    feasible = [j_r for j_r, j_c in feasible if j_c <= cmdp.eta + 1e-12]
    assert all(j_r <= lp.j_r + 1e-8 for j_r in feasible)
    # the constraint binds on these instances, so the optimum is a stochastic mixture
    assert lp.j_c == pytest.approx(cmdp.eta, abs=1e-8)
    assert lp.lam > 0


@pytest.mark.parametrize("cmdp", INSTANCES, ids=["toy", "rand3x2", "rand4x2", "rand3x3"])
def test_lp_policy_evaluates_to_the_lp_objective(cmdp):
    lp = solve_lp(cmdp)
    assert policy_evaluation(cmdp, lp.policy) == pytest.approx((lp.j_r, lp.j_c), abs=1e-8)
    np.testing.assert_allclose(occupancy(cmdp, lp.policy), lp.occupancy, atol=1e-8)


@pytest.mark.parametrize("cmdp", INSTANCES, ids=["toy", "rand3x2", "rand4x2", "rand3x3"])
def test_lp_dual_is_the_sensitivity_and_closes_the_duality_gap(cmdp):
    lp = solve_lp(cmdp)
    h = 1e-5
    slope = (solve_lp(cmdp.with_eta(cmdp.eta + h)).j_r - solve_lp(cmdp.with_eta(cmdp.eta - h)).j_r) / (2 * h)
    assert lp.lam == pytest.approx(slope, rel=1e-4)
    # strong duality: max_pi L(pi, lambda*) = J_R*
    assert fixed_penalty(cmdp, lp.lam).lagrangian == pytest.approx(lp.j_r, abs=1e-8)
    # and lambda* minimises the dual function
    for lam in (0.5 * lp.lam, 2 * lp.lam + 0.1):
        assert fixed_penalty(cmdp, lam).lagrangian > lp.j_r + 1e-6


def test_toy_instance_needs_the_lagrangian(toy, toy_lp):
    greedy = fixed_penalty(toy, 0.0)
    assert greedy.j_c > toy.eta  # the reward-optimal policy forces merges and violates the limit
    assert toy_lp.j_r < greedy.j_r
    no_gap = toy.state_names.index("zone_no_gap")
    assert 0.05 < toy_lp.policy[no_gap].min()  # randomises where the target lane is occupied
    best_det = max(j_r for j_r, j_c in map(lambda p: policy_evaluation(toy, p), deterministic_policies(toy))
                   if j_c <= toy.eta)
    assert toy_lp.j_r > best_det + 0.05


def test_infeasible_limit_is_reported(toy):
    with pytest.raises(ValueError, match="eta"):
        solve_lp(toy.with_eta(0.01))


# --------------------------------------------------------------- fixed penalty
def test_a_fixed_penalty_violates_or_overconstrains(toy, toy_lp):
    for w in np.linspace(0.0, 20.0, 81):
        sol = fixed_penalty(toy, w)
        assert sol.j_c > toy.eta + 1e-6 or sol.j_r < toy_lp.j_r - 1e-3, w
    below, above = fixed_penalty(toy, 0.99 * toy_lp.lam), fixed_penalty(toy, 1.01 * toy_lp.lam)
    assert below.j_c > toy.eta and above.j_c < toy.eta


# ----------------------------------------------------------------- primal-dual
def test_primal_dual_averages_reach_the_lp_optimum(toy, toy_lp):
    res = primal_dual(toy, lr_lambda=1.0, iters=2000, lambda0=1.0)
    assert res.j_r_avg[-1] == pytest.approx(toy_lp.j_r, abs=5e-3)
    assert res.j_c_avg[-1] == pytest.approx(toy.eta, abs=2e-3)
    assert np.mean(res.lam[1000:]) == pytest.approx(toy_lp.lam, abs=0.05)
    assert policy_evaluation(toy, res.policy) == pytest.approx((res.j_r_avg[-1], res.j_c_avg[-1]), abs=1e-9)


@pytest.mark.parametrize("seed", [0, 2])
def test_primal_dual_reaches_the_lp_on_random_instances(seed):
    cmdp = random_cmdp(4, 2, seed=seed)
    lp = solve_lp(cmdp)
    res = primal_dual(cmdp, lr_lambda=0.05, iters=3000, lambda0=1.0)
    assert res.j_r_avg[-1] == pytest.approx(lp.j_r, abs=1e-2)
    # telescoping dual steps: mean violation = (lambda_K - lambda_0) / (lr K) -> 0 (lambda never hits 0 here)
    assert res.lam.min() > 0
    assert res.j_c_avg[-1] - cmdp.eta == pytest.approx((res.lam[-1] - res.lam[0]) / (0.05 * 3000), abs=1e-12)
    assert res.j_c_avg[-1] == pytest.approx(cmdp.eta, abs=5e-3)
    assert np.mean(res.lam[1500:]) == pytest.approx(lp.lam, abs=0.05)


def test_slack_constraint_gives_zero_multiplier_and_projection_holds_it(toy):
    slack = toy.with_eta(1.0)
    lp, greedy = solve_lp(slack), fixed_penalty(slack, 0.0)
    assert lp.lam == 0.0 and lp.j_r == pytest.approx(greedy.j_r, abs=1e-9)
    res = primal_dual(slack, lr_lambda=1.0, iters=50, lambda0=2.0)
    assert np.all(res.lam[5:] == 0.0)  # projected onto lambda >= 0, not bouncing around it
    assert res.j_r[-1] == pytest.approx(greedy.j_r)


def test_soft_primal_last_iterate_converges_with_a_small_step(toy, toy_lp):
    res = primal_dual(toy, lr_lambda=5.0, iters=300, lambda0=1.0, temperature=0.02)
    assert np.ptp(res.lam[-50:]) < 1e-8  # settled: no oscillation
    assert res.j_c[-1] == pytest.approx(toy.eta, abs=1e-6)
    # only zone_no_gap randomises, so J_C = eta pins J_R to the LP optimum
    assert res.j_r[-1] == pytest.approx(toy_lp.j_r, abs=1e-3)
    # the entropy bonus shifts the multiplier a little above lambda*
    assert toy_lp.lam < res.lam[-1] < toy_lp.lam + 0.5


def test_too_large_dual_step_oscillates(toy, toy_lp):
    def amplitude(res):
        return np.ptp(res.lam[len(res.lam) // 2:])

    small = primal_dual(toy, lr_lambda=1.0, iters=600, lambda0=1.0)
    large = primal_dual(toy, lr_lambda=50.0, iters=600, lambda0=1.0)
    jump = fixed_penalty(toy, 0.0).j_c - fixed_penalty(toy, 2 * toy_lp.lam).j_c
    assert amplitude(small) <= 1.0 * jump + 1e-9  # chatter of one step
    assert amplitude(large) > 30.0 * jump  # swings of tens of steps' size: ~ lr x jump
    assert np.ptp(large.j_c[300:]) == pytest.approx(jump)  # the iterate flips between two policies
    # a softmax primal converges for lr below 2 / |dJ_C/dlambda| (~30 here) and oscillates above it
    soft_small = primal_dual(toy, lr_lambda=10.0, iters=400, lambda0=1.0, temperature=0.02)
    soft_large = primal_dual(toy, lr_lambda=60.0, iters=400, lambda0=1.0, temperature=0.02)
    assert amplitude(soft_small) < 1e-6
    assert amplitude(soft_large) > 1.0


def test_imperfect_dual_ascent_ends_in_a_neighbourhood_that_grows_with_the_error(toy, toy_lp):
    lr = 0.5
    jump = fixed_penalty(toy, 0.0).j_c - fixed_penalty(toy, 2 * toy_lp.lam).j_c

    def distance(eps):
        runs = [primal_dual(toy, lr, 1000, lambda0=1.0, cost_noise=eps, seed=s) for s in range(3)]
        return np.mean([np.mean(np.abs(r.lam[500:] - toy_lp.lam)) for r in runs])

    d = {eps: distance(eps) for eps in (0.0, 0.05, 0.1, 0.3)}
    assert d[0.0] <= lr * jump
    assert d[0.0] <= d[0.05] < d[0.1] < d[0.3]
    for eps in (0.05, 0.1, 0.3):
        assert d[eps] <= lr * jump + 1.0 * eps


def test_monte_carlo_cost_estimates_are_unbiased_and_shrink_the_neighbourhood(toy, toy_lp):
    coarse = primal_dual(toy, 2.0, 200, lambda0=1.0, estimate_episodes=10, seed=0)
    fine = primal_dual(toy, 2.0, 200, lambda0=1.0, estimate_episodes=300, seed=0)
    err_coarse = coarse.j_c_estimate - coarse.j_c
    err_fine = fine.j_c_estimate - fine.j_c
    assert abs(err_fine.mean()) < 3 * err_fine.std() / np.sqrt(len(err_fine))
    assert err_fine.std() < 0.3 * err_coarse.std()
    assert np.mean(np.abs(fine.lam[100:] - toy_lp.lam)) < np.mean(np.abs(coarse.lam[100:] - toy_lp.lam))


def test_noise_is_reproducible_with_a_seed(toy):
    a = primal_dual(toy, 0.5, 50, cost_noise=0.1, seed=3)
    b = primal_dual(toy, 0.5, 50, cost_noise=0.1, seed=3)
    c = primal_dual(toy, 0.5, 50, cost_noise=0.1, seed=4)
    np.testing.assert_array_equal(a.lam, b.lam)
    assert not np.array_equal(a.lam, c.lam)


# ------------------------------------------------------------------ validation
def _fields(cmdp, **change):
    f = dict(P=cmdp.P, r=cmdp.r, c=cmdp.c, mu0=cmdp.mu0, gamma=cmdp.gamma, eta=cmdp.eta)
    f.update(change)
    return f


@pytest.mark.parametrize("field, make", [
    ("P", lambda m: m.P[:, :, :3]),
    ("P", lambda m: m.P * 1.1),
    ("P", lambda m: np.where(np.arange(7) == 0, -0.1, 0) + m.P),
    ("r", lambda m: m.r[:3]),
    ("c", lambda m: np.full_like(m.c, np.nan)),
    ("mu0", lambda m: np.ones(7)),
    ("mu0", lambda m: np.ones(6) / 6),
    ("gamma", lambda m: 1.0),
    ("gamma", lambda m: -0.1),
    ("eta", lambda m: np.inf),
])
def test_invalid_fields_raise_naming_the_field(toy, field, make):
    with pytest.raises(ValueError, match=f"^{field}:"):
        TabularCMDP(**_fields(toy, **{field: make(toy)}))


def test_invalid_arguments_raise(toy):
    with pytest.raises(ValueError, match="^pi:"):
        policy_evaluation(toy, np.ones((7, 2)))
    with pytest.raises(ValueError, match="^pi:"):
        policy_evaluation(toy, np.ones((6, 2)) / 2)
    with pytest.raises(ValueError, match="^weight:"):
        fixed_penalty(toy, -1.0)
    with pytest.raises(ValueError, match="^lr_lambda:"):
        primal_dual(toy, 0.0, 10)
    with pytest.raises(ValueError, match="^iters:"):
        primal_dual(toy, 1.0, 0)
    with pytest.raises(ValueError, match="^lambda0:"):
        primal_dual(toy, 1.0, 10, lambda0=-1.0)
    with pytest.raises(ValueError, match="^cost_noise:"):
        primal_dual(toy, 1.0, 10, cost_noise=-0.1)
    with pytest.raises(ValueError, match="^estimate_episodes:"):
        primal_dual(toy, 1.0, 10, estimate_episodes=0)
    with pytest.raises(ValueError, match="^n_states:"):
        random_cmdp(0, 2, seed=0)
    with pytest.raises(ValueError, match="^gamma:"):
        merge_toy_cmdp(MergeToyConfig(gamma=1.0))
