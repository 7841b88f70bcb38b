"""Tabular constrained MDPs, solved exactly and by Lagrangian primal-dual iteration.

The paper (§III, eqs. (cmdp) and (max-min problem)) poses the merge decision as

    max_pi J_R(pi)   s.t.   J_C(pi) <= eta,
    J_R(pi) = E_pi[sum_t gamma^t r(s_t, a_t)],   J_C(pi) = E_pi[sum_t gamma^t c(s_t, a_t)],

and solves it through the Lagrangian ``max_pi min_{lambda >= 0} J_R - lambda (J_C - eta)``
(SPEC §2). On a small tabular CMDP all of this can be computed exactly, which is
what this module does, top to bottom:

1. :class:`TabularCMDP` — the data ``(P, r, c, mu0, gamma, eta)``, validated;
   :func:`merge_toy_cmdp` (a seven-state caricature of the on-ramp merge) and
   :func:`random_cmdp`.
2. :func:`policy_evaluation` and :func:`occupancy` — exact values by a linear solve.
3. :func:`solve_lp` — the exact constrained optimum from the occupancy-measure
   linear programme, with the optimal multiplier ``lambda*`` read from the dual.
4. :func:`solve_mdp` / :func:`fixed_penalty` — an *unconstrained* MDP with the
   reward ``r - w c`` (policy iteration): what a fixed safety penalty buys.
5. :func:`primal_dual` — best response to ``r - lambda c`` plus projected dual
   ascent on ``lambda``, optionally with noisy cost estimates (the paper's
   imperfect dual ascent, Lemma 1 / Theorem 2).

Normalisation used throughout: the *unnormalised* discounted occupancy
``d(s, a) = sum_t gamma^t Pr(s_t = s, a_t = a)``, so ``sum d = 1 / (1 - gamma)``
and ``J_R = <r, d>``, ``J_C = <c, d>`` exactly as the paper defines them (no
``1 - gamma`` factor), and the LP's multiplier is the paper's ``lambda``.

Layer: math (numpy + scipy only).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

__all__ = [
    "TabularCMDP",
    "MergeToyConfig",
    "LPSolution",
    "PenaltySolution",
    "PrimalDualResult",
    "merge_toy_cmdp",
    "random_cmdp",
    "policy_evaluation",
    "occupancy",
    "solve_lp",
    "solve_mdp",
    "fixed_penalty",
    "primal_dual",
    "deterministic_policies",
]

STOCHASTIC_ATOL = 1e-8
"""Tolerance on row sums of ``P``, ``mu0`` and policies."""


# ----------------------------------------------------------------------------- data
@dataclass(frozen=True)
class TabularCMDP:
    """A finite discounted CMDP with one cost constraint.

    Parameters
    ----------
    P : ndarray, shape (S, A, S)
        Transition probabilities ``P[s, a, s'] = Pr(s' | s, a)``; every row ``P[s, a]``
        is a probability vector.
    r : ndarray, shape (S, A)
        Expected reward of taking ``a`` in ``s``.
    c : ndarray, shape (S, A)
        Expected cost of taking ``a`` in ``s`` (non-negative in a CMDP, but only
        finiteness is required here).
    mu0 : ndarray, shape (S,)
        Initial state distribution.
    gamma : float
        Discount factor in ``[0, 1)``.
    eta : float
        Cost limit of the constraint ``J_C <= eta``.
    state_names, action_names : tuple of str, optional
        Labels for plots and printing; default ``s0, s1, ...`` / ``a0, a1, ...``.

    Raises
    ------
    ValueError
        Naming the field, its value and what was expected, when a shape is wrong,
        an entry is not finite, a probability row does not sum to one or has a
        negative entry, or ``gamma`` is outside ``[0, 1)``.
    """

    P: np.ndarray
    r: np.ndarray
    c: np.ndarray
    mu0: np.ndarray
    gamma: float
    eta: float
    state_names: tuple[str, ...] = field(default=())
    action_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        P = _as_finite_array("P", self.P, ndim=3)
        S, A, S2 = P.shape
        if S2 != S or S == 0 or A == 0:
            raise ValueError(f"P: expected shape (S, A, S) with S, A >= 1, got {P.shape}")
        _check_stochastic("P", P)
        r = _as_finite_array("r", self.r, ndim=2)
        c = _as_finite_array("c", self.c, ndim=2)
        for name, arr in (("r", r), ("c", c)):
            if arr.shape != (S, A):
                raise ValueError(f"{name}: expected shape (S, A) = {(S, A)}, got {arr.shape}")
        mu0 = _as_finite_array("mu0", self.mu0, ndim=1)
        if mu0.shape != (S,):
            raise ValueError(f"mu0: expected shape (S,) = {(S,)}, got {mu0.shape}")
        _check_stochastic("mu0", mu0)
        gamma = float(self.gamma)
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma: expected a discount factor in [0, 1), got {self.gamma!r}")
        eta = float(self.eta)
        if not np.isfinite(eta):
            raise ValueError(f"eta: expected a finite cost limit, got {self.eta!r}")
        names = tuple(self.state_names) or tuple(f"s{i}" for i in range(S))
        if len(names) != S:
            raise ValueError(f"state_names: expected {S} names, got {len(names)}: {names!r}")
        actions = tuple(self.action_names) or tuple(f"a{i}" for i in range(A))
        if len(actions) != A:
            raise ValueError(f"action_names: expected {A} names, got {len(actions)}: {actions!r}")
        for name, value in (("P", P), ("r", r), ("c", c), ("mu0", mu0), ("gamma", gamma),
                            ("eta", eta), ("state_names", names), ("action_names", actions)):
            object.__setattr__(self, name, value)

    @property
    def n_states(self) -> int:
        """Number of states ``S``."""
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        """Number of actions ``A``."""
        return self.P.shape[1]

    def with_eta(self, eta: float) -> "TabularCMDP":
        """The same CMDP with another cost limit."""
        return TabularCMDP(self.P, self.r, self.c, self.mu0, self.gamma, eta,
                           self.state_names, self.action_names)


def _as_finite_array(name: str, value, ndim: int) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-d array, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite entries, got non-finite values in {name}")
    return arr


def _check_stochastic(name: str, arr: np.ndarray) -> None:
    """Every vector along the last axis of ``arr`` must be a probability vector."""
    if np.any(arr < 0):
        idx = [int(i) for i in np.argwhere(arr < 0)[0]]
        raise ValueError(f"{name}: expected probabilities >= 0, got {name}{idx} = {arr[tuple(idx)]:.6g}")
    sums = arr.reshape(-1, arr.shape[-1]).sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > STOCHASTIC_ATOL)
    if bad.size:
        idx = [int(i) for i in np.unravel_index(bad[0], arr.shape[:-1])]
        where = f"{name}{idx}" if idx else name
        raise ValueError(f"{name}: expected rows summing to 1, got sum({where}) = {sums[bad[0]]:.6g}")


# ------------------------------------------------------------------------ instances
MERGE_STATES = ("ramp", "zone_gap", "zone_no_gap", "lane_end", "merged", "crashed", "goal")
MERGE_ACTIONS = ("wait", "merge")


@dataclass(frozen=True)
class MergeToyConfig:
    """Numbers of :func:`merge_toy_cmdp`; rewards and costs are SPEC §1's.

    Attributes
    ----------
    p_gap : float
        Probability that the next merge-zone step shows a gap in the target lane.
    p_end : float
        Probability that waiting in the merge zone runs into the end of the lane.
    p_crash_gap : float
        Crash probability of merging into a gap.
    p_crash_no_gap : float
        Crash probability of forcing a merge into an occupied lane.
    p_crash_end : float
        Crash probability of a last-moment merge at the end of the lane.
    r_s, r_g : float
        Merge bonus (paid on a successful merge) and goal reward, SPEC §1: 5 and 10.
    r_v_wait : float
        Speed-mismatch reward of waiting in the merge zone (SPEC's ``r_v`` = -0.5).
    c_a, c_occupied, c_fail, c_u : float
        Collision cost 1.0, "hard to merge" 0.1, "failing to merge" 0.2,
        "unexpected decision" 0.5 (SPEC §1).
    gamma : float
        Discount factor.
    eta : float
        Cost limit.
    """

    p_gap: float = 0.3
    p_end: float = 0.1
    p_crash_gap: float = 0.05
    p_crash_no_gap: float = 0.4
    p_crash_end: float = 0.4
    r_s: float = 5.0
    r_g: float = 10.0
    r_v_wait: float = -0.5
    c_a: float = 1.0
    c_occupied: float = 0.1
    c_fail: float = 0.2
    c_u: float = 0.5
    gamma: float = 0.9
    eta: float = 0.3


def merge_toy_cmdp(config: MergeToyConfig | None = None) -> TabularCMDP:
    """A seven-state caricature of the on-ramp merge (states :data:`MERGE_STATES`).

    The ego drives from the ramp into the merge zone, where each step shows a gap
    in the target lane (``zone_gap``) or not (``zone_no_gap``). ``merge`` into a
    gap is fairly safe; forcing a merge into an occupied lane is fast but risky;
    ``wait`` costs speed reward and may run into ``lane_end``, where only a risky
    last-moment merge avoids the obstacle. ``merged`` pays the goal reward and
    ends in ``goal``; ``crashed`` and ``goal`` are absorbing with zero reward and
    cost. Rewards and costs use SPEC §1's terms as expected values per step.

    With the defaults the reward-optimal policy forces merges (``J_C`` above the
    limit), and the constrained optimum randomises in ``zone_no_gap``.
    """
    k = config or MergeToyConfig()
    S, A = len(MERGE_STATES), len(MERGE_ACTIONS)
    ramp, gap, no_gap, end, merged, crashed, goal = range(S)
    wait, merge = range(A)
    P = np.zeros((S, A, S))
    r = np.zeros((S, A))
    c = np.zeros((S, A))

    def zone_step() -> np.ndarray:
        row = np.zeros(S)
        row[gap] = (1 - k.p_end) * k.p_gap
        row[no_gap] = (1 - k.p_end) * (1 - k.p_gap)
        row[end] = k.p_end
        return row

    def merge_attempt(p_crash: float) -> tuple[np.ndarray, float, float]:
        row = np.zeros(S)
        row[merged], row[crashed] = 1 - p_crash, p_crash
        return row, (1 - p_crash) * k.r_s, p_crash * k.c_a

    # ramp: both actions drive into the zone; a lane change on the ramp is "unexpected"
    P[ramp, :, gap], P[ramp, :, no_gap] = k.p_gap, 1 - k.p_gap
    c[ramp, merge] = k.c_u
    for s, p_crash, c_state in ((gap, k.p_crash_gap, 0.0), (no_gap, k.p_crash_no_gap, k.c_occupied)):
        P[s, wait] = zone_step()
        r[s, wait] = k.r_v_wait
        P[s, merge], r[s, merge], c_merge = merge_attempt(p_crash)
        c[s] = c_state
        c[s, merge] += c_merge
    # end of the acceleration lane: waiting hits the obstacle
    P[end, wait, crashed] = 1.0
    c[end, wait] = k.c_fail + k.c_a
    P[end, merge], r[end, merge], c_merge = merge_attempt(k.p_crash_end)
    c[end, merge] = k.c_fail + c_merge
    # merged: drive to the goal; another lane change is "unexpected"
    P[merged, :, goal] = 1.0
    r[merged] = k.r_g
    c[merged, merge] = k.c_u
    P[crashed, :, crashed] = 1.0
    P[goal, :, goal] = 1.0
    mu0 = np.zeros(S)
    mu0[ramp] = 1.0
    return TabularCMDP(P, r, c, mu0, k.gamma, k.eta, MERGE_STATES, MERGE_ACTIONS)


def random_cmdp(n_states: int, n_actions: int, seed: int, gamma: float = 0.9,
                eta_fraction: float = 0.5) -> TabularCMDP:
    """A random dense CMDP whose constraint binds.

    ``P[s, a]`` ~ Dirichlet(1), ``r, c`` ~ U[0, 1), ``mu0`` ~ Dirichlet(1). The cost
    limit is placed between the smallest achievable ``J_C`` and the ``J_C`` of the
    reward-optimal policy: ``eta = J_C^min + eta_fraction (J_C^{R-opt} - J_C^min)``.

    Parameters
    ----------
    n_states, n_actions : int
        Sizes, each >= 1.
    seed : int
        Seed of ``numpy.random.default_rng``.
    gamma : float
        Discount factor in [0, 1).
    eta_fraction : float
        Where the limit sits between the two extremes, in [0, 1].
    """
    if int(n_states) < 1 or int(n_states) != n_states:
        raise ValueError(f"n_states: expected an integer >= 1, got {n_states!r}")
    if int(n_actions) < 1 or int(n_actions) != n_actions:
        raise ValueError(f"n_actions: expected an integer >= 1, got {n_actions!r}")
    if not 0.0 <= eta_fraction <= 1.0:
        raise ValueError(f"eta_fraction: expected a value in [0, 1], got {eta_fraction!r}")
    rng = np.random.default_rng(seed)
    S, A = int(n_states), int(n_actions)
    P = rng.dirichlet(np.ones(S), size=(S, A))
    r = rng.random((S, A))
    c = rng.random((S, A))
    mu0 = rng.dirichlet(np.ones(S))
    base = TabularCMDP(P, r, c, mu0, gamma, 0.0)
    j_c_min = fixed_penalty(TabularCMDP(P, np.zeros((S, A)), c, mu0, gamma, 0.0), 1.0).j_c
    j_c_greedy = fixed_penalty(base, 0.0).j_c
    return base.with_eta(j_c_min + eta_fraction * (j_c_greedy - j_c_min))


# ---------------------------------------------------------------------- evaluation
def _check_policy(cmdp: TabularCMDP, pi) -> np.ndarray:
    pi = _as_finite_array("pi", pi, ndim=2)
    if pi.shape != (cmdp.n_states, cmdp.n_actions):
        raise ValueError(f"pi: expected shape (S, A) = {(cmdp.n_states, cmdp.n_actions)}, got {pi.shape}")
    _check_stochastic("pi", pi)
    return pi


def occupancy(cmdp: TabularCMDP, pi) -> np.ndarray:
    """Discounted occupancy ``d(s, a) = sum_t gamma^t Pr(s_t = s, a_t = a)`` of ``pi``.

    Solves ``rho = mu0 + gamma P_pi^T rho`` for the state occupancy ``rho`` and
    returns ``rho[:, None] * pi`` (shape (S, A), total mass ``1 / (1 - gamma)``).
    """
    pi = _check_policy(cmdp, pi)
    P_pi = np.einsum("sa,sat->st", pi, cmdp.P)
    rho = np.linalg.solve(np.eye(cmdp.n_states) - cmdp.gamma * P_pi.T, cmdp.mu0)
    return rho[:, None] * pi


def policy_evaluation(cmdp: TabularCMDP, pi) -> tuple[float, float]:
    """Exact ``(J_R, J_C)`` of a stationary policy from ``mu0``.

    Parameters
    ----------
    cmdp : TabularCMDP
    pi : ndarray, shape (S, A)
        ``pi[s, a] = pi(a | s)``, rows summing to one.

    Returns
    -------
    (J_R, J_C) : tuple of float
        ``mu0 . (I - gamma P_pi)^{-1} r_pi`` and the same with ``c``.
    """
    pi = _check_policy(cmdp, pi)
    V = _values(cmdp, pi, np.stack([cmdp.r, cmdp.c], axis=-1))
    j_r, j_c = cmdp.mu0 @ V
    return float(j_r), float(j_c)


def deterministic_policies(cmdp: TabularCMDP):
    """Yield every deterministic policy as a one-hot (S, A) array (``A**S`` of them)."""
    S, A = cmdp.n_states, cmdp.n_actions
    for flat in range(A**S):
        actions = np.array([(flat // A**s) % A for s in range(S)])
        yield np.eye(A)[actions]


def _policy_from_occupancy(d: np.ndarray) -> np.ndarray:
    """``pi(a|s) = d(s,a) / sum_a d(s,a)``; uniform where ``s`` is never visited."""
    mass = d.sum(axis=1, keepdims=True)
    uniform = np.full_like(d, 1.0 / d.shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        pi = np.where(mass > 1e-12, d / np.where(mass > 0, mass, 1.0), uniform)
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum(axis=1, keepdims=True)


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
    return LPSolution(policy=_policy_from_occupancy(d), occupancy=d,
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
    (:func:`_values`), switch every state to a strictly better greedy action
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
            V = _values(cmdp, np.eye(A)[actions], reward)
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


def _values(cmdp: TabularCMDP, pi: np.ndarray, reward: np.ndarray) -> np.ndarray:
    """``V = (I - gamma P_pi)^{-1} r_pi`` for one reward (S, A) or several (S, A, k)."""
    P_pi = np.einsum("sa,sat->st", pi, cmdp.P)
    r_pi = np.einsum("sa,sa...->s...", pi, reward)
    return np.linalg.solve(np.eye(cmdp.n_states) - cmdp.gamma * P_pi, r_pi)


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
        Initial multiplier (SPEC §6: 1.0).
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
                            _policy_from_occupancy(d_sum / K))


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
