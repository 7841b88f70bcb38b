"""Running a campaign's plan, what it costs and how the plan reads: :func:`run_campaign`, the
core-hours spent and to go, and the plan as text (``mergelab sweep --preset NAME --dry-run``).
The campaign, its groups and its plan are :mod:`mergestudy.experiments.campaign`."""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path

from mergestudy.experiments.campaign import EPISODES_PER_CORE_S, STATES, CAMPAIGN_STATUS_FILE, STEPS_PER_CORE_S, Plan, runs_text
from mergestudy.paper.tables import DENSITIES
from mergelab.training.checkpoint import read_json
from mergestudy.experiments.seed_lists import seed_ranges
from mergestudy.experiments.sweep import SweepResult, run_specs
from mergelab.training.run_files import CONFIG_FILE, eval_file_name


def core_seconds(run_dir: str | os.PathLike, densities=DENSITIES) -> tuple[float, float]:
    """``(training, final evaluation)`` core-seconds a run spent, from its files: ``config.json``'s
    ``wall_time`` + ``eval_wall_time`` (summed over resumed segments) and each ``eval_<density>.json``'s
    ``wall_time_s``; one core per process."""
    d = Path(run_dir)
    cfg = read_json(d / CONFIG_FILE) or {}
    train = float(cfg.get("wall_time") or 0.0) + float(cfg.get("eval_wall_time") or 0.0)
    evals = 0.0
    for dens in densities:
        for path in [d / eval_file_name(dens), *sorted(d.glob(eval_file_name(f"r*_{dens}")))]:
            evals += float((read_json(path) or {}).get("wall_time_s") or 0.0)
    return train, evals


def estimate(p: Plan) -> dict:
    """Core-hours spent by the trained runs and still to go.

    Training goes at the rate measured on the trained runs of the plan (the method's own where it has
    some, else all of them), or :data:`STEPS_PER_CORE_S` when none has trained; evaluation at the rate of
    the evaluations made, or :data:`EPISODES_PER_CORE_S`.
    """
    c = p.campaign
    spent, steps, secs, ev_eps, ev_s, trained = 0.0, {}, {}, 0, 0.0, 0
    for e in p.entries:
        if e.state not in ("finished", "evaluate"):
            continue
        tr, ev = core_seconds(e.spec.out, c.densities)
        spent += tr + ev
        if tr > 0:
            trained += 1
            steps[e.spec.algo] = steps.get(e.spec.algo, 0) + e.spec.steps
            secs[e.spec.algo] = secs.get(e.spec.algo, 0.0) + tr
        ev_n = e.spec.evaluation["episodes"]
        made = len(c.densities) - len([m for m in e.missing if m in c.densities])
        if ev > 0 and made:
            ev_eps, ev_s = ev_eps + made * ev_n, ev_s + ev
    overall = sum(steps.values()) / sum(secs.values()) if secs else STEPS_PER_CORE_S
    eval_rate = ev_eps / ev_s if ev_s > 0 else EPISODES_PER_CORE_S
    todo = 0.0
    for e in p.entries:
        if e.state == "finished":
            continue
        rate = steps[e.spec.algo] / secs[e.spec.algo] if e.spec.algo in secs else overall
        train_left = 0 if e.state == "evaluate" else max(e.spec.steps - e.steps, 0)
        todo += train_left / rate + len(e.missing) * e.spec.evaluation["episodes"] / eval_rate
    return {"spent_core_hours": spent / 3600, "todo_core_hours": todo / 3600, "steps_per_core_s": overall,
            "trained_runs": trained, "episodes_per_core_s": eval_rate, "eval_measured": ev_s > 0}


