"""Hand-written driving policies: baselines for lessons and tests, and the scripted "human".

They read the scene through the environment's public accessors (``traffic_arrays``,
``is_merged``, ``in_merge_zone``, ``geometry``), never its private attributes, and
return a :mod:`mergelab.core.actions` index. Call them as ``policy(env) -> action``
with the *unwrapped* environment, or through :func:`run_episode`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mergelab.core import actions as A


def always(action: int):
    """A policy that always takes ``action`` (e.g. always IDLE: it never merges)."""
    action = A.as_index(action)

    def policy(env) -> int:
        return action

    policy.__name__ = f"always_{A.ACTION_NAMES[action].lower()}"
    return policy


def random_policy(seed: int = 0):
    """Uniformly random decisions from a seeded generator."""
    rng = np.random.default_rng(seed)

    def policy(env) -> int:
        return int(rng.integers(A.N_ACTIONS))

    return policy


@dataclass
class GapMergePolicy:
    """Accelerate on the ramp, then merge into the first main-lane gap that is large enough.

    On the acceleration lane the gap is judged from the main-lane vehicles just
    ahead of and behind the ego: both bumper gaps must be large enough now and
    ``closing_time`` seconds later at constant speeds. When the gap ahead is too
    small it slows down to drop back; when only the rear gap is too small it
    speeds up. Before that, on the ramp and in the merge zone, it lines up with the
    nearest main-lane gap that has room, by speeding up or slowing down. After the
    merge it holds its speed behind the vehicle ahead.
    This is also the scripted "human" driver used for headless comparisons.
    """

    min_front: float = 8.0
    """Smallest bumper gap to the main-lane vehicle ahead, now and ``closing_time`` later [m]."""
    min_rear: float = 10.0
    """Smallest bumper gap to the main-lane vehicle behind, now and ``closing_time`` later [m]."""
    closing_time: float = 2.0
    """How far ahead [s] the gaps are extrapolated at constant speeds (a lane change takes about that)."""
    ramp_speed: float = 25.0
    """Speed to reach on the ramp [m/s]."""
    speed_band: float = 2.0
    """Dead band of the speed keeping [m/s]."""
    align_tolerance: float = 4.0
    """How close [m] the ego must be to the centre of its chosen gap before it holds speed."""
    headway: float = 0.8
    """Time gap to keep behind the vehicle ahead once merged [s]."""

    def __call__(self, env) -> int:
        ego = env.vehicle
        x, v = float(ego.position[0]), float(ego.speed)
        pos, vel = env.traffic_arrays()
        main = np.abs(pos[:, 1]) <= env.geometry.lane_width / 2 if len(pos) else np.zeros(0, bool)
        mx, mv = pos[main, 0], vel[main, 0]
        length = ego.LENGTH
        gap_front, v_front, gap_rear, v_rear = env.gaps_around_ego()
        if env.is_merged():  # hold speed, keep a time gap to the vehicle ahead
            if gap_front < self.headway * v:
                return A.SLOWER
            if v < min(v_front, self.ramp_speed) - self.speed_band and gap_front > 2 * self.headway * v:
                return A.FASTER
            return A.IDLE
        T = self.closing_time
        if env.in_merge_zone():
            front_later = gap_front + (v_front - v) * T
            rear_later = gap_rear + (v - v_rear) * T
            if min(gap_front, front_later) >= self.min_front and min(gap_rear, rear_later) >= self.min_rear:
                return A.LEFT
        # line up with the nearest main-lane gap that is large enough, T seconds ahead
        order = np.argsort(-mx)
        xs, vs = mx[order], mv[order]
        size = xs[:-1] - xs[1:] - length
        centre, v_gap = (xs[:-1] + xs[1:]) / 2, (vs[:-1] + vs[1:]) / 2
        room = size >= self.min_front + self.min_rear + length
        if not room.any():
            return A.SLOWER
        rel = (centre + v_gap * T) - (x + v * T)
        k = np.flatnonzero(room)[np.argmin(np.abs(rel[room]))]
        if rel[k] > self.align_tolerance:
            return A.FASTER
        if rel[k] < -self.align_tolerance:
            return A.SLOWER
        if v < v_gap[k] - self.speed_band:
            return A.FASTER
        if v > v_gap[k] + self.speed_band:
            return A.SLOWER
        return A.IDLE


def run_episode(env, policy, seed: int | None = None, max_steps: int = 10_000) -> dict:
    """Run one episode of ``policy(unwrapped_env) -> action`` and return its summary.

    Returns a dict with ``return``, ``cost``, ``success``, ``crashed``, ``merged``,
    ``time``, ``steps``, ``actions`` and the per-step ``infos``.
    """
    obs, info = env.reset(seed=seed)
    base = env.unwrapped
    total_r = total_c = 0.0
    actions, infos = [], []
    terminated = truncated = False
    steps = 0
    while not (terminated or truncated) and steps < max_steps:
        a = policy(base)
        obs, r, terminated, truncated, info = env.step(a)
        total_r += r
        total_c += info["cost"]
        actions.append(int(a))
        infos.append(info)
        steps += 1
    return {"return": total_r, "cost": total_c, "success": bool(info["success"]),
            "crashed": bool(info["crashed"]), "merged": bool(info["merged"]),
            "goal_reached": bool(info.get("goal_reached", False)), "time": float(info["time"]),
            "steps": steps, "actions": actions, "infos": infos, "terminated": bool(terminated),
            "truncated": bool(truncated)}
