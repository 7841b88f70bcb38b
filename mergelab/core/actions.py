"""The five high-level decisions and how each maps to a (target lane, reference speed).

highway-env's ``DiscreteMetaAction`` indices, exposed by name. The paper lists
its actions as [left, right, accelerate, idle, decelerate]; always map by name,
never by position.
"""

from __future__ import annotations

LEFT, IDLE, RIGHT, FASTER, SLOWER = 0, 1, 2, 3, 4
ACTION_NAMES = {LEFT: "LEFT", IDLE: "IDLE", RIGHT: "RIGHT", FASTER: "FASTER", SLOWER: "SLOWER"}
HIGHWAY_ENV_NAMES = {
    LEFT: "LANE_LEFT",
    IDLE: "IDLE",
    RIGHT: "LANE_RIGHT",
    FASTER: "FASTER",
    SLOWER: "SLOWER",
}
FROM_HIGHWAY_ENV = {v: k for k, v in HIGHWAY_ENV_NAMES.items()}
N_ACTIONS = 5

DELTA_V = 5.0
"""Speed step of FASTER / SLOWER [m/s]; prediction and execution use the same value."""
V_MIN, V_MAX = 0.0, 30.0
"""Reference speeds are clipped to this range [m/s]."""


def as_index(action) -> int:
    """Accept an int index, a mergelab name ("LEFT") or a highway-env name ("LANE_LEFT")."""
    if isinstance(action, str):
        key = action.upper()
        if key in FROM_HIGHWAY_ENV:
            return FROM_HIGHWAY_ENV[key]
        for idx, name in ACTION_NAMES.items():
            if name == key:
                return idx
        raise ValueError(f"action {action!r} is not one of {list(ACTION_NAMES.values())}")
    try:
        idx = int(action)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"action {action!r} is not an index in 0..4 or an action name") from None
    if idx != action:  # 1.5 is not truncated to 1 (numpy integers and 1.0 are indices)
        raise ValueError(f"action {action!r} is not an integer index in 0..4")
    if idx not in ACTION_NAMES:
        raise ValueError(f"action {action!r} is not an index in 0..4")
    return idx


def reference_speed(speed: float, action: int, delta_v: float = DELTA_V) -> float:
    """``v_r = v ± Δv`` for FASTER / SLOWER, ``v`` otherwise, clipped to [V_MIN, V_MAX]."""
    if action == FASTER:
        v = speed + delta_v
    elif action == SLOWER:
        v = speed - delta_v
    else:
        v = speed
    return float(min(max(v, V_MIN), V_MAX))


def target_lane_index(road, lane_index, position, action: int):
    """The lane a decision steers to: a side lane of the same road edge for LEFT / RIGHT
    (if it exists and is reachable from ``position``), the current one otherwise."""
    if action not in (LEFT, RIGHT):
        return lane_index
    _from, _to, _id = lane_index
    n_lanes = len(road.network.graph[_from][_to])
    new_id = _id - 1 if action == LEFT else _id + 1
    if not 0 <= new_id < n_lanes:
        return lane_index
    candidate = (_from, _to, new_id)
    if road.network.get_lane(candidate).is_reachable_from(position):
        return candidate
    return lane_index
