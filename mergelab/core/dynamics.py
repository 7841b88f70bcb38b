"""The kinematic bicycle model, its Jacobians and its discretisation (paper §IV-A, docs/modelling.md#mpc).

State ``X = [x, y, v, phi]`` (position, speed, heading), control
``U = [a, delta]`` (acceleration, front-wheel steering angle). With the slip
angle ``beta = arctan(l_r / (l_f + l_r) * tan(delta))``::

    x'   = v cos(phi + beta)
    y'   = v sin(phi + beta)
    v'   = a
    phi' = v sin(beta) / l_r

This is exactly the model highway-env integrates in ``Vehicle.step`` (with
``l_f = l_r = LENGTH / 2 = 2.5 m``), so one explicit-Euler step
:func:`step` reproduces highway-env's own integration.

Every function is vectorised: ``X`` may be ``(4,)`` or ``(..., 4)`` and ``U``
``(2,)`` or ``(..., 2)``; a whole horizon is linearised in one call, without a
Python loop over the steps. numpy only (math layer).
"""

from __future__ import annotations

import numpy as np

L_F = 2.5
"""Distance from the centre of gravity to the front axle [m] (highway-env: LENGTH / 2)."""
L_R = 2.5
"""Distance from the centre of gravity to the rear axle [m] (highway-env: LENGTH / 2)."""
NX, NU = 4, 2
"""Sizes of the state and the control."""
G = 9.81
"""Gravitational acceleration [m/s^2]: the bounds on acceleration are fractions of it (0.5 g)."""


def slip_angle(delta, l_f: float = L_F, l_r: float = L_R):
    """``beta = arctan(l_r / (l_f + l_r) * tan(delta))`` [rad]."""
    return np.arctan(l_r / (l_f + l_r) * np.tan(delta))


def dbeta_ddelta(delta, l_f: float = L_F, l_r: float = L_R):
    """``d beta / d delta = l_r L / (L^2 cos^2 delta + l_r^2 sin^2 delta)``, ``L = l_f + l_r``."""
    wheelbase = l_f + l_r
    return l_r * wheelbase / (wheelbase**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)


