"""``mergelab bench lattice``: planning time per decision of the lattice planner, against the env step.

Runs whole episodes of :class:`mergelab.agents.lattice.LatticePlanner` as the
policy and times, for every decision, the planning (sampling, checks, cost and
the action mapping, :attr:`LatticePlanner.planning_times`) and, as the
baseline measured in the same run, the environment's step of that decision
(five simulation steps with the MPC driving the ego). It prints median, p95 and
mean of both, their ratio, and the episodes' success / collision rates and
fallbacks (decisions with no feasible candidate).
"""

from __future__ import annotations

import time

import numpy as np

from mergelab.core.checks import check_integer
from mergelab.sim.density import DENSITY_NAMES
from mergelab.training.seeds import FINAL_EVAL_SEED_BASE


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "lattice", help="lattice planner: planning time per decision vs the env step",
        description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("--episodes", type=int, default=20, help="episodes per density (default 20)")
    p.add_argument("--density", nargs="+", default=list(DENSITY_NAMES),
                   help=f"density presets or rho values (default: {' '.join(DENSITY_NAMES)})")
    p.add_argument("--seed", type=int, default=FINAL_EVAL_SEED_BASE,
                   help=f"episode i uses seed SEED + i (default {FINAL_EVAL_SEED_BASE})")
    p.set_defaults(func=run)


def _stats(seconds) -> dict[str, float]:
    ms = np.asarray(seconds, dtype=float) * 1e3
    return {"median_ms": float(np.median(ms)), "p95_ms": float(np.percentile(ms, 95)), "mean_ms": float(ms.mean())}


def measure(density="low", episodes: int = 20, seed: int = FINAL_EVAL_SEED_BASE, config=None) -> dict:
    """Run ``episodes`` episodes at ``density`` with the planner; timings and outcomes."""
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401
    from mergelab.agents.lattice import LatticePlanner

    check_integer("episodes", episodes, 1)
    env = gym.make("mergelab/OnRampMerge-v0", config={"density": density})
    base = env.unwrapped
    planner = LatticePlanner(config)
    step_times, rows = [], []
    for i in range(episodes):
        env.reset(seed=seed + i)
        done, cost, info = False, 0.0, {}
        while not done:
            action = planner(base)
            t0 = time.perf_counter()
            _, _, terminated, truncated, info = env.step(action)
            step_times.append(time.perf_counter() - t0)
            cost += info["cost"]
            done = terminated or truncated
        rows.append({"success": info["success"], "crashed": info["crashed"], "time": info["time"], "cost": cost})
    env.close()
    succ = [r["time"] for r in rows if r["success"]]
    plan, step = _stats(planner.planning_times), _stats(step_times)
    return {"density": density, "episodes": episodes, "planning": plan, "env_step": step,
            "ratio_median": plan["median_ms"] / step["median_ms"],
            "success_rate": 100.0 * float(np.mean([r["success"] for r in rows])),
            "collision_rate": float(np.mean([r["crashed"] for r in rows])),
            "average_cost": float(np.mean([r["cost"] for r in rows])),
            "average_time": float(np.mean(succ)) if succ else None,
            "decisions": planner.decisions, "fallbacks": planner.fallbacks}


def run(args) -> int:
    for density in args.density:
        try:
            density = float(density)
        except ValueError:
            pass
        r = measure(density, args.episodes, args.seed)
        p, s = r["planning"], r["env_step"]
        t = "n/a" if r["average_time"] is None else f"{r['average_time']:.2f} s"
        print(f"{r['density']}: {r['episodes']} episodes, success {r['success_rate']:.1f} %, "
              f"collision {r['collision_rate']:.3f}, cost {r['average_cost']:.3f}, time {t}, "
              f"fallbacks {r['fallbacks']}/{r['decisions']} decisions")
        print(f"  planning per decision  median {p['median_ms']:7.2f} ms  p95 {p['p95_ms']:7.2f} ms  "
              f"mean {p['mean_ms']:7.2f} ms")
        print(f"  env step (baseline)    median {s['median_ms']:7.2f} ms  p95 {s['p95_ms']:7.2f} ms  "
              f"mean {s['mean_ms']:7.2f} ms   ratio planning/step {r['ratio_median']:.2f}x")
    return 0
