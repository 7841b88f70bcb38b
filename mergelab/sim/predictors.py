"""Predictors: where will the ego be if it takes a decision, and where will the others be.

A predictor answers ``predict(vehicle, action) -> (N, 4)``: the ego's predicted
states ``[x, y, v, phi]`` at times ``dt, 2 dt, ..., N dt`` (row ``k - 1`` is the
state ``k`` steps ahead, so ``x_e^sigma`` is row ``sigma - 1``, 0.5 s ahead for
``sigma = 5``). Two implementations exist:

* :class:`SimplePredictor` ("simple"): constant-velocity kinematic
  extrapolation with the decision's target lane and reference speed (the
  SACD-λ-Simple ablation, and the environment's fallback when no MPC is used);
* :class:`mergelab.sim.mpc.MPC` ("mpc"): the MPC's own prediction (paper Alg. 1).

The other vehicles are predicted at constant velocity, :func:`others_constant_velocity`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mergelab.core import actions as A


class Predictor(Protocol):
    def predict(self, vehicle, action: int) -> np.ndarray:  # (N, 4)
        ...


def sigma_row(predicted: np.ndarray, sigma: int) -> np.ndarray:
    """The predicted state ``sigma`` steps ahead (row ``sigma - 1``)."""
    if not 1 <= sigma <= len(predicted):
        raise ValueError(f"sigma={sigma} must be in 1..{len(predicted)} (the horizon)")
    return predicted[sigma - 1]


@dataclass
class SimplePredictor:
    """Constant-velocity extrapolation toward the decision's target lane and speed.

    Longitudinally the ego moves at the reference speed ``v_r``; laterally it
    moves to the target lane's centre at constant lateral speed, arriving after
    ``lane_change_time`` seconds.
    """

    horizon: int = 10
    dt: float = 0.1
    lane_change_time: float = 1.5

    def predict(self, vehicle, action: int) -> np.ndarray:
        action = A.as_index(action)
        road = vehicle.road
        lane_index = A.target_lane_index(road, vehicle.target_lane_index, vehicle.position, action)
        lane = road.network.get_lane(lane_index)
        v_r = A.reference_speed(vehicle.speed, action)
        s0, lat0 = lane.local_coordinates(vehicle.position)
        k = np.arange(1, self.horizon + 1)
        t = k * self.dt
        s = s0 + v_r * t
        lat = lat0 * np.clip(1.0 - t / self.lane_change_time, 0.0, 1.0)
        out = np.empty((self.horizon, 4))
        for i in range(self.horizon):
            out[i, :2] = lane.position(s[i], lat[i])
            out[i, 3] = lane.heading_at(s[i])
        out[:, 2] = v_r
        return out


def others_constant_velocity(vehicles, horizon: int = 10, dt: float = 0.1) -> dict[str, np.ndarray]:
    """Constant-velocity predictions of other vehicles.

    Returns ``{"x0", "y0", "vx", "xN"}`` arrays over the vehicles, with
    ``xN = x0 + N vx dt`` (docs/modelling.md#shield).
    """
    if not vehicles:
        empty = np.zeros(0)
        return {"x0": empty, "y0": empty, "vx": empty, "xN": empty}
    pos = np.array([v.position for v in vehicles], dtype=float)
    vx = np.array([v.speed * np.cos(v.heading) for v in vehicles], dtype=float)
    return {"x0": pos[:, 0], "y0": pos[:, 1], "vx": vx, "xN": pos[:, 0] + horizon * vx * dt}
