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
* :func:`cut_in_frontier` drives the scripted gap driver with looser and looser alignment to its gap
  and reads, per setting, the time to merge, the headway of the merge and its cost with and without
  the tight-merge term ``c_h`` (docs/modelling.md#tight-merges): the trade a dial could buy.
"""

from __future__ import annotations

import itertools

import numpy as np

from mergelab.core.checks import check_integer
from mergelab.training.seeds import FRONTIER_SEED_BASE, GAP_SEED_BASE

FRONTIER_TOLERANCES = (1.0, 4.0, 10.0)
"""How close [m] the gap driver lines up with its gap's centre before it holds speed, for
:func:`cut_in_frontier`: careful, the driver's default, loose."""


def cost_anatomy(rows: list[dict]) -> dict:
    """Where an evaluation's cost comes from, from its per-episode rows
    (:func:`mergelab.training.evaluation.run_episodes`; an evaluation file's ``per_episode``).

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
    scenes = check_integer("scenes", scenes, 1)
    seed_base = check_integer("seed_base", seed_base, 0)
    try:
        steps = sorted(check_integer("at_steps", s, 0) for s in at_steps)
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


def cut_in_frontier(tolerances=FRONTIER_TOLERANCES, density="medium", episodes: int = 100,
                    seed_base: int = FRONTIER_SEED_BASE, tight_merge: dict | None = None,
                    progress: bool = False, env_config: dict | None = None) -> list[dict]:
    """Time to merge against the closeness of the merge, for the scripted gap driver.

    For each alignment tolerance, :class:`mergelab.agents.policies.GapMergePolicy` (bumper gaps of at
    least 2 m ahead and 2.5 m behind, so that only the alignment differs) drives ``episodes`` scenes
    (seeds ``seed_base + i``) in the paper's environment, without a shield. The tight-merge term does
    not change what happens, so ``c_h`` of every episode is added afterwards from the headway of its
    merge (:func:`mergestudy.studies.dial_records.as_trained` with ``tight_merge``, default
    :data:`mergelab.core.costs.TIGHT_MERGE_ON`). Returns one dict per tolerance: ``{"align_tolerance_m", "episodes",
    "success_rate", "paper_cost", "cost_with_c_h", "cost_with_c_h_ci", "time_to_merge_s",
    "time_to_merge_ci", "headway_mean_s", "headway_p10_s"}``, the costs over every episode, times and
    headways over the successful ones, intervals 95 % bootstrap over episodes. ``env_config`` overrides
    the scenario (for instance ``{"gap_jitter": 0.6}``, gaps that differ within a scene).

    Raises
    ------
    ValueError
        If a tolerance is not a number >= 0, ``episodes < 2``, ``seed_base < 0``, the density is not a
        preset or a rho in [0.5, 1], or ``tight_merge`` holds a key of no cost parameter.
    """
    from mergelab.agents.policies import GapMergePolicy
    from mergelab.core import costs
    from mergestudy.studies.dial_records import as_trained
    from mergelab.training.evaluation import run_episodes
    from mergestudy.stats import bootstrap_mean_interval

    episodes = check_integer("episodes", episodes, 2)
    seed_base = check_integer("seed_base", seed_base, 0)
    try:
        tols = [float(t) for t in tolerances]
    except (TypeError, ValueError):
        raise ValueError(f"tolerances={tolerances!r}; expected numbers >= 0 [m]") from None
    if not tols or not all(np.isfinite(t) and t >= 0 for t in tols):
        raise ValueError(f"tolerances={tolerances!r}; expected a non-empty list of numbers >= 0 [m]")
    try:
        p = costs.CostParams(**(costs.TIGHT_MERGE_ON if tight_merge is None else tight_merge))
    except TypeError as err:
        raise ValueError(f"tight_merge={tight_merge!r}: {err}") from None
    out = []
    for tol in tols:
        driver = GapMergePolicy(min_front=2.0, min_rear=2.5, align_tolerance=tol)
        rows = run_episodes(lambda obs, env, d=driver: d(env), density, episodes, seed_base, progress=progress,
                            env_config=env_config)
        total = [r["cost"] for r in as_trained(rows, p)]
        succ = [r for r in rows if r["success"]]
        ttm = [r["time_to_merge"] for r in succ]
        heads = [r["merge_headway"] for r in succ if r["merge_headway"] is not None]
        out.append({"align_tolerance_m": tol, "episodes": episodes,
                    "success_rate": 100.0 * len(succ) / episodes,
                    "paper_cost": float(np.mean([r["cost"] for r in rows])),
                    "cost_with_c_h": float(np.mean(total)), "cost_with_c_h_ci": bootstrap_mean_interval(total),
                    "time_to_merge_s": float(np.mean(ttm)) if ttm else None,
                    "time_to_merge_ci": bootstrap_mean_interval(ttm) if len(ttm) >= 2 else None,
                    "headway_mean_s": float(np.mean(heads)) if heads else None,
                    "headway_p10_s": float(np.percentile(heads, 10)) if heads else None})
    return out


def frontier_markdown(rows: list[dict], command: str = "", date: str = "", wall_s: float | None = None,
                      gap_jitter: float = 0.0) -> str:
    """:func:`cut_in_frontier`'s rows as a Markdown table."""
    def ci(c, digits=3):
        return f"[{c[0]:.{digits}f}, {c[1]:.{digits}f}]" if c else ""

    lines = ["### The gap driver, careful to loose: what the tight-merge cost sees", ""]
    if command:
        lines += [f"Written by `{command}` on {date}" + (f" in {wall_s:.0f} s" if wall_s is not None else "") + ".", ""]
    lines += ["| alignment [m] | episodes | success % | paper's cost | cost with c_h [95 %] | time to merge s [95 %] | "
              "headway s (mean, 10th pct) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        ttm = "—" if r["time_to_merge_s"] is None else f"{r['time_to_merge_s']:.2f} {ci(r['time_to_merge_ci'], 2)}"
        head = "—" if r["headway_mean_s"] is None else f"{r['headway_mean_s']:.2f}, {r['headway_p10_s']:.2f}"
        lines.append(f"| {r['align_tolerance_m']:g} | {r['episodes']} | {r['success_rate']:.1f} | {r['paper_cost']:.3f} | "
                     f"{r['cost_with_c_h']:.3f} {ci(r['cost_with_c_h_ci'])} | {ttm} | {head} |")
    lines += ["", "The scripted gap driver (bumper gaps of at least 2 m ahead and 2.5 m behind) lines up with its gap's "
              f"centre to within the alignment before it holds speed; medium density, seeds {FRONTIER_SEED_BASE} + i, "
              "no shield"
              + (f", gaps that differ within a scene (gap_jitter {gap_jitter:g}: each gap's v_rear / rho scaled by "
                 f"U[{1 - gap_jitter:g}, {1 + gap_jitter:g}])" if gap_jitter else ", the paper's spacing") + ". "
              "The cost with c_h adds, per episode, the tight-merge term of its merge (0.1 at most, 0 from 1 s of "
              "headway); intervals are 95 % bootstraps over episodes."]
    return "\n".join(lines) + "\n"


def frontier_name(gap_jitter: float = 0.0) -> str:
    """The stem of :func:`write_frontier`'s files: ``frontier``, or ``frontier-gaps<s>`` for a ``gap_jitter``."""
    return "frontier" if not gap_jitter else f"frontier-gaps{gap_jitter:g}"


def write_frontier(out_dir, episodes: int = 300, progress: bool = False, gap_jitter: float = 0.0) -> dict:
    """Run :func:`cut_in_frontier` at medium density and write ``<stem>.md`` and ``<stem>.json`` (the rows,
    the command, the commit, the date, the wall time, the cores; stem :func:`frontier_name`) into ``out_dir``
    atomically; returns ``{"md", "json"} -> path``. ``gap_jitter`` > 0 drives scenes whose gaps differ
    (the environment's ``gap_jitter``); 0 is the paper's traffic."""
    import os
    import time
    from datetime import datetime, timezone
    from pathlib import Path

    from mergelab.training.checkpoint import atomic_write_json, atomic_write_text, git_commit
    from mergelab.training.provenance import invocation

    t0 = time.perf_counter()
    env_config = {"gap_jitter": float(gap_jitter)} if gap_jitter else None
    rows = cut_in_frontier(episodes=episodes, progress=progress, env_config=env_config)
    wall = time.perf_counter() - t0
    command, date = invocation(), datetime.now(timezone.utc).isoformat(timespec="seconds")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = frontier_name(gap_jitter)
    paths = {"md": out / f"{stem}.md", "json": out / f"{stem}.json"}
    atomic_write_text(paths["md"], frontier_markdown(rows, command, date, wall, gap_jitter))
    atomic_write_json(paths["json"], {"rows": rows, "density": "medium", "seed_base": FRONTIER_SEED_BASE,
                                      "gap_jitter": float(gap_jitter),
                                      "command": command, "commit": git_commit(), "date": date, "wall_time_s": wall,
                                      "cores": os.cpu_count()})
    return paths
