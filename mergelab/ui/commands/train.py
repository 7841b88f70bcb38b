"""``mergelab train``: train one method of the comparison (see :mod:`mergelab.training.trainer`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mergelab.sim.shield_names import SHIELDS
from mergelab.ui.arguments import DENSITY_HELP
from mergelab.ui.deferred import DeferredChoices, deferred_epilog


def _methods_epilog() -> str:
    from mergelab.training.methods import METHODS

    return "methods: " + "; ".join(f"{m.name}: {m.description}" for m in METHODS.values())


def register(subparsers) -> None:
    # the methods (and torch beneath them) are imported only when train's own help or --algo needs them
    p = subparsers.add_parser(
        "train", allow_abbrev=False, help="train one method of the comparison (SACD variants, Dueling DQN, PPO) in the merge scenario",
        description="Train one method and write config.json, log.csv (one row per epoch), "
        "checkpoint.pt (everything, to resume) and policy.pt (the policy alone) to --out. "
        "eta is --cost-limit, or the fuzzy module's cost_limit(rho, --risk) of each episode's density "
        "(default --risk 50, a neutral user); the constraint-free methods (sacd, dueling-dqn, ppo) learn on "
        "reward - cost and only log it. The SACD variants and dueling-dqn are deterministic on the CPU for a "
        "given seed and --threads and resume exactly; ppo is Stable-Baselines3's (installed with the test "
        "extra) and its resume continues from the saved model but is not bit-exact.",
        formatter_class=deferred_epilog(_methods_epilog))
    p.add_argument("--algo", choices=DeferredChoices("mergelab.training.methods", "METHODS"), metavar="METHOD",
                   help="method: %(choices)s (default sacd-lag-tm)")
    p.add_argument("--density", help=f"{DENSITY_HELP} (default medium)")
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
                   f"hidden_sizes=64,64 batch_size=128 learning_starts=500 n_steps=256 ...), shield={'|'.join(SHIELDS)}|none "
                   "for dueling-dqn and ppo, or env.KEY=VALUE environment overrides")
    p.add_argument("--shield", choices=DeferredChoices("mergelab.training.config", "SHIELD_CHOICES"), metavar="SHIELD",
                   help="%(choices)s: the method's own shield (auto, default); a shielded SACD method may swap it "
                   "for another shield, dueling-dqn and ppo take none or any shield")
    p.add_argument("--eval-every", type=int, metavar="N",
                   help="greedy evaluation every N environment steps into eval_log.csv (default: never)")
    p.add_argument("--eval-episodes", type=int, metavar="K", help="episodes per evaluation (default 20)")
    p.add_argument("--force", action="store_true",
                   help="start afresh in an --out that already holds a run's files, overwriting them")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--collect", choices=DeferredChoices("mergelab.training.config", "COLLECT_MODES"), metavar="MODE",
                   help="sync (default: the paper's loop) or async (SACD methods: an actor process collects each "
                   "block of steps with the weights of one block earlier while the learner updates; the same "
                   "updates per step, reproducible, not the paper's loop)")
    p.add_argument("--block-steps", type=int, metavar="N", help="environment steps per block of --collect async "
                   "(default 100)")
    p.add_argument("--until-pass", action="store_true",
                   help="stop at the first confirmed pass of the pass mark (greedy, medium scenes: success >= 95 %%, "
                   "collisions <= 1 %%, mean cost <= eta on --pass-episodes fresh scenes, then on "
                   "--pass-confirm-episodes more), --steps being the cap; writes pass.json and pass_policy.pt")
    p.add_argument("--pass-every", type=int, metavar="N", help="environment steps between checks (default 2500)")
    p.add_argument("--pass-episodes", type=int, metavar="K", help="scenes of one check (default 100)")
    p.add_argument("--pass-confirm-episodes", type=int, metavar="K",
                   help="further scenes that confirm a check that passed (default 400)")
    p.add_argument("--pass-verdict-lag", type=int, metavar="N",
                   help="--collect async: steps after a check at which its verdict is read (default 1000)")
    p.add_argument("--pass-chunk-episodes", type=int, metavar="K",
                   help="scenes per evaluation chunk of a check, the unit after which a check can stop early "
                   "(default 50; smaller stops a failed check sooner, the verdict is the same)")
    p.add_argument("--pass-every-scene", action="store_true",
                   help="run every scene of every check (default: a check stops once its failures or collisions "
                   "rule a pass out; the verdict is the same)")
    p.add_argument("--risk-conditioned", action="store_true",
                   help="one policy for every user: eta (from a risk drawn per episode in [0, 100] %%) is part "
                   "of the policy's and critics' input, with a multiplier per eta bin (constrained SACD methods)")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    """The :class:`~mergelab.training.config.TrainConfig` of a fresh run's arguments (validated)."""
    from mergelab.training.config import TrainConfig, parse_overrides

    agent, env = parse_overrides(args.config)
    given = {"algo": args.algo, "density": args.density, "steps": args.steps, "seed": args.seed,
             "cost_limit": args.cost_limit, "risk": args.risk, "epoch_steps": args.epoch_steps,
             "checkpoint_every": args.checkpoint_every, "threads": args.threads, "shield": args.shield,
             "eval_every": args.eval_every, "eval_episodes": args.eval_episodes, "collect": args.collect,
             "block_steps": args.block_steps, "pass_every": args.pass_every, "pass_episodes": args.pass_episodes,
             "pass_confirm_episodes": args.pass_confirm_episodes, "pass_verdict_lag": args.pass_verdict_lag,
             "pass_chunk_episodes": args.pass_chunk_episodes}
    return TrainConfig(**{k: v for k, v in given.items() if v is not None}, agent=agent, env=env,
                       risk_conditioned=args.risk_conditioned, until_pass=args.until_pass,
                       pass_stop_early=not args.pass_every_scene)


