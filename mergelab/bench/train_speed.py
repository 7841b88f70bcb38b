"""``mergelab bench train``: what training costs on top of the environment, measured in one run.

Three rates, alternating in rounds so that machine load affects them alike
(median over rounds), and one latency:

* **env** — decisions per second of the bare environment with random actions;
* **env + shield** — the same through the method's shield (when it has one);
* **training** — decisions per second of :class:`mergelab.training.offpolicy.OffPolicyTrainer` after
  learning starts: environment, shield, ``agent.act`` and the gradient updates
  of every step (one per step by default);
* **update** — median time of one ``SACD.update`` on a sampled batch (CPU time of the
  thread with one torch thread, and wall time).

The overhead ratio is env / training: how many times slower a training step
is than a bare environment step. The projected time of 100 k training steps is
``100000 / training rate``. For SACD the update is also set against its
**compute bound** (:mod:`mergelab.bench.update_cost`): the FLOP of the passes
the algorithm needs, at the throughput of a 256 x 256 x 256 matrix product
measured between the updates. The defaults use the paper's networks (2 x 256)
and batch (256) and finish in well under a minute.
"""

from __future__ import annotations

import time

import numpy as np


def register(subparsers) -> None:
    from mergelab.agents.sacd_config import UPDATE_PRECISIONS
    from mergelab.ui.deferred import DeferredChoices

    p = subparsers.add_parser(
        "train", help="training decisions/s vs environment-only decisions/s, time per gradient update",
        description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=DeferredChoices("mergelab.training.methods", "sacd_methods"), default="sacd-lag-tm",
                   metavar="METHOD", help="method: %(choices)s (default sacd-lag-tm)")
    p.add_argument("--decisions", type=int, default=150, help="decisions timed per rate per round (default 150)")
    p.add_argument("--rounds", type=int, default=2, help="alternating rounds; medians reported (default 2)")
    p.add_argument("--updates", type=int, default=50, help="gradient updates timed (default 50)")
    p.add_argument("--batch-size", type=int, default=256, help="minibatch (default 256, the paper's)")
    p.add_argument("--hidden", default="256,256", help="hidden layer widths (default 256,256, the paper's)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    p.add_argument("--update-precision", choices=UPDATE_PRECISIONS, default="float32",
                   help="precision of the update's hidden-layer products (default float32; the bound stays "
                        "float32's)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)


def measure(algo: str = "sacd-lag-tm", decisions: int = 150, rounds: int = 2, updates: int = 50,
            batch_size: int = 256, hidden: tuple[int, ...] = (256, 256), threads: int = 1, seed: int = 0,
            update_precision: str = "float32") -> dict:
    """Run the benchmark; returns the rates [decisions/s], ratio, update latency [s] and settings."""
    from mergelab.bench.update_cost import compute_bound, time_updates
    from mergelab.bench.env_speed import decisions_per_second
    from mergelab.training.config import TrainConfig
    from mergelab.core.checks import check_integer
    from mergelab.training.harness import deterministic_torch
    from mergelab.training.methods import sacd_methods
    from mergelab.training.offpolicy import OffPolicyTrainer as Trainer
    from mergelab.sim.factory import make_env

    for name, v in (("decisions", decisions), ("rounds", rounds), ("updates", updates)):
        check_integer(name, v, 1)
    if algo not in sacd_methods():
        raise ValueError(f"algo={algo!r}; expected one of {sacd_methods()} (the SACD update is what is timed)")
    config = TrainConfig(algo=algo, steps=10**9, seed=seed, threads=threads,
                         agent={"hidden_sizes": tuple(hidden), "batch_size": batch_size,
                               "learning_starts": batch_size, "update_precision": update_precision})
    trainer = Trainer(config, out=None)
    bare = make_env(config.density)
    shielded = make_env(config.density, shield=trainer.method.shield) if trainer.method.shield else None
    trainer.run(until=batch_size)  # warm-up: random actions fill the buffer, no updates timed
    agent, buffer = trainer.agent, trainer.buffer
    rates: dict[str, list[float]] = {"env": [], "env+shield": [], "training": []}
    for r in range(rounds):
        rates["env"].append(decisions_per_second(bare, decisions, seed + 1000 * r))
        if shielded is not None:
            rates["env+shield"].append(decisions_per_second(shielded, decisions, seed + 1000 * r))
        t0 = time.perf_counter()
        trainer.run(until=trainer.env_steps + decisions)
        rates["training"].append(decisions / (time.perf_counter() - t0))
    with deterministic_torch(threads):
        timing = time_updates(agent, buffer, batch_size, updates)
        bound = compute_bound(agent, batch_size, timing)
    med = {k: float(np.median(v)) if v else None for k, v in rates.items()}
    return {"env": med["env"], "env+shield": med["env+shield"], "training": med["training"],
            "overhead_ratio": med["env"] / med["training"], "update_s": timing["update_wall"],
            "update_p95_s": timing["update_wall_p95"], "hours_per_100k": 1e5 / med["training"] / 3600,
            "update_timing": timing, "compute_bound": bound,
            "algo": algo, "shield": trainer.method.shield, "hidden": tuple(hidden), "batch_size": batch_size,
            "update_precision": update_precision, "threads": threads,
            "gradient_steps_per_decision": agent.config.gradient_steps / agent.config.update_every, "rounds": rates}


def run(args) -> int:
    try:
        hidden = tuple(int(h) for h in str(args.hidden).split(","))
    except ValueError:
        raise ValueError(f"--hidden {args.hidden!r}; expected comma-separated widths like 256,256") from None
    res = measure(args.algo, args.decisions, args.rounds, args.updates, args.batch_size, hidden, args.threads,
                  args.seed, args.update_precision)
    print(f"{res['algo']} (shield {res['shield']}), networks {res['hidden']}, batch {res['batch_size']}, "
          f"{res['update_precision']} hidden-layer products, "
          f"{res['threads']} torch thread(s), {res['gradient_steps_per_decision']:g} update(s) per decision")
    print(f"environment only:        {res['env']:8.1f} decisions/s")
    if res["env+shield"] is not None:
        print(f"environment + shield:    {res['env+shield']:8.1f} decisions/s")
    bound, timing = res["compute_bound"], res["update_timing"]
    print(f"training (all of it):    {res['training']:8.1f} decisions/s   overhead ratio env/train "
          f"{res['overhead_ratio']:5.2f}x")
    print(f"100k training steps:     {res['hours_per_100k'] * 60:8.1f} min at this rate")
    print(f"passes of one update (batch {res['batch_size']}, layers from the observation through "
          f"{res['hidden']} to the actions):")
    for name, flop in bound["passes"]:
        print(f"  {name:44s} {flop / 1e9:7.3f} GFLOP")
    print(f"  {'total':44s} {bound['flop'] / 1e9:7.3f} GFLOP")
    print(f"matrix products (256x256x256, {res['threads']} thread(s)): {bound['matmul_flops'] / 1e9:6.1f} GFLOP/s "
          f"-> compute bound {bound['bound_s'] * 1e3:.2f} ms")
    cpu = f"{timing['update'] * 1e3:7.2f} ms CPU, " if res["threads"] == 1 else ""
    print(f"gradient update:         {cpu}{timing['update_wall'] * 1e3:7.2f} ms wall median "
          f"({timing['update_wall_p95'] * 1e3:.2f} ms p95)   {bound['ratio']:5.2f}x the bound")
    return 0
