"""Reward and cost terms of the merge CMDP as pure functions (paper §III-B, docs/modelling.md#reward-and-cost).

Numbers only: no highway-env, no torch. The environment gathers the inputs
(positions, speeds, predicted states) and calls these; the lessons, the shield
and the tests call the very same functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mergelab.core.actions import RIGHT


@dataclass(frozen=True)
class RewardParams:
    """Reward of paper §III-B: ``r = r_s + r_g + r_v``."""

    merge_reward: float = 5.0
    """r_s, paid once when the ego completes its merge without collision."""
    goal_reward: float = 10.0
    """r_g, paid once when the ego reaches the goal."""
    speed_bonus: float = 0.1
    """r_v when ``|v_ego - v_ave| <= kappa v_ave``."""
    speed_penalty: float = -0.5
    """r_v otherwise."""
    kappa: float = 0.2
    """Relative speed band around the traffic's average speed."""
    waiting: float = 0.0
    """r_t, not in the paper (0 turns it off): added at each decision that ends with the ego not yet
    merged. The paper's reward holds no price for time: a negative value makes an earlier merge worth
    reward (docs/modelling.md#a-price-on-time)."""


@dataclass(frozen=True)
class CostParams:
    """Cost of paper §III-B: ``c = c_a + c_r + c_u``."""

    collision: float = 1.0
    """c_a, when the ego collides."""
    fail_to_merge: float = 0.2
    """c_r (a): not merged and the predicted position at sigma within d_x of the merge-zone end or past it."""
    predicted_collision: float = 0.2
    """c_r (b): the situation-1 geometric test holds for the predicted ego state."""
    lane_occupied: float = 0.1
    """c_r (c): in the merge zone, not merged, target lane occupied."""
    unexpected: float = 0.5
    """c_u: RIGHT while merged, or RIGHT on the ramp."""
    occupied_dvx: float = 1.5
    """|relative vx| [m/s] below which a vehicle occupies the target lane."""
    occupied_dx: float = 5.0
    """|relative x| [m] below which a vehicle occupies the target lane."""
    d_x: float = 5.0
    """Longitudinal margin to the end of the merge zone [m]."""
    d_y: float = 2.0
    """Lateral overlap distance of the predicted-collision test [m]."""
    tight_merge: float = 0.0
    """c_h, not in the paper (0 turns it off): at most this much, once, when the ego completes its
    merge, graded by its time headway (:func:`tight_merge_cost`)."""
    merge_headway: float = 1.0
    """Time headway [s] at and above which a merge costs no c_h."""


SUCCESS_MAX_COST = 0.5
"""An episode succeeds only if its cost stays below this (§VII-D), as well as reaching the goal unharmed."""
TIGHT_MERGE_ON = {"tight_merge": 0.1, "merge_headway": 1.0}
"""``CostParams`` overrides that switch the tight-merge term on as the risk dial's ``dial-tight`` runs use it:
at most 0.1, about the span of the fuzzy limits (0.02-0.08), free from 1 s of headway."""


def merge_headway(gap_front: float, v_ego: float, gap_rear: float, v_rear: float) -> float:
    """The smaller time headway [s] of a merge: the bumper gap ahead over the ego's speed, and the
    bumper gap behind over the speed of the car behind (``inf`` where there is no car)."""
    ahead = gap_front / max(v_ego, 1e-3) if np.isfinite(gap_front) else np.inf
    behind = gap_rear / max(v_rear, 1e-3) if np.isfinite(gap_rear) else np.inf
    return float(max(0.0, min(ahead, behind)))


def tight_merge_cost(headway: float, p: CostParams = CostParams()) -> float:
    """c_h: ``tight_merge * max(0, 1 - headway / merge_headway)``, charged once, when the merge completes.

    Not in the paper. Its risky-behaviour terms charge a merge only when the car alongside overlaps
    or the predicted positions meet, so a merge into a bumper gap of a few metres costs nothing;
    this term grades a completed merge by how close it cut in (docs/modelling.md#tight-merges).
    """
    if p.tight_merge <= 0:
        return 0.0
    return float(p.tight_merge * max(0.0, 1.0 - headway / p.merge_headway))