RESUME_KEEPS = ("algo", "density", "seed", "cost_limit", "risk", "epoch_steps", "threads", "shield",
                "eval_every", "eval_episodes", "collect", "block_steps", "pass_every", "pass_episodes",
                "pass_confirm_episodes", "pass_verdict_lag", "pass_chunk_episodes")
"""Options a resumed run takes from its checkpoint (giving them is an error)."""


def run(args: argparse.Namespace) -> int:
    from mergelab.training import trainer as T

    if args.resume:
        given = sorted(k for k in RESUME_KEEPS if getattr(args, k) is not None)
        given += (["config"] if args.config else []) + (["risk-conditioned"] if args.risk_conditioned else [])
        given += ["until-pass"] if args.until_pass else []
        given += ["pass-every-scene"] if args.pass_every_scene else []
        given += ["force"] if args.force else []
        if given:
            raise ValueError(f"--resume continues the stored run; do not give {given} (only --steps, "
                             "--checkpoint-every, --quiet)")
        if args.out and Path(args.out).resolve() != Path(args.resume).resolve():
            raise ValueError(f"--out {args.out!r} differs from --resume {args.resume!r}; a run continues in place")
        trainer = T.resume_trainer(args.resume, steps=args.steps, checkpoint_every=args.checkpoint_every)
        out = args.resume
    else:
        if not args.out:
            raise ValueError("--out DIR is required (or --resume DIR)")
        config = config_from_args(args)
        T.check_fresh_out(args.out, force=args.force)
        trainer = T.make_trainer(config, args.out)
        out = args.out
    try:
        result = trainer.run(quiet=args.quiet)
    except T.TrainingDiverged as err:
        print(f"mergelab train: {err}", file=sys.stderr)
        return 1
    except T.TrainingInterrupted as err:
        print(f"mergelab train: {err}", file=sys.stderr)
        return 130
    passed = result.pass_mark
    if passed is not None:
        print(f"{trainer.method.label}: passed the pass mark at {passed['env_steps_to_pass']} env steps, "
              f"{passed['wall_time_to_pass']:.1f} s; wrote {out}/pass.json, pass_policy.pt" if passed["passed"] else
              f"{trainer.method.label}: no confirmed pass by the cap of {result.env_steps} env steps "
              f"({len(passed['checks'])} checks); wrote {out}/pass.json")
    last = result.log[-1] if result.log else {}
    print(f"{trainer.method.label}: {result.env_steps} env steps, {result.episodes} episodes, "
          f"{result.wall_time:.1f} s; wrote {out}/log.csv, checkpoint.pt, policy.pt"
          + (f"; last epoch success {last['success']:.2f}, cost {last['cost']:.3f}" if last else "")
          + (f", lambda {last['lambda']:.3f}" if last and last["lambda"] == last["lambda"] else ""))
    return 0
