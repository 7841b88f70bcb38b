"""``mergelab render``: write a GIF of one episode."""

from __future__ import annotations

import os

from mergelab.sim.shield_names import SHIELDS
from mergelab.ui import arguments as C
from mergelab.training.run_files import POLICY_FILE

POLICIES = ("idle", "random", "gap")
MAX_FPS = 100


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "render", help="render one episode to a GIF (headless)",
        description="Run one episode of the merge scenario and write it as an animated GIF. "
        "Policies: idle (never merges), random, gap (the hand-written gap-merging driver), "
        "or --policy PATH to a trained policy (policy.pt or checkpoint.pt of mergelab train, or its run "
        "directory); a risk-conditioned policy needs --risk.")
    p.add_argument("--policy", default="idle", help=f"one of {', '.join(POLICIES)} or a checkpoint path (default idle)")
    p.add_argument("--density", default="medium", help=f"{C.DENSITY_HELP} (default medium)")
    p.add_argument("--seed", type=int, default=0, help=f"episode seed in 0..{C.MAX_SEED} (default 0)")
    p.add_argument("--out", default="merge.gif", help="output GIF path (default merge.gif)")
    p.add_argument("--fps", type=int, default=10,
                   help=f"frames per second of the GIF, 1..{MAX_FPS} (default 10, real time)")
    p.add_argument("--shield", choices=("none", *SHIELDS), default="none",
                   help="%(choices)s: wrap the environment in this shield (default none)")
    p.add_argument("--risk", type=float, help="the user's risk preference in %% (0..100); required by a "
                   "risk-conditioned policy, whose eta input it sets (as mergelab evaluate --risk)")
    p.set_defaults(func=run)


def make_policy(name: str, seed: int, risk: float | None = None):
    from mergelab.core import actions as A
    from mergelab.agents.policies import GapMergePolicy, always, random_policy

    if name == "idle":
        return always(A.IDLE)
    if name == "random":
        return random_policy(seed)
    if name == "gap":
        return GapMergePolicy()
    if os.path.exists(name):
        from mergelab.training.evaluation import load_policy_fn

        return load_policy_fn(name, risk=risk)
    raise ValueError(f"--policy {name!r} is neither one of {list(POLICIES)} nor an existing checkpoint path")


def check(args) -> None:
    """Every argument, before anything runs or is written."""
    policy = None
    if args.policy not in POLICIES:
        if not os.path.exists(args.policy):
            raise ValueError(f"--policy {args.policy!r}: expected one of {list(POLICIES)} or an existing "
                             "policy file or run directory")
        policy = os.path.join(args.policy, POLICY_FILE) if os.path.isdir(args.policy) else args.policy
        C.existing_file("--policy", policy)
    args.density = C.density("--density", args.density)
    C.seed("--seed", args.seed)
    C.integer("--fps", args.fps, 1, MAX_FPS)
    C.optional(C.risk, "--risk", args.risk)
    C.output_file("--out", args.out, inputs=[policy])


def run(args) -> int:
    check(args)
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    import gymnasium as gym

    import mergelab  # noqa: F401
    from mergelab.ui.plots import road as plots

    policy = make_policy(args.policy, args.seed, args.risk)  # a bad file is refused before the episode runs
    # a trained policy brings the method's part of its training environment (its shield's look-ahead)
    config = {"density": args.density, **getattr(policy, "env_config", {})}
    env = gym.make("mergelab/OnRampMerge-v0", render_mode="rgb_array", config=config)
    if args.shield != "none":
        from mergelab.sim.horizon_shield import wrap_shield

        env = wrap_shield(env, args.shield)
    frames, summary = plots.record_episode(env, policy, seed=args.seed)
    path = plots.save_gif(frames, args.out, fps=args.fps)
    outcome = "success" if summary["success"] else ("crash" if summary["crashed"] else "no success")
    print(f"wrote {path} ({len(frames)} frames): {outcome}, t={summary['time']:.1f} s, "
          f"return={summary['return']:.2f}, cost={summary['cost']:.2f}")
    return 0
