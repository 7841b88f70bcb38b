"""Why the paper's situation 1 does or does not fire: each of its conditions, for one state.

Situation 1 (paper Algorithm 3) replaces LEFT by SLOWER when, for some vehicle ``i``,

* (a) **stretch**: ``x_i(0) <= x_e^sigma <= x_i(N)``, the ego's predicted x after
  ``sigma`` steps lies in the stretch the vehicle sweeps over the horizon, and
* (b) **lateral**: ``|y_e^sigma - y_i| <= d_y``, the ego's predicted y at that same
  instant is within ``d_y`` of the vehicle's lane.

Both read **one point** of the ego's predicted path, the state ``sigma`` steps
ahead. Under the MPC a lane change from the acceleration lane (y = 5 m) to the
main lane (y = 0) moves about 3 m in the first 0.5 s: at ``sigma = 5`` the ego is
predicted at y ~ 2.1 m at 20 m/s, just outside ``d_y = 2`` m, so (b) fails while
the path crosses the vehicle's footprint a few steps later. With ``sigma = 8`` or
``d_y = 3`` the same state fires. :func:`situation_1_conditions` reports (a), (b),
the ego's lateral speed at ``sigma``, the first step at which the whole path comes
within ``d_y`` and the first step at which the two footprints overlap (the test of
:mod:`mergelab.sim.horizon_shield`), for every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mergelab.core import actions as A
from mergelab.sim.horizon_shield import rectangle_clearance
from mergelab.sim.shield import ActionShield, ShieldParams

CAR = (5.0, 2.0)
"""Footprint ``(length, width)`` [m] of a car (highway-env's vehicles)."""


@dataclass
class Situation1Conditions:
    """Each condition of situation 1 for one state, per vehicle (arrays over the vehicles).

    Attributes
    ----------
    sigma, d_y : the rule's parameters.
    ego_x, ego_y : the ego's predicted position ``sigma`` steps ahead under LEFT [m].
    ego_lateral_speed : its predicted lateral speed ``v sin(phi)`` there [m/s] (negative: toward the main lane).
    path_y : (N,) the predicted y at every step under LEFT.
    x0, xN, y0, x_sigma : each vehicle's x now, after N steps, its y, and its x after ``sigma`` steps.
    in_stretch : condition (a) per vehicle.
    dy, within_d_y : ``|ego_y - y0|`` and condition (b) per vehicle.
    fires : (a) and (b) per vehicle; situation 1 fires when any does.
    first_within_d_y : per vehicle, the first step ``k`` (1..N) at which ``|y_k - y_i| <= d_y``, 0 if never.
    first_overlap : per vehicle, the first step at which the ego's and the vehicle's footprints
        overlap (constant-velocity vehicle), 0 if never.
    """

    sigma: int
    d_y: float
    ego_x: float
    ego_y: float
    ego_lateral_speed: float
    path_y: np.ndarray
    x0: np.ndarray
    xN: np.ndarray
    y0: np.ndarray
    x_sigma: np.ndarray
    in_stretch: np.ndarray
    dy: np.ndarray
    within_d_y: np.ndarray
    fires: np.ndarray
    first_within_d_y: np.ndarray
    first_overlap: np.ndarray

    @property
    def fired(self) -> bool:
        """Whether situation 1 fires in this state."""
        return bool(np.any(self.fires))

    def explain(self, i: int) -> str:
        """One line on vehicle ``i``: which condition holds, which fails and by how much."""
        a = "holds" if self.in_stretch[i] else "fails"
        b = "holds" if self.within_d_y[i] else "fails"
        path = (f"the path comes within d_y at step {self.first_within_d_y[i]}" if self.first_within_d_y[i]
                else "the path never comes within d_y")
        hit = f"footprints overlap from step {self.first_overlap[i]}" if self.first_overlap[i] else "no overlap"
        return (f"vehicle {i}: (a) x_e^sigma = {self.ego_x:.1f} in [{min(self.x0[i], self.xN[i]):.1f}, "
                f"{max(self.x0[i], self.xN[i]):.1f}] {a}; (b) |y_e^sigma - y_i| = {self.dy[i]:.2f} <= {self.d_y} {b} "
                f"(lateral speed {self.ego_lateral_speed:.1f} m/s at step {self.sigma}); {path}; {hit}")


def situation_1_conditions(predicted_left: np.ndarray, vehicles: dict, params: ShieldParams = ShieldParams(),
                           car: tuple[float, float] = CAR) -> Situation1Conditions:
    """Each condition of situation 1 from the ego's predicted states under LEFT (pure).

    Parameters
    ----------
    predicted_left : (N, 4) predicted ego states ``[x, y, v, phi]`` at ``dt .. N dt`` under LEFT.
    vehicles : ``{"x0", "y0", "vx"}`` arrays (and optionally ``"heading"``) of the other vehicles;
        ``xN = x0 + N vx dt`` as in the rule.
    params : the rule's ``sigma``, ``d_y``, ``horizon`` and ``dt``.
    car : footprint of the ego and of every vehicle for the overlap column.
    """
    p = np.asarray(predicted_left, dtype=float)
    if p.ndim != 2 or p.shape[1] != 4 or len(p) < params.sigma:
        raise ValueError(f"predicted_left has shape {p.shape}; expected (N, 4) with N >= sigma={params.sigma}")
    x0, y0, vx = (np.asarray(vehicles[k], dtype=float) for k in ("x0", "y0", "vx"))
    heading = np.asarray(vehicles.get("heading", np.zeros_like(x0)), dtype=float)
    n = len(p)
    xN = x0 + params.horizon * vx * params.dt
    ex, ey, ev, ephi = p[params.sigma - 1]
    in_stretch = (np.minimum(x0, xN) <= ex) & (ex <= np.maximum(x0, xN))
    dy = np.abs(ey - y0)
    within = dy <= params.d_y
    near = np.abs(p[:, 1][:, None] - y0[None, :]) <= params.d_y  # (N, M)
    first_near = np.where(near.any(axis=0), near.argmax(axis=0) + 1, 0)
    t = params.dt * np.arange(1, n + 1)
    poses = np.empty((len(x0), n, 3))
    poses[..., 0] = x0[:, None] + vx[:, None] * t[None]
    poses[..., 1] = y0[:, None]
    poses[..., 2] = heading[:, None]
    clearance = rectangle_clearance(p[:, [0, 1, 3]], car, poses, np.tile(car, (len(x0), 1)))  # (N, M)
    hit = clearance < 0
    first_hit = np.where(hit.any(axis=0), hit.argmax(axis=0) + 1, 0)
    return Situation1Conditions(
        sigma=params.sigma, d_y=params.d_y, ego_x=float(ex), ego_y=float(ey),
        ego_lateral_speed=float(ev * np.sin(ephi)), path_y=p[:, 1].copy(), x0=x0, xN=xN, y0=y0,
        x_sigma=x0 + params.sigma * vx * params.dt, in_stretch=in_stretch, dy=dy, within_d_y=within,
        fires=in_stretch & within, first_within_d_y=first_near, first_overlap=first_hit)


def diagnose_situation_1(env, params: ShieldParams | None = None, predictor: str = "mpc") -> Situation1Conditions:
    """:func:`situation_1_conditions` in ``env``'s current state (LEFT predicted as the shield predicts it).

    The environment is not changed (the MPC's warm start is, as by any shield decision).
    """
    params = params if params is not None else ShieldParams()
    base = env.unwrapped
    predicted = base.predict_ego(A.LEFT, predictor=ActionShield(predictor, params).predictor_for(base))
    traffic = base.traffic()
    vehicles = {"x0": np.array([v.position[0] for v in traffic], dtype=float),
                "y0": np.array([v.position[1] for v in traffic], dtype=float),
                "vx": np.array([v.speed * np.cos(v.heading) for v in traffic], dtype=float),
                "heading": np.array([v.heading for v in traffic], dtype=float)}
    return situation_1_conditions(predicted, vehicles, params)


__all__ = ["CAR", "Situation1Conditions", "diagnose_situation_1", "situation_1_conditions"]
