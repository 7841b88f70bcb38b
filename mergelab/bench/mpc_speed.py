"""``mergelab bench mpc``: how fast the MPC solves, against its baselines measured in the same run.

Five figures, each as median and p95 over the same set of problems:

* **warm** — :meth:`mergelab.sim.mpc.MPC.solve` on one MPC object (OSQP set up
  once, ``update`` + warm start), over a closed-loop sequence of problems;
* **fresh** — a new ``MPC`` (OSQP set up and factorised) for every problem, then solve;
* **scipy** — the same QP condensed to the controls and solved by scipy's
  ``lsq_linear`` (:meth:`~mergelab.sim.mpc.MPC.solve_dense`);
* **decision** — the end-to-end latency of one decision in the environment:
  ``predict`` of the decision, the shield check when :mod:`mergelab.sim.shield`
  exists (``ActionShield("mpc").check``, which runs the predict itself), and the five ``execute`` calls of the decision's simulation steps
  (simulation time excluded);
* **shield** — one decision of the paper's shield (``ActionShield("mpc").decide``)
  beside one of the horizon shield (:class:`mergelab.sim.horizon_shield.HorizonShield`,
  which predicts the agent's action and, when that is unsafe, every replacement),
  on the same states and actions.

Targets: warm solve <= 150 us median and at least 3x faster than the dense scipy solve of the
same QP; decision latency <= 1 ms median.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from mergelab.core import actions as A

if TYPE_CHECKING:  # highway-env and osqp are imported when a benchmark runs, not when `mergelab --help` lists it
    from mergelab.sim.mpc import MPCConfig

WARM_GOAL_US = 150.0
DECISION_GOAL_US = 1000.0
SCIPY_RATIO_GOAL = 3.0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "mpc",
        help="OSQP MPC: warm vs fresh vs scipy solve times, decision latency",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument("--problems", type=int, default=300, help="QPs in the closed-loop set (default 300)")
    parser.add_argument("--decisions", type=int, default=200, help="decisions timed in the environment (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.set_defaults(func=run)


def _stats(seconds) -> tuple[float, float]:
    us = np.asarray(seconds) * 1e6
    return float(np.median(us)), float(np.percentile(us, 95))


def collect_problems(n: int, seed: int = 0, config: MPCConfig | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` QPs ``(x0, ref_states)`` met by the MPC driving the ego with random decisions."""
    from highway_env.road.lane import StraightLane
    from highway_env.road.road import Road, RoadNetwork

    from mergelab.sim.mpc import MPC
    from mergelab.sim.vehicles import EgoVehicle

    rng = np.random.default_rng(seed)
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [1e5, 0.0], width=5.0))
    net.add_lane("a", "b", StraightLane([0.0, 5.0], [1e5, 5.0], width=5.0))
    road = Road(net, np_random=np.random.RandomState(seed))
    mpc = MPC(config)
    ego = EgoVehicle(road, [0.0, 5.0], 0.0, float(rng.uniform(17, 27)), target_lane_index=("a", "b", 1),
                     controller=mpc)
    road.vehicles.append(ego)
    problems = []
    orig = mpc.solve

    def record(x0, ref):
        problems.append((np.array(x0, dtype=float), np.array(ref, dtype=float)))
        return orig(x0, ref)

    mpc.solve = record
    step = 0
    while len(problems) < n:
        if step % 5 == 0:
            ego.decide(int(rng.integers(A.N_ACTIONS)))
        ego.act()
        ego.step(0.1)
        step += 1
    return problems[:n]


def time_solvers(problems, config: MPCConfig | None = None) -> dict[str, list[float]]:
    """Seconds per solve: warm (one object), fresh (new object each), scipy (dense).

    The three solve each problem in turn before the next problem, so that a change in
    machine load affects them alike (the warm object still meets the problems in sequence).
    """
    from mergelab.sim.mpc import MPC

    warm_mpc, dense = MPC(config), MPC(config)
    times = {"warm": [], "fresh": [], "scipy": []}
    for x0, ref in problems[:5]:  # let caches and the first factorisation settle
        warm_mpc.solve(x0, ref)
        dense.solve_dense(x0, ref)
    for x0, ref in problems:
        t0 = time.perf_counter()
        warm_mpc.solve(x0, ref)
        t1 = time.perf_counter()
        MPC(config).solve(x0, ref)
        t2 = time.perf_counter()
        dense.solve_dense(x0, ref)
        t3 = time.perf_counter()
        times["warm"].append(t1 - t0)
        times["fresh"].append(t2 - t1)
        times["scipy"].append(t3 - t2)
    return times


def _shield_check():
    """A callable ``check(env, action)`` from :mod:`mergelab.sim.shield` if it exists, else ``None``."""
    try:
        from mergelab.sim import shield
    except ImportError:
        return None
    cls = getattr(shield, "ActionShield", None)
    if cls is None:
        return None
    try:
        obj = cls(predictor="mpc")
    except Exception:  # noqa: BLE001 - unknown constructor: time without the shield
        try:
            obj = cls()
        except Exception:  # noqa: BLE001
            return None
    for name in ("check",):  # ActionShield.check(env, action) -> (safe action, situation)
        method = getattr(obj, name, None)
        if callable(method):
            return method
    return None