def format_plan(p: Plan, jobs: int | None = None) -> str:
    """The plan as text: the groups, each run in start order with its state, and the compute estimate."""
    c = p.campaign
    first = p.entries[0].spec if p.entries else None
    during = (f" (during training: {first.train['eval_episodes']} evaluation episodes every "
              f"{first.train['eval_every']} steps)" if first and first.train.get("eval_every") else "")
    lines = [f"campaign {c.name} in {p.out}: {runs_text(len(p.entries))} of {c.steps} env steps{during}, each then "
             f"evaluated on {c.eval_episodes} episodes (seeds {c.seed_base} + i) at {', '.join(c.densities)} "
             "density", "", "groups:"]
    width = max([len(g.name) for g in p.groups()] + [5])
    for g in p.groups():
        counts = ", ".join(f"{p.count(st, g)} {st}" for st in STATES if p.count(st, g))
        seeds = seed_ranges(sorted({e.spec.seed for e in p.entries if e.group is g}))
        lines.append(f"  {g.name:<{width}}  {', '.join(g.methods)}; seeds {seeds}; {g.options()}: {counts}")
    lines += [f"  blocked {name}: {why}" for name, why in p.blocked.items()]
    lines += ["", "runs, in the order they start (seed-major):"]
    wname = max([len(e.spec.name) for e in p.entries] + [4])
    for i, e in enumerate(p.entries, 1):
        note = {"resume": f" from about {e.steps} of {e.spec.steps} steps",
                "evaluate": f" (trained; evaluations to make: {', '.join(e.missing)})",
                "blocked": f" (files reach {e.steps} of {e.spec.steps} steps)" if e.steps else ""}
        lines.append(f"  {i:3d}  {e.spec.name:<{wname}}  {e.state}{note.get(e.state, '')}")
    est = estimate(p)
    total = ", ".join(f"{p.count(st)} {st}" for st in STATES if p.count(st))
    rate = (f"{est['steps_per_core_s']:.1f} env steps per core-second (measured on the {est['trained_runs']} "
            f"trained run{'s' if est['trained_runs'] != 1 else ''} here, per method where it has some)"
            if est["trained_runs"] else
            f"{est['steps_per_core_s']:.0f} env steps per core-second (stated default; no run here is trained)")
    erate = f"{est['episodes_per_core_s']:.1f} evaluation episodes per core-second " + \
        ("(measured here)" if est["eval_measured"] else "(stated default)")
    lines += ["", f"total: {runs_text(len(p.entries))}: {total}",
              f"compute: {est['spent_core_hours']:.1f} core-hours spent by the trained runs; about "
              f"{est['todo_core_hours']:.1f} core-hours to go at {rate} and {erate}"
              + (f"; {jobs} runs at once on {jobs} free cores: about {est['todo_core_hours'] / jobs:.1f} h"
                 if jobs else "")]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- running it
def compute(records: dict[str, dict], densities) -> dict:
    """The core-hours of the finished runs (each record's ``train_core_s`` / ``eval_core_s``, read once)."""
    train = evals = 0.0
    n = 0
    for r in records.values():
        if r.get("status") != "finished":
            continue
        if "train_core_s" not in r:
            r["train_core_s"], r["eval_core_s"] = core_seconds(r["dir"], densities)
        train, evals, n = train + r["train_core_s"], evals + r["eval_core_s"], n + 1
    return {"finished_runs": n, "core_hours": (train + evals) / 3600, "training_core_hours": train / 3600,
            "evaluation_core_hours": evals / 3600, "cores_per_run": 1}


def run_campaign(p: Plan, jobs: int | None = None, backend: str = "local", address: str | None = None,
                 progress: bool = True) -> SweepResult:
    """Run (or resume) the plan ``p`` from :func:`plan`; returns when every run has finished, failed or is
    held back. ``OUT/campaign.json`` holds every run's record and the core-hours of the finished runs.

    Raises
    ------
    ValueError
        For the Ray backend without Ray.
    """
    p.out.mkdir(parents=True, exist_ok=True)
    runnable = [e.spec for e in p.entries if e.state != "blocked"]
    held = {e.spec.name: {"name": e.spec.name, "algo": e.spec.algo, "seed": e.spec.seed, "dir": e.spec.out,
                          "status": "blocked", "reason": p.blocked[e.group.name], "launches": 0}
            for e in p.entries if e.state == "blocked"}
    c = p.campaign
    doc = {"campaign": {**asdict(c), "groups": [asdict(g) for g in p.groups()]}, "out": str(p.out), "jobs": jobs,
           "address": address, "command": p.entries[0].spec.command if p.entries else ""}
    return run_specs(runnable, p.out / CAMPAIGN_STATUS_FILE, doc, backend, jobs, address, progress, held,
                     extra=lambda records: {"compute": compute(records, c.densities)})


__all__ = ["compute", "core_seconds", "estimate", "format_plan", "run_campaign"]
