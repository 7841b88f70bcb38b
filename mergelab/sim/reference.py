"""The MPC's reference path from highway-env's lane geometry (paper §IV): the centre line of the
target lane at the reference speed, continued on the next lane (:mod:`mergelab.sim.mpc`)."""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import SineLane, StraightLane

from mergelab.core import dynamics as D


def lane_centre(lane, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(len(s), 2)`` and headings ``(len(s),)`` of a lane's centre line at ``s``.

    Vectorised for highway-env's ``StraightLane`` and ``SineLane`` (the lanes of
    this road); other lane types are evaluated point by point. Beyond the end of
    the lane the centre line continues straight along the end heading (a sine
    lane would otherwise curve back; the next lane of this road is straight).
    """
    s = np.asarray(s, dtype=float)
    s_in = np.minimum(s, lane.length)
    beyond = s - s_in
    if isinstance(lane, StraightLane):  # SineLane subclasses StraightLane
        lat = np.zeros_like(s_in)
        heading = np.full_like(s_in, lane.heading)
        if isinstance(lane, SineLane):
            arg = lane.pulsation * s_in + lane.phase
            lat = lane.amplitude * np.sin(arg)
            heading = heading + np.arctan(lane.amplitude * lane.pulsation * np.cos(arg))
        pos = lane.start + s_in[:, None] * lane.direction + lat[:, None] * lane.direction_lateral
    else:
        pos = np.array([lane.position(si, 0.0) for si in s_in])
        heading = np.array([lane.heading_at(si) for si in s_in])
    h_end = heading[-1] if len(heading) else 0.0
    pos = pos + beyond[:, None] * np.array([np.cos(h_end), np.sin(h_end)])
    return pos, heading


def next_lane_index(network, lane_index, tolerance: float = 1.0):
    """The lane that continues ``lane_index`` without a jump, or ``None``.

    Deterministic (unlike highway-env's ``next_lane``, which may draw at random):
    among the lanes leaving the end node, the one starting within ``tolerance``
    metres of this lane's end, when the end node has a single next node.
    """
    _from, _to, _ = lane_index
    following = network.graph.get(_to, {})
    if len(following) != 1:
        return None
    lane = network.get_lane(lane_index)
    end = lane.position(lane.length, 0.0)
    (nxt, lanes), = following.items()
    gaps = [np.linalg.norm(cand.position(0.0, 0.0) - end) for cand in lanes]
    best = int(np.argmin(gaps))
    return (_to, nxt, best) if gaps[best] <= tolerance else None


def reference_states(lane, position, v_r: float, horizon: int, dt: float,
                     next_lane=None, s0: float | None = None) -> np.ndarray:
    """Reference ``X_r(1..N)`` on a lane's centre line: ``s_r(k) = s_r(k-1) + v_r dt``.

    ``s_r(0)`` is the orthogonal projection of ``position`` on the lane; the
    reference speed is ``v_r`` and the reference heading the lane's heading.
    Where ``s_r`` passes the end of the lane it continues on ``next_lane`` when
    one is given (e.g. the ramp's straight part into its sine part), otherwise
    straight along the end heading. ``s0``, when given, is that projection (already computed).
    """
    if s0 is None:
        s0, _ = lane.local_coordinates(np.asarray(position, dtype=float))
    s = s0 + v_r * dt * np.arange(1, horizon + 1)
    pos, heading = lane_centre(lane, s)
    if next_lane is not None and s[-1] > lane.length:
        past = s > lane.length
        pos[past], heading[past] = lane_centre(next_lane, s[past] - lane.length)
    ref = np.empty((horizon, D.NX))
    ref[:, :2] = pos
    ref[:, 2] = v_r
    ref[:, 3] = heading
    return ref


def wrap_angle(angle):
    """Angle wrapped to (-pi, pi]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi
