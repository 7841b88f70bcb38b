"""Frenet-frame trajectory pieces of the Lattice planner (Werling et al., ICRA 2010), vectorised over candidates.

* :func:`quartic_longitudinal`: velocity keeping, ``s(t)`` from ``(s0, v0, a0)`` to ``(v_T, 0)``;
* :func:`quintic_lateral`: a lane change, ``d(t)`` from ``(d0, d0', d0'')`` to ``(d_T, 0, 0)``;
* :func:`ramp_centre`: the lateral offset of the ramp's centre line along the road.
"""

from __future__ import annotations

import numpy as np


def quartic_longitudinal(s0: float, v0: float, a0: float, end_times: np.ndarray, end_speeds: np.ndarray,
                         t: np.ndarray, hold: float = 0.0) -> tuple[np.ndarray, ...]:
    """Werling's velocity keeping: quartic ``s(t)`` from ``(s0, v0, a0)`` to ``(v_T, a=0)`` at ``T``.

    After ``T`` the speed ``v_T`` is held. ``end_times`` and ``end_speeds`` are
    paired arrays of shape ``(n,)``; returns ``s, v, a, jerk`` of shape ``(n, len(t))``.
    With ``s = s0 + v0 t + a0 t^2 / 2 + c3 t^3 + c4 t^4`` the end conditions give
    ``c4 = (v0 + a0 T / 2 - v_T) / (2 T^3)`` and ``c3 = -(a0 + 12 c4 T^2) / (6 T)``.
    With ``hold > 0`` the speed ``v0`` is first kept for ``hold`` seconds (what
    the decision ``LEFT`` asks of the MPC) and the quartic starts from there with
    ``a = 0``; ``T`` then counts from the start of the quartic.
    """
    t = np.asarray(t, dtype=float)
    if hold > 0:
        s, v, a, jerk = quartic_longitudinal(s0 + v0 * hold, v0, 0.0, end_times, end_speeds,
                                             np.maximum(t - hold, 0.0))
        before = t[None, :] < hold
        return (np.where(before, s0 + v0 * t[None, :], s), np.where(before, v0, v),
                np.where(before, 0.0, a), np.where(before, 0.0, jerk))
    T = np.asarray(end_times, dtype=float)[:, None]
    vT = np.asarray(end_speeds, dtype=float)[:, None]
    c4 = (v0 + a0 * T / 2 - vT) / (2 * T**3)
    c3 = -(a0 + 12 * c4 * T**2) / (6 * T)
    tt = np.minimum(t[None, :], T)
    s = s0 + v0 * tt + a0 * tt**2 / 2 + c3 * tt**3 + c4 * tt**4
    v = v0 + a0 * tt + 3 * c3 * tt**2 + 4 * c4 * tt**3
    a = a0 + 6 * c3 * tt + 12 * c4 * tt**2
    jerk = 6 * c3 + 24 * c4 * tt
    after = t[None, :] > T
    s = s + np.where(after, vT * (t[None, :] - T), 0.0)
    return s, np.where(after, vT, v), np.where(after, 0.0, a), np.where(after, 0.0, jerk)


def quintic_lateral(d0: np.ndarray, d1: np.ndarray, d2: np.ndarray, d_end: float, durations: np.ndarray,
                    tau: np.ndarray) -> tuple[np.ndarray, ...]:
    """Quintic ``d(tau)`` from ``(d0, d0', d0'')`` to ``(d_end, 0, 0)`` in ``durations``.

    Arguments are ``(n,)`` arrays; ``tau`` is ``(n, n_t)`` time since the start
    of the manoeuvre (negative: not started, the start state is held; beyond
    the duration: ``d_end`` is held). Returns ``d, d', d'', d'''`` of shape ``(n, n_t)``.
    """
    d0, d1, d2, T = (np.asarray(x, dtype=float) for x in (d0, d1, d2, durations))
    M = np.stack([np.stack([T**3, T**4, T**5], -1),
                  np.stack([3 * T**2, 4 * T**3, 5 * T**4], -1),
                  np.stack([6 * T, 12 * T**2, 20 * T**3], -1)], axis=1)  # (n, 3, 3)
    rhs = np.stack([d_end - d0 - d1 * T - d2 * T**2 / 2, -d1 - d2 * T, -d2], -1)
    c3, c4, c5 = np.linalg.solve(M, rhs[..., None])[..., 0].T
    col = lambda x: x[:, None]  # noqa: E731
    x = np.clip(tau, 0.0, col(T))
    d = col(d0) + col(d1) * x + col(d2) / 2 * x**2 + col(c3) * x**3 + col(c4) * x**4 + col(c5) * x**5
    dd = col(d1) + col(d2) * x + 3 * col(c3) * x**2 + 4 * col(c4) * x**3 + 5 * col(c5) * x**4
    ddd = col(d2) + 6 * col(c3) * x + 12 * col(c4) * x**2 + 20 * col(c5) * x**3
    jerk = 6 * col(c3) + 24 * col(c4) * x + 60 * col(c5) * x**2
    moving = (tau >= 0) & (tau <= col(T))
    done = tau > col(T)
    return (np.where(done, d_end, d), np.where(moving, dd, np.where(done, 0.0, col(d1))),
            np.where(moving, ddd, 0.0), np.where(moving, jerk, 0.0))


def ramp_centre(x: np.ndarray, geometry) -> np.ndarray:
    """``d`` of the ramp / acceleration lane centre line at ``x`` (the road of :mod:`mergelab.sim.env`).

    A straight part at ``w + 2 amp``, a half cosine down to ``w`` ending at
    ``merge_start``, then the acceleration lane at ``w``.
    """
    g = geometry
    w, amp = g.lane_width, g.ramp_amplitude
    x0 = g.ramp_start + g.ramp_straight
    phase = np.clip((np.asarray(x, dtype=float) - x0) / (g.merge_start - x0), 0.0, 1.0)
    return w + amp + amp * np.cos(np.pi * phase)
