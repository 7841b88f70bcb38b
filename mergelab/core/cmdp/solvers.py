"""Solving a tabular CMDP: the exact occupancy LP, a fixed penalty, and Lagrangian primal-dual iteration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from mergelab.core.cmdp.model import (TabularCMDP, occupancy, policy_evaluation, policy_from_occupancy,
                                     state_values)

# ---------------------------------------------------------------- exact: the LP
@dataclass(frozen=True)
class LPSolution:
    """Result of :func:`solve_lp`.

    Attributes
    ----------
    policy : ndarray (S, A)
        Optimal (in general stochastic) policy ``d(s,a) / sum_a d(s,a)``.
    occupancy : ndarray (S, A)
        Optimal discounted occupancy ``d*``.
    j_r, j_c : float
        ``<r, d*>`` (the optimum) and ``<c, d*>``.
    lam : float
        Optimal Lagrange multiplier ``lambda* = dJ_R*/d eta >= 0`` of the cost constraint.
    """

    policy: np.ndarray
    occupancy: np.ndarray
    j_r: float
    j_c: float
    lam: float


def solve_lp(cmdp: TabularCMDP) -> LPSolution:
    """Solve the CMDP exactly with the occupancy-measure linear programme.

    ::

        max_d  sum_{s,a} r(s,a) d(s,a)
        s.t.   sum_a d(s',a) - gamma sum_{s,a} P(s'|s,a) d(s,a) = mu0(s')   for all s'
               sum_{s,a} c(s,a) d(s,a) <= eta
               d >= 0

    solved by ``scipy.optimize.linprog(method="highs")`` as a minimisation of
    ``-<r, d>``. HiGHS reports ``ineqlin.marginals = d(objective)/d(b_ub)``, which
    for a minimisation is <= 0, so ``lambda* = -marginal = dJ_R*/d eta``.

    Raises
    ------
    ValueError
        If ``eta`` is below the smallest achievable ``J_C`` (the LP is infeasible).
    """
    S, A = cmdp.n_states, cmdp.n_actions
    # A_eq[s', (s, a)] = 1[s == s'] - gamma P(s' | s, a)
    A_eq = np.kron(np.eye(S), np.ones((1, A))) - cmdp.gamma * cmdp.P.reshape(S * A, S).T
    res = linprog(-cmdp.r.ravel(), A_ub=cmdp.c.reshape(1, -1), b_ub=[cmdp.eta],
                  A_eq=A_eq, b_eq=cmdp.mu0, bounds=(0, None), method="highs")
    if res.status == 2:
        j_c_min = linprog(cmdp.c.ravel(), A_eq=A_eq, b_eq=cmdp.mu0, bounds=(0, None),
                          method="highs").fun
        raise ValueError(f"eta: the constraint J_C <= {cmdp.eta} is infeasible; "
                         f"expected eta >= min_pi J_C = {j_c_min:.6g}")
    if res.status != 0:
        raise RuntimeError(f"linprog failed: {res.message}")
    d = np.clip(res.x.reshape(S, A), 0.0, None)
    return LPSolution(policy=policy_from_occupancy(d), occupancy=d,
                      j_r=float(cmdp.r.ravel() @ res.x), j_c=float(cmdp.c.ravel() @ res.x),
                      lam=float(max(0.0, -res.ineqlin.marginals[0])))


# ------------------------------------------------- unconstrained: a fixed penalty
@dataclass(frozen=True)
class PenaltySolution:
    """Result of :func:`fixed_penalty` (the optimum of ``r - weight c``).

    Attributes
    ----------
    weight : float
    policy : ndarray (S, A)
        Greedy (deterministic) policy, or softmax policy when a temperature was used.
    j_r, j_c : float
        Exact ``J_R`` and ``J_C`` of that policy.
    lagrangian : float
        ``J_R - weight (J_C - eta)``: the dual function ``max_pi L(pi, weight)``.
    """

    weight: float
    policy: np.ndarray
    j_r: float
    j_c: float
    lagrangian: float


def solve_mdp(cmdp: TabularCMDP, reward: np.ndarray, temperature: float = 0.0,
              tol: float = 1e-10, max_iter: int = 10_000, init: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Optimal policy of the unconstrained MDP ``(P, reward, gamma)``.

    ``temperature = 0``: Howard's policy iteration — evaluate the policy exactly
    (:func:`state_values`), switch every state to a strictly better greedy action
    (by more than ``tol``), stop when none is; exact after finitely many steps,
    ties go to the current (else the lowest-index) action.
    ``temperature = tau > 0``: soft (entropy-regularised, SAC-style) value
    iteration ``V <- tau log sum_a exp(Q / tau)`` until ``max |dV| < tol``,
    then ``pi = softmax(Q / tau)``.

    Parameters
    ----------
    init : ndarray, optional
        Warm start: a policy (S, A) for policy iteration, values (S,) for soft
        value iteration (what :func:`primal_dual` passes between iterations).

    Returns
    -------
    (policy, V) : ndarray (S, A), ndarray (S,)
    """
    if not (np.isfinite(temperature) and temperature >= 0):
        raise ValueError(f"temperature: expected a finite value >= 0, got {temperature!r}")
    S, A = cmdp.n_states, cmdp.n_actions
    if temperature == 0:
        actions = np.zeros(S, dtype=int) if init is None else np.asarray(init).argmax(axis=1)
        for _ in range(max_iter):
            V = state_values(cmdp, np.eye(A)[actions], reward)
            Q = reward + cmdp.gamma * cmdp.P @ V
            better = Q.max(axis=1) > Q[np.arange(S), actions] + tol
            if not better.any():
                break
            actions = np.where(better, Q.argmax(axis=1), actions)
        return np.eye(A)[actions], V
    V = np.zeros(S) if init is None else np.array(init, dtype=float)
    for _ in range(max_iter):
        V_new = _soft_max(reward + cmdp.gamma * cmdp.P @ V, temperature)
        done = np.max(np.abs(V_new - V)) < tol
        V = V_new
        if done:
            break
    Q = reward + cmdp.gamma * cmdp.P @ V
    z = np.exp((Q - Q.max(axis=1, keepdims=True)) / temperature)
    return z / z.sum(axis=1, keepdims=True), V


def _soft_max(Q: np.ndarray, temperature: float) -> np.ndarray:
    if temperature == 0:
        return Q.max(axis=1)
    m = Q.max(axis=1)
    return m + temperature * np.log(np.exp((Q - m[:, None]) / temperature).sum(axis=1))


def fixed_penalty(cmdp: TabularCMDP, weight: float, temperature: float = 0.0) -> PenaltySolution:
    """Optimise the fixed-penalty reward ``r - weight * c`` with no constraint.

    This is "safety as a weighted reward term": a fixed ``weight`` gives a
    deterministic policy whose ``J_C`` is either above ``eta`` (too small a
    weight) or below it with less reward than the constrained optimum (too
    large); only ``weight = lambda*`` with the right randomisation is optimal.
    """
    if not np.isfinite(weight) or weight < 0:
        raise ValueError(f"weight: expected a finite penalty weight >= 0, got {weight!r}")
    pi, _ = solve_mdp(cmdp, cmdp.r - weight * cmdp.c, temperature)
    j_r, j_c = policy_evaluation(cmdp, pi)
    return PenaltySolution(float(weight), pi, j_r, j_c, j_r - weight * (j_c - cmdp.eta))


# -------------------------------------------------------------- the Lagrangian
@dataclass(frozen=True)
class PrimalDualResult:
    """Trajectories of :func:`primal_dual` (``K = iters``).

    Attributes
    ----------
    lam : ndarray (K + 1,)
        ``lambda_0 .. lambda_K``.
    j_r, j_c : ndarray (K,)
        Exact ``J_R, J_C`` of the primal iterate ``pi_k`` (best response to ``lambda_k``).
    j_c_estimate : ndarray (K,)
        The ``J_C`` the dual step actually used (equal to ``j_c`` when exact).
    j_r_avg, j_c_avg : ndarray (K,)
        ``J_R, J_C`` of the averaged occupancy ``(d_0 + .. + d_k) / (k + 1)``,
        i.e. of the mixture of the iterates; these converge to the LP optimum.
    lam_avg : ndarray (K,)
        Running mean of ``lambda_1 .. lambda_{k+1}``.
    policy : ndarray (S, A)
        Policy of the final averaged occupancy.
    """

    lam: np.ndarray
    j_r: np.ndarray
    j_c: np.ndarray
    j_c_estimate: np.ndarray
    j_r_avg: np.ndarray
    j_c_avg: np.ndarray
    lam_avg: np.ndarray
    policy: np.ndarray


def primal_dual(cmdp: TabularCMDP, lr_lambda: float, iters: int, lambda0: float = 1.0,
                temperature: float = 0.0, cost_noise: float = 0.0,
                estimate_episodes: int | None = None, seed: int | None = None,
                horizon: int | None = None) -> PrimalDualResult:
    """Lagrangian primal-dual iteration on ``L(pi, lambda) = J_R - lambda (J_C - eta)``.

    Each iteration ``k``:

    1. primal: ``pi_k`` = best response to ``r - lambda_k c`` (:func:`solve_mdp`;
       greedy, or soft with ``temperature > 0`` as in SAC);
    2. estimate ``J_C(pi_k)``: exactly, or with a bounded error
       ``e_k ~ U[-cost_noise, cost_noise]``, or by ``estimate_episodes`` sampled
       episodes (Monte-Carlo, truncated at ``horizon`` steps);
    3. dual: projected ascent ``lambda_{k+1} = max(0, lambda_k + lr_lambda (J_C_hat - eta))``
       (the gradient of the paper's dual function ``d(lambda)``).

    Convergence is by **averaging**: the greedy iterates chatter between the
    deterministic policies that tie at ``lambda*`` (``lambda_k`` within about
    ``lr_lambda * |J_C - eta|`` of ``lambda*``), and it is their mixture, the
    averaged occupancy, that converges to the LP optimum; summing the dual steps
    gives ``j_c_avg[k] - eta = (lambda_{k+1} - lambda_0) / (lr_lambda (k + 1))``
    while the projection is inactive. With ``temperature > 0`` the dual function
    is smooth and the last iterate itself converges when
    ``lr_lambda < 2 / |dJ_C/dlambda|`` (to the entropy-regularised problem's
    multiplier, a little off ``lambda*``) and oscillates above that. A too-large
    step makes ``lambda`` swing widely; noisy ``J_C`` estimates (the paper's
    imperfect dual ascent) leave ``lambda_k`` in a neighbourhood of ``lambda*``
    that grows with the error (Theorem 2).

    Parameters
    ----------
    cmdp : TabularCMDP
    lr_lambda : float
        Dual step size ``alpha_lambda > 0``.
    iters : int
        Number of iterations ``K >= 1``.
    lambda0 : float
        Initial multiplier (docs/modelling.md#sacd: 1.0).
    temperature : float
        0 for a greedy best response, ``tau > 0`` for a softmax one.
    cost_noise : float
        Half-width ``epsilon`` of the uniform error added to the exact ``J_C``.
    estimate_episodes : int, optional
        Estimate ``J_C`` from this many sampled episodes instead (exclusive with
        ``cost_noise``).
    seed : int, optional
        Seed for the noise / the episodes.
    horizon : int, optional
        Episode length for the Monte-Carlo estimate; default where ``gamma**H < 1e-4``.
    """
    if not (np.isfinite(lr_lambda) and lr_lambda > 0):
        raise ValueError(f"lr_lambda: expected a step size > 0, got {lr_lambda!r}")
    if int(iters) != iters or iters < 1:
        raise ValueError(f"iters: expected an integer >= 1, got {iters!r}")
    if not (np.isfinite(lambda0) and lambda0 >= 0):
        raise ValueError(f"lambda0: expected a multiplier >= 0, got {lambda0!r}")
    if not (np.isfinite(cost_noise) and cost_noise >= 0):
        raise ValueError(f"cost_noise: expected an error bound >= 0, got {cost_noise!r}")
    if estimate_episodes is not None:
        if int(estimate_episodes) != estimate_episodes or estimate_episodes < 1:
            raise ValueError(f"estimate_episodes: expected an integer >= 1 or None, got {estimate_episodes!r}")
        if cost_noise > 0:
            raise ValueError("cost_noise: expected 0 when estimate_episodes is given (use one error model)")
    if horizon is None:
        horizon = int(np.ceil(np.log(1e-4) / np.log(cmdp.gamma))) if cmdp.gamma > 0 else 1
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon: expected an integer >= 1 or None, got {horizon!r}")
    rng = np.random.default_rng(seed)
    K = int(iters)
    lam = np.empty(K + 1)
    lam[0] = lambda0
    j_r, j_c, j_hat = np.empty(K), np.empty(K), np.empty(K)
    d_sum = np.zeros((cmdp.n_states, cmdp.n_actions))
    j_r_avg, j_c_avg = np.empty(K), np.empty(K)
    pi = V = None
    for k in range(K):
        pi, V = solve_mdp(cmdp, cmdp.r - lam[k] * cmdp.c, temperature,
                          init=(V if temperature > 0 else pi) if k else None)
        d = occupancy(cmdp, pi)
        j_r[k], j_c[k] = float(np.sum(cmdp.r * d)), float(np.sum(cmdp.c * d))
        if estimate_episodes is not None:
            j_hat[k] = _monte_carlo_cost(cmdp, pi, int(estimate_episodes), horizon, rng)
        else:
            j_hat[k] = j_c[k] + (rng.uniform(-cost_noise, cost_noise) if cost_noise > 0 else 0.0)
        lam[k + 1] = max(0.0, lam[k] + lr_lambda * (j_hat[k] - cmdp.eta))
        d_sum += d
        j_r_avg[k] = float(np.sum(cmdp.r * d_sum)) / (k + 1)
        j_c_avg[k] = float(np.sum(cmdp.c * d_sum)) / (k + 1)
    lam_avg = np.cumsum(lam[1:]) / np.arange(1, K + 1)
    return PrimalDualResult(lam, j_r, j_c, j_hat, j_r_avg, j_c_avg, lam_avg,
                            policy_from_occupancy(d_sum / K))


def _monte_carlo_cost(cmdp: TabularCMDP, pi: np.ndarray, episodes: int, horizon: int,
                      rng: np.random.Generator) -> float:
    """Mean discounted cost of ``episodes`` sampled episodes of ``horizon`` steps."""
    S = cmdp.n_states
    s = rng.choice(S, size=episodes, p=cmdp.mu0)
    pi_cdf, P_cdf = np.cumsum(pi, axis=1), np.cumsum(cmdp.P, axis=2)
    total = np.zeros(episodes)
    discount = 1.0
    for _ in range(horizon):
        a = np.minimum((rng.random((episodes, 1)) > pi_cdf[s]).sum(1), cmdp.n_actions - 1)
        total += discount * cmdp.c[s, a]
        s = np.minimum((rng.random((episodes, 1)) > P_cdf[s, a]).sum(1), S - 1)
        discount *= cmdp.gamma
    return float(total.mean())
