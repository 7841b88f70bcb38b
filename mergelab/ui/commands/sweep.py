"""``mergelab sweep``: train every (method, seed) of a grid, one process each (see :mod:`mergelab.run.sweep`)."""

from __future__ import annotations

import argparse
import shlex
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", allow_abbrev=False, help="train methods x seeds, one process per run, locally or on a Ray cluster",
        description="Train every (method, seed), one process and one torch thread each, in OUT/<method>/seed<k>/, "
        "JOBS at once (default: the machine's core count). A run that fails is reported (exit code, last "
        "stderr lines, OUT/sweep.json) and the others go on. Running the same command again resumes: "
        "finished runs are skipped, runs with a checkpoint continue with --resume. Arguments after `--` "
        "go to every fresh `mergelab train` (e.g. -- --config batch_size=64 --epoch-steps 500); --for METHOD ARGS "
        "adds arguments for one method only (methods take different --config keys).",
        epilog="example: mergelab sweep --algos sacd,sacd-lag-tm --seeds 0-4 --steps 500000 --out runs/paper "
        "-- --epoch-steps 5000")
    p.add_argument("--algos", required=True, help="comma-separated methods (mergelab train --algo names)")
    p.add_argument("--seeds", default="0-4", help="seeds: 0-4, 0,2,7 or 0-2,9 (default 0-4)")
    p.add_argument("--steps", type=int, required=True, help="environment steps per run")
    p.add_argument("--density", default="medium", help="training density (default medium, as the paper)")
    p.add_argument("--out", required=True, help="sweep directory")
    p.add_argument("--jobs", type=int, help="runs at once (default: os.cpu_count() locally; Ray: the cluster's CPUs)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local processes (standard library) or Ray tasks (pip install 'mergelab[ray]')")
    p.add_argument("--address", help="Ray cluster address (default: start a local Ray instance)")
    p.add_argument("--for", dest="method_extra", nargs=2, action="append", default=[], metavar=("METHOD", "ARGS"),
                   help="extra mergelab train arguments for one method only, as one quoted string, e.g. "
                   "--for ppo '--config n_steps=256' (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("extra", nargs="*", metavar="-- TRAIN_ARGS", help="extra mergelab train arguments, after --")
    p.set_defaults(func=run)


OWN_OPTIONS = ("algo", "seed", "steps", "density", "out", "resume", "threads", "force")
"""``mergelab train`` options the sweep sets itself (they may not follow ``--`` or ``--for``)."""


def train_fields(argv: list[str], where: str) -> dict:
    """The TrainConfig fields that ``mergelab train`` arguments ``argv`` set, parsed by train's own parser.

    Raises
    ------
    ValueError
        If an argument is unknown, abbreviated, or one the sweep sets itself.
    """
    from mergelab.run.config import parse_overrides
    from mergelab.ui.commands import train

    parser = argparse.ArgumentParser(prog=f"mergelab sweep {where}", allow_abbrev=False, exit_on_error=False)
    subparsers = parser.add_subparsers(dest="command")
    train.register(subparsers)
    sub = subparsers.choices["train"]
    sub.exit_on_error = False
    try:
        args, unknown = sub.parse_known_args(argv)
    except argparse.ArgumentError as err:
        raise ValueError(f"{where}: {err}") from None
    if unknown:
        raise ValueError(f"{where}: unrecognised mergelab train argument(s) {unknown}")
    own = [f"--{k.replace('_', '-')}" for k in OWN_OPTIONS if getattr(args, k, None) not in (None, False)]
    if own:
        raise ValueError(f"{where}: {own} are set by the sweep itself (--algos, --seeds, --steps, --density, --out)")
    fields = {k: getattr(args, k) for k in ("cost_limit", "risk", "epoch_steps", "checkpoint_every", "shield",
                                            "eval_every", "eval_episodes") if getattr(args, k) is not None}
    if args.risk_conditioned:
        fields["risk_conditioned"] = True
    agent, env = parse_overrides(args.config)
    fields.update({k: v for k, v in (("agent", agent), ("env", env)) if v})
    return fields


def method_fields(pairs: list[list[str]]) -> dict[str, dict]:
    """``[["ppo", "--config n_steps=256"]]`` -> ``{"ppo": {"agent": {"n_steps": 256}}}`` (repeats add up)."""
    out: dict[str, list[str]] = {}
    for method, text in pairs:
        out.setdefault(method, []).extend(shlex.split(text))
    return {m: train_fields(argv, f"--for {m}") for m, argv in out.items()}


def run(args: argparse.Namespace) -> int:
    from mergelab.run.sweep import SweepConfig, run_sweep

    from mergelab.run.provenance import invocation

    config = SweepConfig(algos=args.algos, seeds=args.seeds, steps=args.steps, out=args.out, density=args.density,
                         jobs=args.jobs, backend=args.backend, address=args.address,
                         train=train_fields(args.extra, "--"), method_train=method_fields(args.method_extra),
                         command=invocation())
    try:
        result = run_sweep(config, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\nsweep interrupted; each running run wrote a checkpoint where it stopped. Run the same command "
              f"again to resume (status in {config.out / 'sweep.json'})", file=sys.stderr)
        return 130
    n, failed = len(result.records), result.failed
    skipped = sum(r.get("action") == "skipped" for r in result.records.values())
    print(f"sweep: {n - len(failed)}/{n} runs finished ({skipped} already were), {len(failed)} failed; "
          f"status in {result.path}")
    for name in failed:
        rec = result.records[name]
        print(f"  {name}: exit code {rec['returncode']}; last stderr lines:", file=sys.stderr)
        for line in (rec.get("stderr_tail") or "").rstrip().splitlines()[-5:]:
            print(f"    {line}", file=sys.stderr)
    return 1 if failed else 0