def speed_reward(v_ego: float, v_ave: float, p: RewardParams = RewardParams()) -> float:
    """``r_v``: a bonus inside the band ``|v_ego - v_ave| <= kappa v_ave``, a penalty outside."""
    return p.speed_bonus if abs(v_ego - v_ave) <= p.kappa * v_ave else p.speed_penalty


def lane_occupied(rel_x: np.ndarray, rel_vx: np.ndarray, p: CostParams = CostParams()) -> bool:
    """``1_lane_occupied = max_i [|vx_i| <= 1.5 and |x_i| <= 5]`` over target-lane vehicles, relative to the ego."""
    rel_x = np.asarray(rel_x, dtype=float)
    rel_vx = np.asarray(rel_vx, dtype=float)
    return bool(np.any((np.abs(rel_vx) <= p.occupied_dvx) & (np.abs(rel_x) <= p.occupied_dx)))


def predicted_collision(ego_x_sigma: float, ego_y_sigma: float, x0: np.ndarray, xN: np.ndarray,
                        y0: np.ndarray, d_y: float = CostParams.d_y) -> bool:
    """The geometric test of the shield's situation 1 (paper Alg. 3, docs/modelling.md#shield).

    True when for some vehicle ``i``: ``x_i(0) <= x_e^sigma <= x_i(N)`` (the ego's
    predicted position lies in the stretch the vehicle sweeps over the horizon) and
    ``|y_e^sigma - y_i| <= d_y``.
    """
    x0 = np.asarray(x0, dtype=float)
    xN = np.asarray(xN, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    lo, hi = np.minimum(x0, xN), np.maximum(x0, xN)
    hit = (lo <= ego_x_sigma) & (ego_x_sigma <= hi) & (np.abs(ego_y_sigma - y0) <= d_y)
    return bool(np.any(hit))


def fails_to_merge(merged: bool, ego_x_sigma: float, merge_end: float, p: CostParams = CostParams()) -> bool:
    """c_r (a): not merged and the predicted position at sigma within ``d_x`` of the merge-zone end, or past it."""
    return (not merged) and ego_x_sigma >= merge_end - p.d_x


def decision_costs(*, action: int, merged: bool, in_merge_zone: bool, ego_x_sigma: float,
                   ego_y_sigma: float, merge_end: float, others: dict, target_rel_x: np.ndarray,
                   target_rel_vx: np.ndarray, p: CostParams = CostParams()) -> dict[str, float]:
    """The decision-time cost terms ``c_r`` (a, b, c) and ``c_u`` of a state-action pair.

    Parameters
    ----------
    action: the executed decision (``mergelab.core.actions`` index).
    merged: whether the ego is on the main lane.
    in_merge_zone: whether the ego is on the acceleration lane beside the main lane.
    ego_x_sigma, ego_y_sigma: the ego's predicted position ``sigma`` steps ahead under ``action``.
    others: constant-velocity predictions ``{"x0", "xN", "y0"}`` of the other vehicles.
    target_rel_x, target_rel_vx: positions and speeds of the target-lane vehicles relative to the ego.
    """
    terms = {
        "c_r_fail": p.fail_to_merge if fails_to_merge(merged, ego_x_sigma, merge_end, p) else 0.0,
        "c_r_collision": p.predicted_collision
        if predicted_collision(ego_x_sigma, ego_y_sigma, others["x0"], others["xN"], others["y0"], p.d_y)
        else 0.0,
        "c_r_occupied": p.lane_occupied
        if (in_merge_zone and not merged and lane_occupied(target_rel_x, target_rel_vx, p))
        else 0.0,
        # RIGHT while merged (back onto the acceleration lane) or RIGHT on the ramp (no lane there)
        "c_u": p.unexpected if action == RIGHT else 0.0,
    }
    return terms