def time_decisions(n: int, seed: int = 0) -> tuple[list[float], bool, int]:
    """Seconds of MPC (and shield) work per decision in the environment, with random decisions.

    Returns the times, whether a shield check was included, and the MPC fallback count.
    """
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401 - registers the environment

    env = gym.make("mergelab/OnRampMerge-v0", config={"controller": "mpc", "predictor": "mpc"})
    rng = np.random.default_rng(seed)
    shield = _shield_check()
    use_shield = shield is not None
    times: list[float] = []
    _, _ = env.reset(seed=seed)
    mpc = env.unwrapped.vehicle.controller
    spent = [0.0]
    orig = mpc.execute

    def timed_execute(vehicle):
        t = time.perf_counter()
        out = orig(vehicle)
        spent[0] += time.perf_counter() - t
        return out

    mpc.execute = timed_execute
    while len(times) < n:
        action = int(rng.integers(A.N_ACTIONS))
        u = env.unwrapped
        t = time.perf_counter()
        if use_shield:  # the shield pre-executes the decision itself (MPC predict)
            try:
                action = shield(u, action)[0]
            except Exception:  # noqa: BLE001 - the shield's API differs: time without it
                use_shield = False
        if not use_shield:
            mpc.predict(u.vehicle, action)
        spent[0] = time.perf_counter() - t
        _, _, terminated, truncated, _ = env.step(action)
        times.append(spent[0])
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 31)))
            mpc = env.unwrapped.vehicle.controller
            if mpc.execute is not timed_execute:
                orig = mpc.execute
                mpc.execute = timed_execute
    fallbacks = mpc.fallback_count
    env.close()
    return times, use_shield, fallbacks


def time_shield_decisions(n: int, seed: int = 0) -> dict:
    """Seconds per shield decision of the paper's shield (MPC predictor) and of the horizon shield.

    Random decisions drive the environment (unshielded, so both shields see the same states); at each
    state both shields decide on the same random action, in alternating order (neither always finds
    the solver warm from the other). Returns ``{"paper": [...], "horizon": [...], "extra": k}``, ``k``
    the horizon decisions that predicted more than the agent's action (it was unsafe).
    """
    import gymnasium as gym

    import mergelab.sim.registration  # noqa: F401 - registers the environment
    from mergelab.sim.horizon_shield import HorizonShield
    from mergelab.sim.shield import ActionShield

    env = gym.make("mergelab/OnRampMerge-v0", config={"controller": "mpc", "predictor": "mpc"})
    rng = np.random.default_rng(seed)
    shields = {"paper": ActionShield("mpc"), "horizon": HorizonShield()}
    out: dict = {"paper": [], "horizon": [], "extra": 0}
    env.reset(seed=seed)
    for i in range(n):
        action = int(rng.integers(A.N_ACTIONS))
        u = env.unwrapped
        for name in (("paper", "horizon") if i % 2 == 0 else ("horizon", "paper")):
            t = time.perf_counter()
            decision = shields[name].decide(u, action)
            out[name].append(time.perf_counter() - t)
            if name == "horizon":
                out["extra"] += int(len(decision.assessments) > 1)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset(seed=int(rng.integers(1 << 31)))
    env.close()
    return out


def run(args) -> int:
    from mergelab.sim.mpc import MPCConfig

    if args.problems < 10:
        raise ValueError(f"--problems={args.problems}: expected at least 10")
    if args.decisions < 1:
        raise ValueError(f"--decisions={args.decisions}: expected at least 1")
    problems = collect_problems(args.problems, args.seed)
    times = time_solvers(problems)
    warm, fresh, scipy_ = (_stats(times[k]) for k in ("warm", "fresh", "scipy"))
    print(f"MPC QP (N={MPCConfig().horizon}, {len(problems)} closed-loop problems), microseconds per solve:")
    print(f"  {'':28s} {'median':>9s} {'p95':>9s}")
    print(f"  {'warm (OSQP update+warm)':28s} {warm[0]:9.1f} {warm[1]:9.1f}   goal <= {WARM_GOAL_US:.0f} median: "
          f"{'met' if warm[0] <= WARM_GOAL_US else 'MISSED'}")
    print(f"  {'fresh (OSQP setup+solve)':28s} {fresh[0]:9.1f} {fresh[1]:9.1f}   x{fresh[0] / warm[0]:.1f} of warm")
    print(f"  {'scipy (dense lsq_linear)':28s} {scipy_[0]:9.1f} {scipy_[1]:9.1f}   x{scipy_[0] / warm[0]:.2f} of warm, "
          f"goal >= x{SCIPY_RATIO_GOAL:.0f}: {'met' if scipy_[0] / warm[0] >= SCIPY_RATIO_GOAL else 'MISSED'}")
    dec, with_shield, fallbacks = time_decisions(args.decisions, args.seed)
    d = _stats(dec)
    what = "shield check (MPC predict) + 5 execute" if with_shield else "predict + 5 execute (no shield)"
    print(f"Decision latency ({what}, {len(dec)} decisions in the env), microseconds:")
    print(f"  median {d[0]:.1f}  p95 {d[1]:.1f}   goal <= {DECISION_GOAL_US:.0f} median: "
          f"{'met' if d[0] <= DECISION_GOAL_US else 'MISSED'}; paper's bound 50000 (x{50000 / d[0]:.0f})")
    print(f"  MPC fallbacks during the run: {fallbacks}")
    sh = time_shield_decisions(args.decisions, args.seed)
    paper, horizon = _stats(sh["paper"]), _stats(sh["horizon"])
    print(f"Shield decision latency (decide, same {len(sh['paper'])} states and actions), microseconds:")
    print(f"  {'paper (rules, MPC predictor)':28s} {paper[0]:9.1f} {paper[1]:9.1f}")
    print(f"  {'horizon (whole horizon)':28s} {horizon[0]:9.1f} {horizon[1]:9.1f}   x{horizon[0] / paper[0]:.1f} of the "
          f"paper's median; {sh['extra']} decisions unsafe (more actions predicted)")
    return 0
