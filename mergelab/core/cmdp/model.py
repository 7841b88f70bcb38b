"""The tabular CMDP ``(P, r, c, mu0, gamma, eta)`` and exact policy evaluation (occupancy measures)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
    V = state_values(cmdp, pi, np.stack([cmdp.r, cmdp.c], axis=-1))
    j_r, j_c = cmdp.mu0 @ V
    return float(j_r), float(j_c)


def state_values(cmdp: TabularCMDP, pi: np.ndarray, reward: np.ndarray) -> np.ndarray:
    """``V = (I - gamma P_pi)^{-1} r_pi`` for one reward (S, A) or several (S, A, k)."""
    P_pi = np.einsum("sa,sat->st", pi, cmdp.P)
    r_pi = np.einsum("sa,sa...->s...", pi, reward)
    return np.linalg.solve(np.eye(cmdp.n_states) - cmdp.gamma * P_pi, r_pi)


def deterministic_policies(cmdp: TabularCMDP):
    """Yield every deterministic policy as a one-hot (S, A) array (``A**S`` of them)."""
    S, A = cmdp.n_states, cmdp.n_actions
    for flat in range(A**S):
        actions = np.array([(flat // A**s) % A for s in range(S)])
        yield np.eye(A)[actions]


def policy_from_occupancy(d: np.ndarray) -> np.ndarray:
    """``pi(a|s) = d(s,a) / sum_a d(s,a)``; uniform where ``s`` is never visited."""
    mass = d.sum(axis=1, keepdims=True)
    uniform = np.full_like(d, 1.0 / d.shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        pi = np.where(mass > 1e-12, d / np.where(mass > 0, mass, 1.0), uniform)
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum(axis=1, keepdims=True)
