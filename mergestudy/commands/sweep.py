"""``mergelab sweep``: train every (method, seed) of a grid, one process each (see :mod:`mergestudy.experiments.sweep`);
``--preset paper`` runs the paper's whole campaign (:mod:`mergestudy.experiments.campaign`)."""

from __future__ import annotations

import argparse
import shlex
import sys
import textwrap

from mergelab.ui.deferred import DeferredChoices, deferred_epilog

EXAMPLES = """examples:
  mergelab sweep --algos sacd,sacd-lag-tm --seeds 0-4 --steps 500000 --out runs/paper -- --epoch-steps 5000

the paper's campaign:
  mergelab sweep --preset paper --out runs/campaign --jobs 2 --dry-run
  mergelab sweep --preset paper --out runs/campaign --jobs 2
  mergelab sweep --preset paper --out runs/campaign --only results,dial --seeds 0-2
  mergelab sweep --preset paper --out /shared/campaign --backend ray --address HOST:6379
"""


def epilog() -> str:
    """The examples, and each preset campaign's groups (read from :mod:`mergestudy.experiments.campaign`)."""
    from mergestudy.experiments import campaign as C

    lines = [EXAMPLES]
    for name, c in C.CAMPAIGN_PRESETS.items():
        lines.append(textwrap.fill(f"--preset {name}: {len(c.specs('.'))} runs of {c.steps} env steps (evaluated greedily on "
                     f"{C.DURING_TRAINING['eval_episodes']} episodes every {C.DURING_TRAINING['eval_every']} steps "
                     f"during training), each then evaluated on {c.eval_episodes} episodes (seeds {c.seed_base} + i) "
                     f"at {', '.join(c.densities)} density into eval_<density>.json beside its policy. Its groups "
                     "(--only takes a group, a directory above groups, or a pattern):", 100))
        for g in c.groups:
            where = f"{g.name}/seed<k>" if g.flat else f"{g.name}/<method>/seed<k>"
            seeds = f"{g.seeds[0]}-{g.seeds[-1]}" if len(g.seeds) > 1 else str(g.seeds[0])
            lines.append(f"  {where:<34} {', '.join(g.methods)}; seeds {seeds}; {g.options()}")
    lines.append("Runs start seed-major (every group's seed 0, then seed 1, ...). Running the same command again\n"
                 "resumes; OUT/campaign.json records every run and the core-hours spent. --dry-run prints the\n"
                 "plan, each run's state (finished, evaluate, resume, new, blocked) and the core-hours to go.")
    return "\n".join(lines)


class _EpilogAsWritten(deferred_epilog(epilog)):
    """Wraps the description, keeps the (multi-line) epilog as written."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", allow_abbrev=False, help="train methods x seeds, one process per run, locally or on a Ray cluster",
        description="Train every (method, seed), one process and one torch thread each, in OUT/<method>/seed<k>/, "
        "JOBS at once (default: the machine's core count). A run that fails is reported (exit code, last "
        "stderr lines, OUT/sweep.json) and the others go on. Running the same command again resumes: "
        "finished runs are skipped, runs with a checkpoint continue with --resume. Arguments after `--` "
        "go to every fresh `mergelab train` (e.g. -- --config batch_size=64 --epoch-steps 500); --for METHOD ARGS "
        "adds arguments for one method only (methods take different --config keys). --preset paper runs the "
        "paper's whole campaign instead (below).",
        formatter_class=_EpilogAsWritten)
    p.add_argument("--preset", choices=DeferredChoices("mergestudy.experiments.campaign", "CAMPAIGN_PRESETS"), metavar="CAMPAIGN",
                   help="run a whole campaign: %(choices)s (excludes --algos, --steps, --density, --for and "
                   "train arguments)")
    p.add_argument("--only", help="with --preset: comma-separated groups (a name, a directory above groups, "
                   "or a pattern such as 'sensitivity/sigma*')")
    p.add_argument("--dry-run", action="store_true", help="print the plan (runs, their state, core-hours to go) "
                   "and exit; writes nothing")
    p.add_argument("--algos", help="comma-separated methods (mergelab train --algo names)")
    p.add_argument("--seeds", help="seeds: 0-4, 0,2,7 or 0-2,9 (default 0-4; with --preset: the campaign's, "
                   "or those of them given)")
    p.add_argument("--steps", type=int, help="environment steps per run")
    p.add_argument("--density", default="medium", help="training density (default medium, as the paper)")
    p.add_argument("--out", required=True, help="sweep (or campaign) directory")
    p.add_argument("--jobs", type=int, help="runs at once (default: os.cpu_count() locally; Ray: the cluster's CPUs)")
    p.add_argument("--backend", choices=DeferredChoices("mergestudy.experiments.sweep", "BACKENDS"), default="local",
                   metavar="BACKEND", help="%(choices)s: local processes (standard library) or Ray tasks "
                   "(pip install 'mergelab[ray]')")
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
    from mergelab.training.config import parse_overrides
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


def stop_on_signals() -> None:
    """Ctrl-C and ``kill`` (SIGTERM) both stop a sweep in order: each running run writes a checkpoint
    and the status file says so. A sweep started in the background by a non-interactive shell inherits
    SIGINT *ignored*, so Python's handler is put back explicitly."""
    import signal

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, interrupt)


