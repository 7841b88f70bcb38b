"""Parameters and results of the MPC of :mod:`mergelab.sim.mpc` (paper §IV; docs/modelling.md#mpc)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mergelab.core import dynamics as D
from mergelab.core.checks import check_number
from mergelab.core.dynamics import G


@dataclass
class MPCConfig:
    """Parameters of the MPC (defaults from docs/modelling.md#mpc where it fixes them).

    Attributes
    ----------
    horizon : int
        Prediction horizon ``N`` [steps] (the paper's 10).
    dt : float
        Step of the discrete model [s] (0.1, the simulation step).
    q_x, q_y, q_v, q_phi : float
        Diagonal of the state weight ``Q`` (position along x, y [1/m^2], speed
        [s^2/m^2], heading [1/rad^2]). Not fixed by the paper; chosen so that a
        5 m lane change settles in about 2 s without overshoot.
    p_a, p_delta : float
        Diagonal of the control weight ``P`` (acceleration, steering).
    a_max : float
        Bound ``|a| <= a_max`` [m/s^2] (0.5 g).
    delta_max : float
        Bound ``|delta| <= delta_max`` [rad] (pi/8).
    l_f, l_r : float
        Axle distances of the bicycle model [m] (highway-env: 2.5, 2.5).
    eps_abs, eps_rel, max_iter, polish, check_termination, rho, adaptive_rho_interval : OSQP settings.
        ``eps`` of 1e-4 keeps the objective within 1e-3 (relative) of an exact
        solution (tested), ``max_iter`` bounds the worst case. The initial step size ``rho``
        of 0.3 is near the one OSQP adapts to on these QPs: over a closed-loop drive it takes
        fewer iterations and re-factorisations than 0.1, and its controls lie closer to the
        exact solution's.
    fallback_brake : float
        Deceleration of the fallback control [m/s^2] (within ``a_max``).
    fallback_lookahead : float
        Lane-holding fallback: it aims at the lane centre this many seconds ahead [s].
    fallback_heading_time : float
        Lane-holding fallback: time constant of its heading correction [s].
    reuse_solutions : bool
        When a QP comes again with the same initial state and reference (bit for bit), return
        the solution found the first time instead of solving it again. A decision's
        :meth:`MPC.predict` (by the shield, then for the cost term ``c_r``) and the first
        :meth:`MPC.execute` of that decision pose the same QP from the same state; a second
        solve, warm-started at the first answer, would move it only within the solver's
        tolerance. The memory holds the last few solutions and is cleared with the warm start.
    """

    horizon: int = 10
    dt: float = 0.1
    q_x: float = 1.0
    q_y: float = 1.0
    q_v: float = 1.0
    q_phi: float = 10.0
    p_a: float = 1.0
    p_delta: float = 100.0
    a_max: float = 0.5 * G
    delta_max: float = math.pi / 8
    l_f: float = D.L_F
    l_r: float = D.L_R
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000
    polish: bool = False
    check_termination: int = 5
    rho: float = 0.3
    adaptive_rho_interval: int = 25
    fallback_brake: float = 0.5 * G
    fallback_lookahead: float = 1.0
    fallback_heading_time: float = 0.5
    reuse_solutions: bool = True

    def __post_init__(self) -> None:
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"horizon={self.horizon!r}: expected an integer >= 1")
        self.horizon = int(self.horizon)
        for name in ("dt", "a_max", "delta_max", "l_f", "l_r", "eps_abs", "eps_rel", "rho",
                     "fallback_lookahead", "fallback_heading_time"):
            check_number(name, getattr(self, name), 0, open_low=True)
        for name in ("q_x", "q_y", "q_v", "q_phi", "p_a", "p_delta"):
            check_number(name, getattr(self, name), 0, expected="a finite weight >= 0")
        if self.p_a <= 0 or self.p_delta <= 0:
            raise ValueError(f"p_a={self.p_a!r}, p_delta={self.p_delta!r}: control weights must be > 0 "
                             "(they keep the QP strictly convex)")
        if not 0 <= self.fallback_brake <= self.a_max:
            raise ValueError(f"fallback_brake={self.fallback_brake!r}: expected a value in [0, a_max={self.a_max}]")
        if self.delta_max >= math.pi / 2:
            raise ValueError(f"delta_max={self.delta_max!r}: expected a steering bound below pi/2")
        if not isinstance(self.reuse_solutions, (bool, np.bool_)):
            raise ValueError(f"reuse_solutions={self.reuse_solutions!r}: expected True or False")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ValueError(f"max_iter={self.max_iter!r}: expected an integer >= 1")

    @property
    def Q(self) -> np.ndarray:
        """State weight ``diag(q_x, q_y, q_v, q_phi)``."""
        return np.diag([self.q_x, self.q_y, self.q_v, self.q_phi])

    @property
    def P(self) -> np.ndarray:
        """Control weight ``diag(p_a, p_delta)``."""
        return np.diag([self.p_a, self.p_delta])

    @property
    def u_max(self) -> np.ndarray:
        """Control bounds ``[a_max, delta_max]``."""
        return np.array([self.a_max, self.delta_max])


@dataclass
class MPCSolution:
    """Result of one QP solve.

    Attributes
    ----------
    states : (N, 4) predicted states at ``dt .. N dt`` (the linear model's).
    controls : (N, 2) controls ``U_0 .. U_{N-1}``.
    solved : whether OSQP reported "solved".
    status : OSQP's status string (or ``"error: ..."``).
    objective : the QP objective (with its constant term), ``nan`` when not solved.
    iterations : OSQP iterations.
    """

    states: np.ndarray
    controls: np.ndarray
    solved: bool
    status: str
    objective: float = float("nan")
    iterations: int = 0
    fallback: bool = field(default=False)
