"""What a risk dial has to trade in this scenario: where an evaluation's cost comes from, and which
gaps the traffic offers when the car merges.

A dial that buys safety with time needs two things of the scenario: a cost that tells a riskier
merge from a safer one, and a choice of gaps, so that a cautious car can wait for a better one.

* :func:`cost_anatomy` splits an evaluation's average cost between the episodes that fail (a
  collision, a timeout, or an episode cost of 0.5 or more) and the ones that succeed, and counts how
  many successful episodes cost anything at all.
* :func:`gap_spread` drives fresh scenes with the ego holding its lane and speed (IDLE, no shield)
  and measures, at chosen decision steps, the gaps between consecutive main-lane cars around the
  merge zone: their length and their time headway (bumper gap over the rear car's speed).
"""

from __future__ import annotations

import itertools
import numbers

import numpy as np

GAP_SEED_BASE = 300_000
"""Scenes of :func:`gap_spread`: seeds ``GAP_SEED_BASE + i``, apart from the evaluations' 100 000 + i
and the evaluations during training (2**32 + i)."""


def cost_anatomy(rows: list[dict]) -> dict:
    """Where an evaluation's cost comes from, from its per-episode rows
    (:func:`mergelab.run.evaluate.run_episodes`; an evaluation file's ``per_episode``).

    Returns ``{"episodes", "average_cost", "failure_rate", "from_failed", "success_cost",
    "success_cost_positive"}``: the fraction of episodes that fail, the share of the summed cost that
    failed episodes carry (None when nothing cost anything), the mean cost of a successful episode
    and the fraction of successful episodes whose cost is above 0 (None without a success).

    Raises
    ------
    ValueError
        If ``rows`` is empty or a row lacks ``cost`` or ``success``.
    """
    if not rows:
        raise ValueError("no episodes to split")
    try:
        cost = np.array([float(r["cost"]) for r in rows])
        ok = np.array([bool(r["success"]) for r in rows])
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"each row needs a numeric 'cost' and a 'success' flag ({err!r})") from None
    total = float(cost.sum())
    return {
        "episodes": len(rows),
        "average_cost": float(cost.mean()),
        "failure_rate": float((~ok).mean()),
        "from_failed": float(cost[~ok].sum() / total) if total > 0 else None,
        "success_cost": float(cost[ok].mean()) if ok.any() else None,
        "success_cost_positive": float((cost[ok] > 0).mean()) if ok.any() else None,
    }


def _check_int(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{name}={value!r}; expected an integer >= {low}")
    return int(value)


def main_lane_gaps(env, window: tuple[float, float] = (-150.0, 20.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(gaps_m, headways_s)`` between consecutive main-lane cars of ``env`` (an
    :class:`mergelab.sim.env.OnRampMergeEnv`, wrapped or not) whose rear car lies within ``window``
    metres of the merge zone's end: bumper-to-bumper gap, and that gap over the rear car's speed."""
    u = env.unwrapped
    cars = sorted((v for v in u.traffic() if abs(v.position[1]) <= u.geometry.lane_width / 2),
                  key=lambda v: v.position[0])
    lo, hi = u.geometry.merge_end + window[0], u.geometry.merge_end + window[1]
    gaps, heads = [], []
    for rear, front in itertools.pairwise(cars):
        if lo <= rear.position[0] <= hi:
            gap = front.position[0] - rear.position[0] - (front.LENGTH + rear.LENGTH) / 2
            gaps.append(gap)
            heads.append(gap / max(float(rear.speed), 1e-6))
    return np.array(gaps), np.array(heads)


def gap_spread(density="medium", scenes: int = 100, at_steps=(0, 5, 10), seed_base: int = GAP_SEED_BASE,
               progress: bool = False) -> list[dict]:
    """The gaps the traffic offers around the merge zone, in ``scenes`` fresh scenes.

    The ego holds IDLE (no shield), so the main-lane traffic evolves as it would before the car
    joins it. At each decision step in ``at_steps`` (0 is the reset; 2 decisions per second) and for each scene,
    :func:`main_lane_gaps` gives the gaps whose rear car lies from 150 m before to 20 m past the end
    of the merge zone. Returns one dict per step: ``{"step", "time_s", "scenes", "gap_min_m",
    "gap_max_m", "headway_min_s", "headway_max_s", "ratio_median", "ratio_p90"}``: the medians over
    scenes of each scene's shortest and longest gap and headway, and the median and 90th percentile of
    each scene's longest-over-shortest headway. Scenes with fewer than two gaps in the window at a
    step are left out of that step (``scenes`` counts those kept).

    Raises
    ------
    ValueError
        If ``density`` is not a preset or a rho in [0.5, 1], ``scenes < 1``, ``seed_base < 0``, or
        ``at_steps`` is not a non-empty list of distinct integers >= 0.
    """
    from tqdm.auto import tqdm

    from mergelab.core import actions as A
    from mergelab.sim.density import parse_density
    from mergelab.sim.factory import make_env

    density = parse_density(density)
    scenes = _check_int("scenes", scenes, 1)
    seed_base = _check_int("seed_base", seed_base, 0)
    try:
        steps = sorted(_check_int("at_steps", s, 0) for s in at_steps)
    except TypeError:
        raise ValueError(f"at_steps={at_steps!r}; expected a list of integers >= 0") from None
    if not steps or len(set(steps)) != len(steps):
        raise ValueError(f"at_steps={at_steps!r}; expected a non-empty list of distinct integers >= 0")
    per_step: dict[int, list[tuple]] = {s: [] for s in steps}
    env = make_env(density, None, None, None)
    decision_s = 1.0 / float(env.unwrapped.config["policy_frequency"])
    try:
        for i in tqdm(range(scenes), disable=not progress, unit="scene"):
            env.reset(seed=seed_base + i)
            for k in range(steps[-1] + 1):
                if k in per_step:
                    gaps, heads = main_lane_gaps(env)
                    if len(gaps) >= 2:
                        per_step[k].append((gaps.min(), gaps.max(), heads.min(), heads.max()))
                if k == steps[-1]:
                    break
                _, _, terminated, truncated, _ = env.step(A.IDLE)
                if terminated or truncated:
                    break
    finally:
        env.close()
    return [_spread_row(k, k * decision_s, np.array(per_step[k]).reshape(-1, 4)) for k in steps]


def _spread_row(step: int, time_s: float, r: np.ndarray) -> dict:
    """One step of :func:`gap_spread` from its scenes' (shortest gap, longest gap, shortest headway,
    longest headway) rows."""
    if not len(r):
        return {"step": step, "time_s": time_s, "scenes": 0, **dict.fromkeys(
            ("gap_min_m", "gap_max_m", "headway_min_s", "headway_max_s", "ratio_median", "ratio_p90"))}
    ratio = r[:, 3] / r[:, 2]
    med = np.median(r, axis=0)
    return {"step": step, "time_s": time_s, "scenes": len(r), "gap_min_m": float(med[0]), "gap_max_m": float(med[1]),
            "headway_min_s": float(med[2]), "headway_max_s": float(med[3]),
            "ratio_median": float(np.median(ratio)), "ratio_p90": float(np.percentile(ratio, 90))}
