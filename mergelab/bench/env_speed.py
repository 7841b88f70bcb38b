"""``mergelab bench env``: decisions per second of OnRampMerge-v0 against highway-env's merge-v0.

Both run in the same process, at the same frequencies (10 Hz simulation, 2 Hz
decisions), with random actions, alternating in rounds so that machine load
affects both alike. The ratio is what matters; absolute numbers depend on the machine.
"""

from __future__ import annotations

import time

import numpy as np

from mergelab.sim.env_config import CONTROLLERS


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "env", help="decisions/s of OnRampMerge-v0 vs highway-env's merge-v0",
        description="Measure decisions per second of mergelab/OnRampMerge-v0 and of highway-env's "
        "merge-v0 at 10 Hz simulation / 2 Hz decisions with random actions, in the same run, "
        "and print both and their ratio.")
    p.add_argument("--decisions", type=int, default=1500, help="decisions per environment per round (default 1500)")
    p.add_argument("--rounds", type=int, default=3, help="alternating rounds; the median is reported (default 3)")
    p.add_argument("--controller", choices=("default", *CONTROLLERS), default="default",
                   help="ego low-level controller of OnRampMerge-v0: %(choices)s (default: the env's default)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def decisions_per_second(env, n: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    episode = 0
    start = time.perf_counter()
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    return n / (time.perf_counter() - start)


def measure(decisions: int = 1500, rounds: int = 3, seed: int = 0, config: dict | None = None) -> dict:
    import gymnasium as gym
    import highway_env  # noqa: F401

    import mergelab  # noqa: F401

    ours = gym.make("mergelab/OnRampMerge-v0", config=config or {}).unwrapped
    theirs = gym.make("merge-v0", config={"simulation_frequency": 10, "policy_frequency": 2}).unwrapped
    rates = {"ours": [], "merge-v0": []}
    for r in range(rounds):
        rates["merge-v0"].append(decisions_per_second(theirs, decisions, seed + 1000 * r))
        rates["ours"].append(decisions_per_second(ours, decisions, seed + 1000 * r))
    med = {k: float(np.median(v)) for k, v in rates.items()}
    return {"ours": med["ours"], "merge-v0": med["merge-v0"], "ratio": med["ours"] / med["merge-v0"],
            "controller": ours.config["controller"], "rounds": rates}


def run(args) -> int:
    config = {} if args.controller == "default" else {"controller": args.controller}
    res = measure(args.decisions, args.rounds, args.seed, config)
    print(f"OnRampMerge-v0 ({res['controller']} ego, 12 vehicles): {res['ours']:8.1f} decisions/s")
    print(f"merge-v0 (highway-env, 5 vehicles):        {res['merge-v0']:8.1f} decisions/s")
    print(f"ratio ours / merge-v0:                     {res['ratio']:8.2f}x  (goal >= 2.5x)")
    return 0
