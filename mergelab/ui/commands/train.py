"""``mergelab train``: train one method of SPEC §6 (see :mod:`mergelab.run.train`)."""

from __future__ import annotations

import argparse
import sys

from mergelab.run.deferred import DeferredChoices, deferred_epilog



def _methods_epilog() -> str:
    from mergelab.run.train import METHODS

    return "methods: " + "; ".join(f"{m.name}: {m.description}" for m in METHODS.values())


def register(subparsers) -> None:
    # the methods (and torch beneath them) are imported only when train's own help or --algo needs them
    p = subparsers.add_parser(
        "train", help="train one method of the comparison (SACD presets, Dueling DQN, PPO) in the merge scenario",
        description="Train one method and write config.json, log.csv (one row per epoch), "
        "checkpoint.pt (everything, to resume) and policy.pt (the policy alone) to --out. "
        "eta is --cost-limit, or the fuzzy module's cost_limit(rho, --risk) of each episode's density "
        "(default --risk 50, a neutral user); the constraint-free methods (sacd, dueling-dqn, ppo) learn on "
        "reward - cost and only log it. The SACD presets and dueling-dqn are deterministic on the CPU for a "
        "given seed and --threads and resume exactly; ppo is Stable-Baselines3's (installed with the test "
        "extra) and its resume continues from the saved model but is not bit-exact.",
        formatter_class=deferred_epilog(_methods_epilog))
    p.add_argument("--algo", choices=DeferredChoices("mergelab.run.train", "METHODS"), metavar="METHOD",
                   help="method: %(choices)s (default sacd-lag-tm)")
    p.add_argument("--density", help="low, medium, high or a float rho in [0.5, 1] (default medium)")
    p.add_argument("--steps", type=int, help="environment steps in total (default 100000)")
    p.add_argument("--seed", type=int, help="seed (default 0)")
    p.add_argument("--out", help="output directory (new, or equal to --resume)")
    eta = p.add_mutually_exclusive_group()
    eta.add_argument("--cost-limit", type=float, help="a fixed cost limit eta")
    eta.add_argument("--risk", type=float, help="risk preference in %% for the fuzzy cost limit (default 50)")
    p.add_argument("--epoch-steps", type=int, help="environment steps per log row (default 1000)")
    p.add_argument("--checkpoint-every", type=int, help="environment steps between checkpoints (default 10000)")
    p.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its last checkpoint")
    p.add_argument("--threads", type=int, help="torch threads (default 1)")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="the method's hyperparameters (SACDConfig, DQNConfig or PPOConfig fields: "
                   "hidden_sizes=64,64 batch_size=128 learning_starts=500 n_steps=256 ...), shield=mpc|simple|none "
                   "for dueling-dqn and ppo, or env.KEY=VALUE environment overrides")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--risk-conditioned", action="store_true",
                   help="one policy for every user: eta (from a risk drawn per episode in [0, 100] %%) is part "
                   "of the policy's and critics' input, with a multiplier per eta bin (constrained SACD methods)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mergelab.run import train as T

    if args.resume:
        fixed = {"algo": args.algo, "density": args.density, "seed": args.seed, "cost_limit": args.cost_limit,
                 "risk": args.risk, "epoch_steps": args.epoch_steps, "threads": args.threads,
                 "risk_conditioned": args.risk_conditioned or None}
        given = sorted(k for k, v in fixed.items() if v is not None) + (["config"] if args.config else [])
        if given:
            raise ValueError(f"--resume continues the stored run; do not give {given} (only --steps, "
                             "--checkpoint-every, --quiet)")
        if args.out and args.out != args.resume:
            raise ValueError(f"--out {args.out!r} differs from --resume {args.resume!r}; a run continues in place")
        trainer = T.resume_trainer(args.resume, steps=args.steps, checkpoint_every=args.checkpoint_every)
        out = args.resume
    else:
        if not args.out:
            raise ValueError("--out DIR is required (or --resume DIR)")
        agent, env = T.parse_overrides(args.config)
        cfg = {k: v for k, v in {"algo": args.algo, "density": args.density, "steps": args.steps,
                                  "seed": args.seed, "cost_limit": args.cost_limit, "risk": args.risk,
                                  "epoch_steps": args.epoch_steps, "checkpoint_every": args.checkpoint_every,
                                  "threads": args.threads}.items() if v is not None}
        config = T.TrainConfig(**cfg, agent=agent, env=env, risk_conditioned=args.risk_conditioned)
        from pathlib import Path

        if (Path(args.out) / "checkpoint.pt").exists():
            raise ValueError(f"{Path(args.out) / 'checkpoint.pt'} exists; use --resume {args.out} or another --out")
        trainer = T.make_trainer(config, args.out)
        out = args.out
    try:
        result = trainer.run(quiet=args.quiet)
    except T.TrainingDiverged as err:
        print(f"mergelab train: {err}", file=sys.stderr)
        return 1
    last = result.log[-1] if result.log else {}
    print(f"{trainer.method.label}: {result.env_steps} env steps, {result.episodes} episodes, "
          f"{result.wall_time:.1f} s; wrote {out}/log.csv, checkpoint.pt, policy.pt"
          + (f"; last epoch success {last['success']:.2f}, cost {last['cost']:.3f}" if last else "")
          + (f", lambda {last['lambda']:.3f}" if last and last["lambda"] == last["lambda"] else ""))
    return 0