def f(X, U, l_f: float = L_F, l_r: float = L_R) -> np.ndarray:
    """Time derivative ``X' = f(X, U)`` of the kinematic bicycle model.

    Parameters
    ----------
    X : array_like, shape (..., 4)
        States ``[x, y, v, phi]``.
    U : array_like, shape (..., 2)
        Controls ``[a, delta]``.

    Returns
    -------
    np.ndarray, shape broadcast of (..., 4)
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    v, phi = X[..., 2], X[..., 3]
    a, delta = U[..., 0], U[..., 1]
    beta = slip_angle(delta, l_f, l_r)
    out = np.empty(np.broadcast_shapes(X.shape[:-1], U.shape[:-1]) + (NX,))
    out[..., 0] = v * np.cos(phi + beta)
    out[..., 1] = v * np.sin(phi + beta)
    out[..., 2] = a
    out[..., 3] = v * np.sin(beta) / l_r
    return out


def step(X, U, dt: float, l_f: float = L_F, l_r: float = L_R) -> np.ndarray:
    """One explicit-Euler step ``X + f(X, U) dt`` (highway-env's ``Vehicle.step``)."""
    return np.asarray(X, dtype=float) + f(X, U, l_f, l_r) * dt


def rollout(x0, controls, dt: float, l_f: float = L_F, l_r: float = L_R) -> np.ndarray:
    """States ``X_1 .. X_N`` (shape ``(N, 4)``) from ``x0`` under ``controls`` (shape ``(N, 2)``)."""
    controls = np.asarray(controls, dtype=float)
    out = np.empty((len(controls), NX))
    x = np.asarray(x0, dtype=float)
    for k, u in enumerate(controls):  # sequential by nature: each step needs the previous state
        x = step(x, u, dt, l_f, l_r)
        out[k] = x
    return out


JACOBIAN_ENTRIES = (("A", 0, 2), ("A", 0, 3), ("A", 1, 2), ("A", 1, 3), ("A", 3, 2),
                    ("B", 0, 1), ("B", 1, 1), ("B", 2, 0), ("B", 3, 1))
"""Where the entries returned by :func:`jacobian_entries` sit in A and B (all others are 0)."""


def jacobian_entries(X, U=None, l_f: float = L_F, l_r: float = L_R) -> np.ndarray:
    """The entries of A and B that can be non-zero, in the order of :data:`JACOBIAN_ENTRIES`.

    ``U=None`` means zero steering (the MPC's reference control), where
    ``beta = 0`` and ``beta' = l_r / (l_f + l_r)``: fewer operations, same values.

    Returns
    -------
    np.ndarray, shape (..., 9)
    """
    X = np.asarray(X, dtype=float)
    v, phi = X[..., 2], X[..., 3]
    if U is None:
        shape = X.shape[:-1]
        beta, db, sin_b, cos_b = 0.0, l_r / (l_f + l_r), 0.0, 1.0
    else:
        U = np.asarray(U, dtype=float)
        shape = np.broadcast_shapes(X.shape[:-1], U.shape[:-1])
        delta = U[..., 1]
        beta = slip_angle(delta, l_f, l_r)
        db = dbeta_ddelta(delta, l_f, l_r)
        sin_b, cos_b = np.sin(beta), np.cos(beta)
    c, s = np.cos(phi + beta), np.sin(phi + beta)
    vc, vs = v * c, v * s
    out = np.empty(shape + (len(JACOBIAN_ENTRIES),))
    out[..., 0] = c  # dx'/dv
    out[..., 1] = -vs  # dx'/dphi
    out[..., 2] = s  # dy'/dv
    out[..., 3] = vc  # dy'/dphi
    out[..., 4] = sin_b / l_r  # dphi'/dv
    out[..., 5] = -vs * db  # dx'/ddelta
    out[..., 6] = vc * db  # dy'/ddelta
    out[..., 7] = 1.0  # dv'/da
    out[..., 8] = v * cos_b * db / l_r  # dphi'/ddelta
    return out


def jacobians(X, U, l_f: float = L_F, l_r: float = L_R) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians ``A = df/dX`` and ``B = df/dU`` at ``(X, U)``.

    With ``c = cos(phi + beta)``, ``s = sin(phi + beta)`` and
    ``beta' = d beta / d delta``::

        A = [[0, 0, c, -v s],          B = [[0, -v s beta'],
             [0, 0, s,  v c],               [0,  v c beta'],
             [0, 0, 0,  0  ],               [1,  0        ],
             [0, 0, sin(beta)/l_r, 0]]      [0,  v cos(beta) beta' / l_r]]

    Returns
    -------
    A : np.ndarray, shape (..., 4, 4)
    B : np.ndarray, shape (..., 4, 2)
    """
    entries = jacobian_entries(X, U, l_f, l_r)
    shape = entries.shape[:-1]
    A = np.zeros(shape + (NX, NX))
    B = np.zeros(shape + (NX, NU))
    for n, (which, i, j) in enumerate(JACOBIAN_ENTRIES):  # 9 entries, not a loop over the horizon
        (A if which == "A" else B)[..., i, j] = entries[..., n]
    return A, B


def discretise(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward-Euler discretisation ``A_k = I + A dt``, ``B_k = B dt`` (paper eq. after (9))."""
    A = np.asarray(A, dtype=float)
    return np.eye(A.shape[-1]) + A * dt, np.asarray(B, dtype=float) * dt


def linearise(X_ref, U_ref, dt: float, l_f: float = L_F, l_r: float = L_R):
    """Affine discrete model about a reference, for every step of a horizon at once.

    ``X_{k+1} ~= A_k X_k + B_k U_k + c_k`` with
    ``c_k = X_ref_k + f(X_ref_k, U_ref_k) dt - A_k X_ref_k - B_k U_ref_k``, i.e.
    the paper's error dynamics ``e_X(k+1) = A_k e_X(k) + B_k e_U(k)`` written for
    the states themselves (the affine term keeps the model exact on the reference).

    Parameters
    ----------
    X_ref : array_like, shape (N, 4)
    U_ref : array_like, shape (N, 2)

    Returns
    -------
    Ak : (N, 4, 4), Bk : (N, 4, 2), ck : (N, 4)
    """
    X_ref = np.asarray(X_ref, dtype=float)
    U_ref = np.asarray(U_ref, dtype=float)
    if X_ref.ndim != 2 or X_ref.shape[1] != NX:
        raise ValueError(f"X_ref has shape {X_ref.shape}, expected (N, {NX})")
    if U_ref.shape != (X_ref.shape[0], NU):
        raise ValueError(f"U_ref has shape {U_ref.shape}, expected ({X_ref.shape[0]}, {NU})")
    A, B = jacobians(X_ref, U_ref, l_f, l_r)
    Ak, Bk = discretise(A, B, dt)
    # c_k = X_ref + dt f - A_k X_ref - B_k U_ref = dt (f - A X_ref - B U_ref); by hand, row by row:
    # the v cos / v sin / a / v sin(beta)/l_r terms cancel, leaving the heading and steering terms.
    phi, delta = X_ref[:, 3], U_ref[:, 1]
    ck = np.zeros_like(X_ref)
    ck[:, 0] = -A[:, 0, 3] * phi - B[:, 0, 1] * delta
    ck[:, 1] = -A[:, 1, 3] * phi - B[:, 1, 1] * delta
    ck[:, 3] = -B[:, 3, 1] * delta
    return Ak, Bk, ck * dt


def paper_B(X, U, l_f: float = L_F, l_r: float = L_R) -> np.ndarray:
    """The input Jacobian B exactly as printed in the paper (eq. (6)), typos included.

    Kept for lesson 03, which compares it with finite differences: the printed
    denominator ``L^2 cos^2 delta + l_r tan^2 delta`` should read
    ``L^2 cos^2 delta + l_r^2 sin^2 delta``, the second row's sign is wrong
    (``d/d delta v sin(phi + beta) = + v cos(phi + beta) beta'``) and the last row
    divides by ``l`` where the model (and highway-env) uses ``l_r``.
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    v, phi, delta = X[..., 2], X[..., 3], U[..., 1]
    wheelbase = l_f + l_r
    beta = slip_angle(delta, l_f, l_r)
    den = wheelbase**2 * np.cos(delta) ** 2 + l_r * np.tan(delta) ** 2
    g = l_r * wheelbase / den
    B = np.zeros(np.broadcast_shapes(X.shape[:-1], U.shape[:-1]) + (NX, NU))
    B[..., 0, 1] = -v * np.sin(phi + beta) * g
    B[..., 1, 1] = -v * np.cos(phi + beta) * g
    B[..., 2, 0] = 1.0
    B[..., 3, 1] = v / wheelbase * np.cos(beta) * g
    return B
