"""``mergelab bench pass``: steps and wall time to the pass mark, the paper's loop against the two-core one.

For each seed (``--seeds 5``: 0-4) a run trains from scratch until its first confirmed pass of the pass
mark (:mod:`mergelab.training.passmark`: greedy on fresh medium scenes, success >= 95 %, collisions
<= 1 %, mean cost <= eta on 100 scenes, then on 400 more), or to the cap, once with ``collect="sync"``
(the paper's loop, evaluations in the loop, every scene of every check: the loop as it was before any
lever) and once with ``collect="async"`` (an actor process beside the learner, evaluations in their own
processes, a check stopped once its failures rule a pass out, in chunks of ``--async-chunk-episodes``
scenes, and the hyperparameters of ``--async-config`` on top of ``--config``), the same seed and cap, one
run at a time, which of the two goes first alternating from seed to seed so that a drift of the machine
affects both alike.

For every run it prints the steps to the pass and two wall times: *to the pass*, the run's own clock
(training and evaluation) when the pass was confirmed, and *of the run*, from building the trainer to
its return, which a learner waits for (the async run's process start-up included; the first async run
of a Python process also starts the forkserver). Then both modes' medians over the seeds (a run that
missed the cap counts as slower than every run that passed), how many seeds missed the cap, and the
ratio median(async) / median(sync) of the runs' wall times. A JSON report (``--json``) holds all of it
with the command, commit, date, wall time and core count. Runs are measured on whatever else the
machine is doing: run it alone.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from datetime import datetime, timezone

import numpy as np

MODES = ("sync", "async")
MAX_SEEDS = 1000
"""Most seeds of one benchmark."""


def register(subparsers) -> None:
    from mergelab.ui.deferred import DeferredChoices

    p = subparsers.add_parser(
        "pass", help="steps and wall time to the pass mark, --collect sync against async, over seeds",
        description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=DeferredChoices("mergelab.training.methods", "sacd_methods"), default="sacd-lag-tm",
                   metavar="METHOD", help="SACD method: %(choices)s (default sacd-lag-tm)")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1 (default 5)")
    p.add_argument("--cap", type=int, default=50_000, help="most environment steps of a run (default 50000)")
    p.add_argument("--every", type=int, default=2_500, help="environment steps between checks (default 2500)")
    p.add_argument("--eval-episodes", type=int, default=100, help="scenes of one check (default 100)")
    p.add_argument("--confirm-episodes", type=int, default=400, help="scenes of a confirmation (default 400)")
    p.add_argument("--block-steps", type=int, default=100, help="steps per block of the async runs (default 100)")
    p.add_argument("--verdict-lag", type=int, default=1_000,
                   help="steps after a check at which an async run reads its verdict (default 1000)")
    p.add_argument("--threads", type=int, default=1, help="torch threads of the learner (default 1)")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="the method's hyperparameters or env.KEY=VALUE, as for mergelab train")
    p.add_argument("--async-config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="hyperparameters of the async runs only, on top of --config (e.g. batch_size=64)")
    p.add_argument("--async-stop-early", action=argparse.BooleanOptionalAction, default=True,
                   help="the async runs stop a check once its failures rule a pass out (default: yes)")
    p.add_argument("--async-chunk-episodes", type=int, metavar="K",
                   help="scenes per evaluation chunk of the async runs' checks, after each of which a check can "
                   "stop (default: as the sync runs, TrainConfig's pass_chunk_episodes)")
    p.add_argument("--json", default="bench_pass.json", metavar="PATH",
                   help="where the report goes (default bench_pass.json)")
    p.set_defaults(func=run)


def configs(algo: str = "sacd-lag-tm", seeds: int = 5, cap: int = 50_000, every: int = 2_500,
            eval_episodes: int = 100, confirm_episodes: int = 400, block_steps: int = 100,
            verdict_lag: int = 1_000, threads: int = 1, agent: dict | None = None,
            env: dict | None = None, async_agent: dict | None = None,
            async_stop_early: bool = True, async_chunk_episodes: int | None = None) -> list[tuple[int, str, object]]:
    """``(seed, mode, TrainConfig)`` of every run in the order they run (all validated before any runs).

    The sync runs are the paper's loop with every scene of every check and the hyperparameters ``agent``;
    the async runs add ``async_agent``, stop a check early if ``async_stop_early`` and evaluate in chunks of
    ``async_chunk_episodes`` scenes (None: as the sync runs, in chunks of
    :class:`~mergelab.training.config.TrainConfig`'s default)."""
    from mergelab.training.config import TrainConfig

    default = TrainConfig.pass_chunk_episodes
    chunk = {"sync": default, "async": default if async_chunk_episodes is None else async_chunk_episodes}
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds {seeds!r}: expected an integer in 1..{MAX_SEEDS}")
    out = []
    for seed in range(seeds):
        for mode in MODES if seed % 2 == 0 else MODES[::-1]:
            out.append((seed, mode, TrainConfig(
                algo=algo, steps=cap, seed=seed, threads=threads, env=dict(env or {}),
                agent={**(agent or {}), **((async_agent or {}) if mode == "async" else {})},
                pass_stop_early=bool(async_stop_early) and mode == "async", pass_chunk_episodes=chunk[mode],
                collect=mode, block_steps=block_steps,
                until_pass=True, pass_every=every,
                pass_episodes=eval_episodes, pass_confirm_episodes=confirm_episodes, pass_verdict_lag=verdict_lag,
                epoch_steps=min(1_000, cap), checkpoint_every=cap)))
    return out


def run_once(config) -> dict:
    """Train one run to the pass mark (nothing written); its steps and wall times."""
    from mergelab.training.trainer import make_trainer

    t0 = time.perf_counter()
    result = make_trainer(config, out=None).run()
    wall = time.perf_counter() - t0
    p = result.pass_mark
    return {"seed": config.seed, "collect": config.collect, "passed": p["passed"],
            "env_steps_to_pass": p["env_steps_to_pass"], "wall_time_to_pass": p["wall_time_to_pass"],
            "run_wall_time": wall, "env_steps": result.env_steps, "checks": len(p["checks"]),
            "confirmations": sum(c["confirm"] is not None for c in p["checks"]),
            "evaluated_scenes": sum(c[k]["episodes"] for c in p["checks"] for k in ("check", "confirm") if c[k]),
            "evaluation_wall_time": sum(c["evaluation_wall_time"] for c in p["checks"])}


def median_or_missed(values: list[float | None]) -> float | None:
    """The median, a missed cap (None) counting as slower than every pass; None if that median missed."""
    m = float(np.median([math.inf if v is None else v for v in values]))
    return m if math.isfinite(m) else None


def summarise(runs: list[dict]) -> dict:
    out = {}
    for mode in MODES:
        rs = [r for r in runs if r["collect"] == mode]
        out[mode] = {"median_env_steps_to_pass": median_or_missed([r["env_steps_to_pass"] for r in rs]),
                     "median_wall_time_to_pass": median_or_missed(
                         [r["wall_time_to_pass"] if r["passed"] else None for r in rs]),
                     "median_run_wall_time": median_or_missed(
                         [r["run_wall_time"] if r["passed"] else None for r in rs]),
                     "missed_cap": sum(not r["passed"] for r in rs), "seeds": len(rs)}
    s, a = out["sync"]["median_run_wall_time"], out["async"]["median_run_wall_time"]
    out["ratio_run_wall_time"] = a / s if s and a else None
    s, a = out["sync"]["median_wall_time_to_pass"], out["async"]["median_wall_time_to_pass"]
    out["ratio_wall_time_to_pass"] = a / s if s and a else None
    return out


def _as_json(hyperparameters: dict) -> dict:
    """Hyperparameters as the report stores them (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in hyperparameters.items()}


def _fmt(x, unit: str = "") -> str:
    if x is None:
        return "missed cap"
    return f"{x:.0f}{unit}" if unit == "" else f"{x:.1f}{unit}"


def run(args) -> int:
    from mergelab.training import checkpoint as ckpt
    from mergelab.training.config import parse_overrides
    from mergelab.ui import arguments as C

    for flag, value, hi in (("--cap", args.cap, 10**9), ("--every", args.every, 10**9),
                            ("--eval-episodes", args.eval_episodes, C.MAX_EPISODES),
                            ("--confirm-episodes", args.confirm_episodes, C.MAX_EPISODES),
                            ("--block-steps", args.block_steps, 10**9), ("--verdict-lag", args.verdict_lag, 10**9),
                            ("--async-chunk-episodes", args.async_chunk_episodes, C.MAX_EPISODES)):
        if value is not None:
            C.integer(flag, value, 1, hi)
    C.integer("--seeds", args.seeds, 1, MAX_SEEDS)
    out = C.output_file("--json", args.json)
    agent, env = parse_overrides(args.config)
    async_agent, async_env = parse_overrides(args.async_config)
    if async_env:
        raise ValueError(f"--async-config {sorted('env.' + k for k in async_env)}: the environment is the same in "
                         "both modes (give env.KEY=VALUE with --config)")
    plan = configs(args.algo, args.seeds, args.cap, args.every, args.eval_episodes, args.confirm_episodes,
                   args.block_steps, args.verdict_lag, args.threads, agent, env, async_agent, args.async_stop_early,
                   args.async_chunk_episodes)
    chunk = next(c.pass_chunk_episodes for _, mode, c in plan if mode == "async")
    t0 = time.perf_counter()
    runs = []
    print(f"{args.algo}, {args.seeds} seed(s), cap {args.cap} steps, checks every {args.every} steps on "
          f"{args.eval_episodes} + {args.confirm_episodes} scenes; async blocks of {args.block_steps} steps, "
          f"verdicts {args.verdict_lag} steps after their check, checks stopped early: "
          f"{'yes' if args.async_stop_early else 'no'}, in chunks of {chunk} scenes, "
          f"hyperparameters {async_agent or 'as sync'}; "
          f"{os.cpu_count()} cores")
    print(f"{'seed':>4}  {'mode':5}  {'steps to pass':>13}  {'wall to pass':>12}  {'wall of run':>11}  checks  scenes")
    for seed, mode, config in plan:
        r = run_once(config)
        runs.append(r)
        print(f"{seed:>4}  {mode:5}  {_fmt(r['env_steps_to_pass']):>13}  "
              f"{_fmt(r['wall_time_to_pass'], ' s'):>12}  {r['run_wall_time']:9.1f} s  {r['checks']:>6}  "
              f"{r['evaluated_scenes']:>6}", flush=True)
    summary = summarise(runs)
    for mode in MODES:
        m = summary[mode]
        median = ("missed the cap" if m["median_env_steps_to_pass"] is None else
                  f"{m['median_env_steps_to_pass']:.0f} steps, {m['median_wall_time_to_pass']:.1f} s to the pass, "
                  f"{m['median_run_wall_time']:.1f} s per run")
        print(f"median {mode:5}: {median}; {m['missed_cap']}/{m['seeds']} seed(s) missed the cap")
    ratio = summary["ratio_run_wall_time"]
    print("ratio median(async) / median(sync), wall of the run: "
          + ("n/a (a median missed the cap)" if ratio is None else f"{ratio:.2f}x")
          + ("" if summary["ratio_wall_time_to_pass"] is None else
             f"; wall to the pass: {summary['ratio_wall_time_to_pass']:.2f}x"))
    report = {"command": ckpt.invocation(), "commit": ckpt.git_commit(),
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "wall_time_s": time.perf_counter() - t0, "cores": os.cpu_count(), "torch_threads": args.threads,
              "settings": {"algo": args.algo, "seeds": args.seeds, "cap": args.cap, "every": args.every,
                           "eval_episodes": args.eval_episodes, "confirm_episodes": args.confirm_episodes,
                           "block_steps": args.block_steps, "verdict_lag": args.verdict_lag,
                           "agent": _as_json(agent), "async_agent": _as_json(async_agent),
                           "async_stop_early": args.async_stop_early,
                           "async_chunk_episodes": chunk, "env": env},
              "runs": runs, **summary}
    C.make_parent(out)
    ckpt.atomic_write_json(out, report)
    print(f"wrote {out}")
    return 0


__all__ = ["configs", "median_or_missed", "run_once", "summarise"]
