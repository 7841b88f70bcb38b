"""Linear time-varying MPC of the kinematic bicycle model on OSQP (paper §IV, Alg. 1; docs/modelling.md#mpc).

The same :class:`MPC` object is used twice, as in the paper:

* :meth:`MPC.predict` pre-executes a candidate decision: the decision's target
  lane and reference speed give a reference, the QP is solved and its predicted
  states (N x 4, rows at ``dt .. N dt``) are returned; the vehicle is untouched.
  The shield and the cost term ``c_r`` read these.
* :meth:`MPC.execute` is the ego's low-level controller, called at every
  simulation step: the first control of the same QP, toward the vehicle's
  ``target_lane_index`` and ``target_speed`` (set from the decision by
  :class:`mergelab.sim.vehicles.EgoVehicle` with the same functions of
  :mod:`mergelab.core.actions`, so predict and execute agree).

The QP, for horizon ``N`` and the reference ``X_r(1..N)`` (centre line of the
target lane, ``s_r(k) = s_r(k-1) + v_r dt``, heading of the lane, speed ``v_r``,
reference control 0), in the paper's error variables ``e_k = X_k - Xbar_k``
about the nominal trajectory ``Xbar = [x0, X_r(1), .., X_r(N)]``::

    min  sum_{k=1..N} e_k' Q e_k + sum_{k=0..N-1} u_k' P u_k
    s.t. e_0 = 0,  e_{k+1} = A_k e_k + B_k u_k + d_k,  |a_k| <= a_max,  |delta_k| <= delta_max

with ``(A_k, B_k)`` the bicycle model linearised about ``Xbar_k`` and
discretised (:mod:`mergelab.core.dynamics`, vectorised over the horizon) and
``d_k = Xbar_k + f(Xbar_k, 0) dt - Xbar_{k+1}`` what the reference itself fails
to follow the model. Errors and controls are all variables (the sparse
formulation): the constraint matrix keeps one sparsity pattern, ``q = 0``
never changes, so OSQP is set up once per object and every call only
``update``s ``l``, ``u`` and ``Ax`` and warm-starts from the previous solution.

When OSQP does not report "solved" (or anything raises), the controller returns
a defined fallback instead: brake at ``fallback_brake`` (never below zero
speed) and steer to hold the current lane; :attr:`MPC.fallback_count` counts
these events and :attr:`MPC.last_status` says what happened.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.optimize import lsq_linear

from mergelab.core import actions as A
from mergelab.core import dynamics as D
from mergelab.sim.mpc_config import G, MPCConfig, MPCSolution  # noqa: F401 - the MPC's public names
from mergelab.sim.reference import (  # noqa: F401
    lane_centre,
    next_lane_index,
    reference_states,
    wrap_angle,
)

_OSQP_SOLVED = osqp.SolverStatus.OSQP_SOLVED
_TWO_PI = 2 * np.pi
_REUSE_MEMORY = 8
"""Solutions kept for ``MPCConfig.reuse_solutions`` (a decision poses at most a handful of QPs)."""


# --- the controller -------------------------------------------------------------------

class MPC:
    """LTV-MPC on one OSQP problem, set up once, updated and warm-started on every call.

    Parameters
    ----------
    config : MPCConfig, optional
        Defaults to ``MPCConfig()``.

    Attributes
    ----------
    fallback_count : int
        How many calls of :meth:`predict` / :meth:`execute` returned the fallback.
    solve_count : int
        How many QPs were solved (attempted); a reused solution is not counted.
    last_status : str
        Status of the latest solve ("solved", OSQP's status, or "error: ...").
    last_solution : MPCSolution | None
        The latest solution (predicted states, controls, status).
    """

    def __init__(self, config: MPCConfig | None = None) -> None:
        self.config = config if config is not None else MPCConfig()
        if not isinstance(self.config, MPCConfig):
            raise ValueError(f"config={config!r}: expected an MPCConfig or None")
        self.fallback_count = 0
        self.solve_count = 0
        self.last_status = "not run"
        self.last_solution: MPCSolution | None = None
        self._vehicle = None  # weak reference to the vehicle of the latest call
        self._solutions: dict[bytes, MPCSolution] = {}  # reuse_solutions: QP inputs -> solution
        self._next_lanes = weakref.WeakKeyDictionary()  # road network -> {lane index: next lane index}
        self._build()

    def __getstate__(self) -> dict:
        """Copy and pickle by configuration: the OSQP workspace cannot be copied, it is set up anew.

        This is what lets ``copy.deepcopy(env)`` branch an episode (the copy's MPC
        starts without a warm start, like a new episode).
        """
        return {"config": self.config, "fallback_count": self.fallback_count,
                "solve_count": self.solve_count, "last_status": self.last_status}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["config"])
        self.fallback_count = state["fallback_count"]
        self.solve_count = state["solve_count"]
        self.last_status = state["last_status"]

    def reset(self) -> None:
        """Forget the warm start and the adapted step size ``rho``.

        Called automatically when :meth:`predict` / :meth:`execute` see a new
        vehicle (a new episode), so that an episode replayed with the same seed
        and decisions gives the same controls (to floating-point rounding, 1e-15:
        OSQP keeps a little internal state that a reset does not clear).
        """
        self._solver.warm_start(x=np.zeros(self.n_var), y=np.zeros(self.n_con))
        self._solver.update_settings(rho=self.config.rho)
        self._solutions.clear()

    def _follow(self, vehicle) -> None:
        if self._vehicle is None or self._vehicle() is not vehicle:
            self.reset()
            try:
                self._vehicle = weakref.ref(vehicle)
            except TypeError:  # an object without weak references: reset every call
                self._vehicle = None

    # -- QP layout: z = [X_0 .. X_N, U_0 .. U_{N-1}] ------------------------------------
    def _build(self) -> None:
        cfg = self.config
        N, nx, nu = cfg.horizon, D.NX, D.NU
        self.n_x = nx * (N + 1)
        self.n_var = self.n_x + nu * N
        n_eq = nx * (N + 1)
        self.n_con = n_eq + nu * N

        # Cost 1/2 z' H z + q' z: H = 2 blkdiag(0, Q, .., Q, P, .., P).
        self._q_diag = np.diag(cfg.Q).copy()
        self._box = np.tile(cfg.u_max, N)
        h = np.concatenate([np.zeros(nx), np.tile(self._q_diag, N), np.tile(np.diag(cfg.P), N)])
        H = sp.diags(2.0 * h, format="csc")

        # Constraint matrix pattern. The entries of A_k, B_k that can be non-zero are
        # structural even where a value happens to be 0 (e.g. sin(phi) on a straight
        # lane), so the pattern never changes between updates.
        a_pat = np.array([(0, 0), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (3, 2), (3, 3)])
        b_pat = np.array([(0, 1), (1, 1), (2, 0), (3, 1)])
        # Where dynamics.jacobian_entries' values go in the A_k / B_k patterns (-1: the identity).
        where = {(w, i, j): n for n, (w, i, j) in enumerate(D.JACOBIAN_ENTRIES)}
        self._a_src = np.array([where.get(("A", i, j), -1) for i, j in a_pat])
        self._b_src = np.array([where[("B", i, j)] for i, j in b_pat])
        self._a_eye = (self._a_src < 0).astype(float)
        k = np.arange(N)[:, None]
        rows_fixed = np.concatenate([np.arange(n_eq), n_eq + np.arange(nu * N)])
        cols_fixed = np.concatenate([np.arange(n_eq), self.n_x + np.arange(nu * N)])
        rows_a = (nx * (k + 1) + a_pat[:, 0]).ravel()
        cols_a = (nx * k + a_pat[:, 1]).ravel()
        rows_b = (nx * (k + 1) + b_pat[:, 0]).ravel()
        cols_b = (self.n_x + nu * k + b_pat[:, 1]).ravel()
        rows = np.concatenate([rows_fixed, rows_a, rows_b])
        cols = np.concatenate([cols_fixed, cols_a, cols_b])
        self._a_pat, self._b_pat = a_pat, b_pat
        self._n_fixed = len(rows_fixed)
        # Find where each of our entries lands in OSQP's CSC data array.
        tag = sp.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)),
                            shape=(self.n_con, self.n_var))
        tag.sort_indices()
        self._csc_order = tag.data.astype(int) - 1
        self._coo = np.ones(len(rows))
        # Initial values: the model linearised at standstill on a lane of heading 0.
        self._A_indices, self._A_indptr, self._H = tag.indices.copy(), tag.indptr.copy(), H
        Amat = sp.csc_matrix((self._constraint_data(D.jacobian_entries(np.zeros((N, nx)))),
                              tag.indices, tag.indptr), shape=tag.shape)
        l, u = self._bounds(np.zeros((N, nx)))
        self._solver = osqp.OSQP()
        # q = 0: the cost is on the errors themselves, so it never needs an update.
        self._solver.setup(H, np.zeros(self.n_var), Amat, l, u, verbose=False,
                           eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=int(cfg.max_iter),
                           polishing=cfg.polish, warm_starting=True,
                           check_termination=cfg.check_termination, rho=cfg.rho,
                           adaptive_rho_interval=cfg.adaptive_rho_interval)
        # The C workspace itself: solve() updates and solves through it directly (the Python
        # wrapper's bookkeeping for derivatives costs more than the update of the vectors).
        self._osqp = self._solver._solver
        self._l, self._u = l.copy(), u.copy()  # bounds, rewritten in place by solve()
        self._n_eq = n_eq
        self._fast_layout(tag)
        self.reset()  # the very first episode starts from the same solver state as any later one

    def _fast_layout(self, tag) -> None:
        """Index arrays of :meth:`_solve_data`: where each varying value lands in the CSC data."""
        N, nx = self.config.horizon, D.NX
        n_a, n_b = N * len(self._a_src), N * len(self._b_src)
        where = np.empty(len(self._coo), dtype=int)  # position in the CSC data of each COO entry
        where[self._csc_order] = np.arange(len(self._csc_order))
        a_pos = where[self._n_fixed:self._n_fixed + n_a].reshape(N, -1)
        b_pos = where[self._n_fixed + n_a:self._n_fixed + n_a + n_b].reshape(N, -1)
        src = {(w, i, j): n for n, (w, i, j) in enumerate(D.JACOBIAN_ENTRIES)}
        # the entries that vary with the nominal trajectory (zero steering): A's c, -v s, s, v c and
        # B's -v s beta', v c beta', v beta' / l_r; the rest of the data is constant
        a_var = [("A", 0, 2), ("A", 0, 3), ("A", 1, 2), ("A", 1, 3)]
        b_var = [("B", 0, 1), ("B", 1, 1), ("B", 3, 1)]
        a_col = {int(s_): k for k, s_ in enumerate(self._a_src)}
        b_col = {int(s_): k for k, s_ in enumerate(self._b_src)}
        self._pos_a = a_pos[:, [a_col[src[e]] for e in a_var]].ravel()
        self._pos_b = b_pos[:, [b_col[src[e]] for e in b_var]].ravel()
        self._nominal = np.empty((N + 1, nx))
        self._wa, self._wb = np.empty((N, 4)), np.empty((N, 3))
        self._data = self._constraint_data(D.jacobian_entries(np.zeros((N, nx)))).copy()

    def _solve_data(self, x0: np.ndarray, ref_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals ``d_k`` ``(N, 4)`` and the constraint matrix's CSC data, as :meth:`_linearise`
        and :meth:`_constraint_data` compute them (same operations, same bits), with the constant
        entries written once and only the varying ones recomputed, into preallocated arrays."""
        cfg = self.config
        dt, l_r = cfg.dt, cfg.l_r
        db = l_r / (cfg.l_f + l_r)  # d beta / d delta at zero steering
        nominal, wa, wb = self._nominal, self._wa, self._wb
        nominal[0] = x0
        nominal[1:] = ref_states
        v, phi = nominal[:-1, 2], nominal[:-1, 3] + 0.0
        c, nvs, s, vc = wa[:, 0], wa[:, 1], wa[:, 2], wa[:, 3]
        np.cos(phi, out=c)
        np.sin(phi, out=s)
        np.multiply(v, c, out=vc)
        np.multiply(v, s, out=nvs)
        np.negative(nvs, out=nvs)  # -v sin(phi)
        np.multiply(nvs, db, out=wb[:, 0])
        np.multiply(vc, db, out=wb[:, 1])
        np.multiply(v, db, out=wb[:, 2])
        wb[:, 2] /= l_r
        dk = nominal[:-1] - nominal[1:]
        dk[:, 0] += dt * vc
        dk[:, 1] -= dt * nvs
        a = dt * wa
        a += 0.0
        data = self._data
        data[self._pos_a] = np.negative(a, out=a).ravel()
        wb *= -dt
        data[self._pos_b] = wb.ravel()
        return dk, data

    def _constraint_data(self, entries: np.ndarray) -> np.ndarray:
        """CSC data of the constraint matrix from the Jacobian entries ``(N, 9)``.

        Rows ``e_{k+1} - A_k e_k - B_k u_k`` with ``A_k = I + A dt``, ``B_k = B dt``.
        """
        dt = self.config.dt
        a = -(self._a_eye + dt * entries[:, np.maximum(self._a_src, 0)] * (1.0 - self._a_eye))
        b = -dt * entries[:, self._b_src]
        self._coo[self._n_fixed:] = np.concatenate([a.ravel(), b.ravel()])
        return self._coo[self._csc_order]

    def _bounds(self, dk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        eq = np.concatenate([np.zeros(D.NX), dk.ravel()])  # e_0 = 0, then the model's residuals
        return np.concatenate([eq, -self._box]), np.concatenate([eq, self._box])

    # -- pure array-level methods ---------------------------------------------------------
    def linearisation(self, x0, ref_states) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Error dynamics ``e_{k+1} = A_k e_k + B_k u_k + d_k`` for k = 0..N-1.

        The nominal trajectory is ``Xbar_0 = x0``, ``Xbar_k = X_r(k)`` for k >= 1,
        with control 0 (reference steering 0); ``e_k = X_k - Xbar_k``.
        ``(A_k, B_k)`` is the bicycle model linearised about ``Xbar_k`` and
        discretised, and ``d_k = Xbar_k + f(Xbar_k, 0) dt - Xbar_{k+1}`` is by how
        much the reference itself fails to follow the model (0 on a straight lane
        at constant speed; on a curve, the heading change the MPC must steer for).

        Returns
        -------
        Ak : (N, 4, 4), Bk : (N, 4, 2), dk : (N, 4)
        """
        x0, ref_states = self._check(x0, ref_states)
        entries, dk = self._linearise(x0, ref_states)
        cfg = self.config
        A, B = D.jacobians(np.vstack([x0, ref_states[:-1]]), np.zeros((cfg.horizon, D.NU)), cfg.l_f, cfg.l_r)
        Ak, Bk = D.discretise(A, B, cfg.dt)
        return Ak, Bk, dk

    def _linearise(self, x0: np.ndarray, ref_states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Jacobian entries about the nominal trajectory, and the residuals ``d_k`` (vectorised)."""
        cfg = self.config
        nominal = np.vstack([x0, ref_states])
        entries = D.jacobian_entries(nominal[:-1], None, cfg.l_f, cfg.l_r)
        dk = nominal[:-1] - nominal[1:]
        # f(Xbar, 0) = [v cos(phi), v sin(phi), 0, 0] = [dy'/dphi, -dx'/dphi, 0, 0] of the entries.
        dk[:, 0] += cfg.dt * entries[:, 3]
        dk[:, 1] -= cfg.dt * entries[:, 1]
        return entries, dk

    def _check(self, x0, ref_states) -> tuple[np.ndarray, np.ndarray]:
        N = self.config.horizon
        x0 = np.asarray(x0, dtype=float)
        ref_states = np.asarray(ref_states, dtype=float)
        if x0.shape != (D.NX,):
            raise ValueError(f"x0 has shape {x0.shape}, expected ({D.NX},) = [x, y, v, phi]")
        if ref_states.shape != (N, D.NX):
            raise ValueError(f"ref_states has shape {ref_states.shape}, expected ({N}, {D.NX})")
        # The heading of x0 is taken within pi of the reference's (no jump at +-pi).
        # (wrap_angle's arithmetic on Python floats: the same remainder as numpy's, bit for bit)
        x0 = x0.copy()
        phi_r = ref_states[0, 3]
        x0[3] = phi_r + ((float(x0[3] - phi_r) + math.pi) % _TWO_PI - math.pi)
        return x0, ref_states

    def solve(self, x0, ref_states) -> MPCSolution:
        """Solve the QP for the initial state ``x0`` and the reference ``X_r(1..N)``.

        The variables are the errors ``e_0 .. e_N`` about the nominal trajectory
        (:meth:`linearisation`) and the controls ``u_0 .. u_{N-1}``: the paper's
        error formulation, in OSQP's sparse form. Only ``l``, ``u`` (the residuals
        ``d_k``) and ``Ax`` (``A_k``, ``B_k``) change between calls.
        Never raises on a solver failure: the returned solution then has
        ``solved=False`` and the status (states and controls may be NaN).

        Parameters
        ----------
        x0 : array_like, shape (4,)
            Current state ``[x, y, v, phi]``.
        ref_states : array_like, shape (N, 4)
            Reference states at ``dt .. N dt``.

        Returns
        -------
        MPCSolution
        """
        x0, ref_states = self._check(x0, ref_states)
        N = self.config.horizon
        if self.config.reuse_solutions:
            key = x0.tobytes() + ref_states.tobytes()
            known = self._solutions.get(key)
            if known is not None:
                self.last_status, self.last_solution = known.status, known
                return known
        self.solve_count += 1
        try:
            dk, data = self._solve_data(x0, ref_states)
            l, u, ws = self._l, self._u, self._osqp
            l[D.NX:self._n_eq] = u[D.NX:self._n_eq] = dk.ravel()  # e_0 = 0, then the residuals
            ws.update_data_vec(q=None, l=l, u=u)
            ws.update_data_mat(P_x=None, P_i=None, A_x=data, A_i=None)
            ws.solve()
            info, x = ws.info, ws.solution.x
            solved = info.status_val == _OSQP_SOLVED
            status = info.status
            z = np.asarray(x, dtype=float) if x is not None else np.full(self.n_var, np.nan)
            iters = int(info.iter)
            obj = float(info.obj_val)
        except Exception as exc:  # noqa: BLE001 - a failed solve must never reach the environment
            solved, status, z, iters, obj = False, f"error: {exc}", np.full(self.n_var, np.nan), 0, np.nan
        if solved and not np.isfinite(z).all():
            solved, status = False, "non-finite solution"
        self.last_status = status
        sol = MPCSolution(states=ref_states + z[D.NX:self.n_x].reshape(N, D.NX),
                          controls=z[self.n_x:].reshape(N, D.NU),
                          solved=solved, status=status, objective=obj if solved else float("nan"),
                          iterations=iters)
        self.last_solution = sol
        if solved and self.config.reuse_solutions:
            if len(self._solutions) >= _REUSE_MEMORY:
                del self._solutions[next(iter(self._solutions))]  # the oldest
            self._solutions[key] = sol
        return sol

    def qp(self, x0, ref_states) -> dict:
        """The QP of :meth:`solve` in OSQP's form ``min 1/2 z'Pz + q'z, l <= Az <= u``.

        ``z = [e_0 .. e_N, u_0 .. u_{N-1}]``; returns ``{"P", "q", "A", "l", "u"}``
        (``P``, ``A`` as scipy CSC matrices) for the lesson and checks.
        """
        x0, ref_states = self._check(x0, ref_states)
        entries, dk = self._linearise(x0, ref_states)
        l, u = self._bounds(dk)
        A = sp.csc_matrix((self._constraint_data(entries).copy(), self._A_indices, self._A_indptr),
                          shape=(self.n_con, self.n_var))
        return {"P": self._H.copy(), "q": np.zeros(self.n_var), "A": A, "l": l.copy(), "u": u.copy()}

    def objective(self, x0, ref_states, controls) -> float:
        """The QP objective of a control sequence under the linear error model (for checks)."""
        Ak, Bk, dk = self.linearisation(x0, ref_states)
        controls = np.asarray(controls, dtype=float)
        e, cost = np.zeros(D.NX), 0.0
        for k in range(self.config.horizon):
            e = Ak[k] @ e + Bk[k] @ controls[k] + dk[k]
            cost += float(np.sum(self._q_diag * e**2) + np.sum(np.diag(self.config.P) * controls[k] ** 2))
        return cost

    def solve_dense(self, x0, ref_states) -> MPCSolution:
        """The same QP, condensed to the controls and solved by scipy (``lsq_linear``).

        Eliminating the errors, ``E = Gamma U + w`` (``w``: the errors with U = 0)
        and the problem is a bounded linear least-squares problem
        ``min ||M U - b||^2, |U| <= u_max``, ``M = [Q^1/2 Gamma; P^1/2]``,
        ``b = [-Q^1/2 w; 0]``. A reference for the tests, the lesson and the
        benchmark (exact active set, slower than OSQP).
        """
        cfg, N, nx, nu = self.config, self.config.horizon, D.NX, D.NU
        Ak, Bk, dk = self.linearisation(x0, ref_states)
        Gamma = np.zeros((N * nx, N * nu))
        free = np.zeros(N * nx)
        e = np.zeros(nx)
        for k in range(N):  # row block k: e_{k+1}
            e = Ak[k] @ e + dk[k]
            free[k * nx:(k + 1) * nx] = e
            if k:
                Gamma[k * nx:(k + 1) * nx, :k * nu] = Ak[k] @ Gamma[(k - 1) * nx:k * nx, :k * nu]
            Gamma[k * nx:(k + 1) * nx, k * nu:(k + 1) * nu] = Bk[k]
        sq = np.sqrt(np.tile(self._q_diag, N))
        M = np.vstack([sq[:, None] * Gamma, np.diag(np.sqrt(np.tile(np.diag(cfg.P), N)))])
        b = np.concatenate([-sq * free, np.zeros(N * nu)])
        res = lsq_linear(M, b, bounds=(-self._box, self._box), method="bvls", tol=1e-12)
        _, ref_states = self._check(x0, ref_states)
        states = ref_states + (free + Gamma @ res.x).reshape(N, nx)
        return MPCSolution(states=states, controls=res.x.reshape(N, nu), solved=bool(res.success),
                           status=str(res.message), objective=float(2 * res.cost), iterations=int(res.nit))

    def fallback_control(self, x0, lane_heading: float, lateral_offset: float) -> np.ndarray:
        """The defined safe control ``[a, delta]``: brake and hold the lane.

        Brakes at ``fallback_brake`` (no more than stops the vehicle within one
        step) and steers toward the lane centre ``fallback_lookahead`` seconds
        ahead, correcting the heading with time constant ``fallback_heading_time``;
        both within the bounds.
        """
        cfg = self.config
        x0 = np.asarray(x0, dtype=float)
        v, phi = float(x0[2]), float(x0[3])
        a = -min(cfg.fallback_brake, max(v, 0.0) / cfg.dt)
        lookahead = max(abs(v) * cfg.fallback_lookahead, 2 * cfg.l_r)
        phi_des = lane_heading - math.atan2(lateral_offset, lookahead)
        rate = float(wrap_angle(phi_des - phi)) / cfg.fallback_heading_time
        sin_beta = float(np.clip(cfg.l_r * rate / max(abs(v), 1.0), -1.0, 1.0))
        delta = math.atan(math.tan(math.asin(sin_beta)) * (cfg.l_f + cfg.l_r) / cfg.l_r)
        return np.array([a, float(np.clip(delta, -cfg.delta_max, cfg.delta_max))])

    def clip(self, control) -> np.ndarray:
        """A control clipped to the bounds (OSQP meets them only to its tolerance)."""
        return np.clip(np.asarray(control, dtype=float), -self.config.u_max, self.config.u_max)

    # -- highway-env vehicles --------------------------------------------------------------
    def _fallback_for(self, vehicle) -> np.ndarray:
        try:
            lane = vehicle.road.network.get_lane(vehicle.lane_index)
            s, lat = lane.local_coordinates(vehicle.position)
            heading = float(lane.heading_at(s))
        except Exception:  # noqa: BLE001 - no lane: hold the heading
            heading, lat = float(vehicle.heading), 0.0
        return self.fallback_control(_state(vehicle), heading, float(lat))

    def plan(self, vehicle, lane_index, v_r: float) -> MPCSolution:
        """Solve the QP from the vehicle's state toward the centre of ``lane_index`` at speed ``v_r``."""
        self._follow(vehicle)
        network, cfg = vehicle.road.network, self.config
        lane = network.get_lane(lane_index)
        nxt = None
        s0, _ = lane.local_coordinates(vehicle.position)
        if s0 + max(v_r, 0.0) * cfg.dt * cfg.horizon > lane.length:
            nxt_index = self._next_lane_index(network, lane_index)
            nxt = network.get_lane(nxt_index) if nxt_index is not None else None
        ref = reference_states(lane, vehicle.position, v_r, cfg.horizon, cfg.dt, next_lane=nxt, s0=s0)
        return self.solve(_state(vehicle), ref)

    def _next_lane_index(self, network, lane_index):
        """:func:`next_lane_index`, remembered per road network (a network does not change)."""
        known = self._next_lanes.get(network)
        if known is None:
            known = self._next_lanes[network] = {}
        if lane_index not in known:
            known[lane_index] = next_lane_index(network, lane_index)
        return known[lane_index]

    def predict(self, vehicle, action) -> np.ndarray:
        """Predicted states ``(N, 4)`` at ``dt .. N dt`` if ``vehicle`` took the decision ``action``.

        The decision maps to (target lane, ``v_r``) with
        :func:`mergelab.core.actions.target_lane_index` and
        :func:`mergelab.core.actions.reference_speed`, as :class:`~mergelab.sim.vehicles.EgoVehicle`
        does for execution. The vehicle is not changed. On a failed solve the
        fallback control is rolled out with the bicycle model (and counted).

        Parameters
        ----------
        vehicle : highway-env vehicle with ``road``, ``position``, ``speed``,
            ``heading`` and ``target_lane_index`` (or ``lane_index``).
        action : int or str
            A decision (``LEFT=0 .. SLOWER=4`` or its name).
        """
        action = A.as_index(action)
        try:
            current = getattr(vehicle, "target_lane_index", None) or vehicle.lane_index
            lane_index = A.target_lane_index(vehicle.road, current, vehicle.position, action)
            sol = self.plan(vehicle, lane_index, A.reference_speed(vehicle.speed, action))
            if sol.solved:
                return sol.states.copy()
        except Exception as exc:  # noqa: BLE001
            self.last_status = f"error: {exc}"
        return self._fallback_rollout(vehicle)

    def _fallback_rollout(self, vehicle) -> np.ndarray:
        self.fallback_count += 1
        cfg = self.config
        try:
            lane = vehicle.road.network.get_lane(vehicle.lane_index)
        except Exception:  # noqa: BLE001
            lane = None
        x = _state(vehicle)
        out = np.empty((cfg.horizon, D.NX))
        for k in range(cfg.horizon):
            if lane is not None:
                s, lat = lane.local_coordinates(x[:2])
                u = self.fallback_control(x, float(lane.heading_at(s)), float(lat))
            else:
                u = self.fallback_control(x, float(x[3]), 0.0)
            x = D.step(x, u, cfg.dt, cfg.l_f, cfg.l_r)
            out[k] = x
        return out

    def execute(self, vehicle) -> tuple[float, float]:
        """The control ``(acceleration, steering)`` to apply now.

        Toward ``vehicle.target_lane_index`` at ``vehicle.target_speed`` (set by
        the decision). Never raises: on a failed solve it returns the fallback
        (brake, hold lane) and increments :attr:`fallback_count`.
        """
        try:
            sol = self.plan(vehicle, vehicle.target_lane_index, float(vehicle.target_speed))
            if sol.solved:  # clip to the bounds (OSQP meets them only to its tolerance)
                cfg = self.config
                a, delta = float(sol.controls[0, 0]), float(sol.controls[0, 1])
                return min(max(a, -cfg.a_max), cfg.a_max), min(max(delta, -cfg.delta_max), cfg.delta_max)
        except Exception as exc:  # noqa: BLE001
            self.last_status = f"error: {exc}"
        self.fallback_count += 1
        a, delta = self._fallback_for(vehicle)
        return float(a), float(delta)


def _state(vehicle) -> np.ndarray:
    return np.array([vehicle.position[0], vehicle.position[1], vehicle.speed, vehicle.heading], dtype=float)