def run(args: argparse.Namespace) -> int:
    if args.preset is not None:
        return run_preset(args)
    for name in ("only", "dry_run"):
        if getattr(args, name) not in (None, False):
            raise ValueError(f"--{name.replace('_', '-')} is for a campaign; give --preset too")
    for name in ("algos", "steps"):
        if getattr(args, name) is None:
            raise ValueError(f"--{name} is required (or --preset CAMPAIGN)")
    from mergestudy.experiments.sweep import SweepConfig, run_sweep

    from mergelab.training.provenance import invocation

    config = SweepConfig(algos=args.algos, seeds=args.seeds or "0-4", steps=args.steps, out=args.out,
                         density=args.density, jobs=args.jobs, backend=args.backend, address=args.address,
                         train=train_fields(args.extra, "--"), method_train=method_fields(args.method_extra),
                         command=invocation())
    stop_on_signals()
    try:
        result = run_sweep(config, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\nsweep interrupted; each running run wrote a checkpoint where it stopped. Run the same command "
              f"again to resume (status in {config.out / 'sweep.json'})", file=sys.stderr)
        return 130
    return report(result)


def run_preset(args: argparse.Namespace) -> int:
    """``--preset NAME``: check everything, then print the plan (``--dry-run``) or run the campaign."""
    from mergestudy.experiments import campaign as C
    from mergestudy.experiments import campaign_plan as CR
    from mergelab.training.provenance import invocation
    from mergestudy.experiments.sweep import parse_list, parse_seeds

    given = [f"--{n}" for n in ("algos", "steps") if getattr(args, n) is not None]
    given += ["--density"] if args.density != "medium" else []
    given += ["--for"] if args.method_extra else []
    given += ["train arguments after --"] if args.extra else []
    if given:
        raise ValueError(f"--preset {args.preset} sets every run itself; {', '.join(given)} cannot be given with it")
    only = None if args.only is None else parse_list(args.only, "--only")
    seeds = None if args.seeds is None else parse_seeds(args.seeds)
    plan = C.plan(C.CAMPAIGN_PRESETS[args.preset], args.out, only, seeds, args.jobs, args.backend, args.address,
                  command=invocation())
    if args.dry_run:
        print(CR.format_plan(plan, args.jobs), end="")
        return 0
    stop_on_signals()
    try:
        result = CR.run_campaign(plan, args.jobs, args.backend, args.address, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(f"\ncampaign interrupted; each running run wrote a checkpoint where it stopped. Run the same command "
              f"again to resume (status in {plan.out / C.CAMPAIGN_STATUS_FILE})", file=sys.stderr)
        return 130
    rc = report(result, "campaign")
    blocked = [n for n, r in result.records.items() if r["status"] == "blocked"]
    if blocked:
        print(f"  {len(blocked)} runs held back: " + "; ".join(f"{g}: {why}" for g, why in plan.blocked.items()),
              file=sys.stderr)
    return rc or (1 if blocked else 0)


def report(result, what: str = "sweep") -> int:
    """Print the outcome; 1 if a run failed."""
    n, failed = len(result.records), result.failed
    skipped = sum(r.get("action") == "skipped" for r in result.records.values())
    print(f"{what}: {len(result.finished)}/{n} runs finished ({skipped} already were), {len(failed)} failed; "
          f"status in {result.path}")
    for name in failed:
        rec = result.records[name]
        print(f"  {name}: exit code {rec['returncode']}; last stderr lines:", file=sys.stderr)
        for line in (rec.get("stderr_tail") or "").rstrip().splitlines()[-5:]:
            print(f"    {line}", file=sys.stderr)
    return 1 if failed else 0
