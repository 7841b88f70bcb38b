"""Committing a campaign's finished runs: their small files into ``data/`` and the provenance table ``runs.md``.

``mergelab collect CAMPAIGN_DIR --into data`` (:mod:`mergestudy.commands.collect`) does three things:

* :func:`finished_runs`: the runs of the paper's campaign (:data:`mergestudy.experiments.campaign.PAPER`) under
  ``CAMPAIGN_DIR`` that are trained to the budget *and* fully evaluated, i.e. whose state in
  :func:`mergestudy.experiments.campaign.plan` is ``"finished"`` (the sweep's marker ``done.json`` reaches the budget,
  ``policy.pt`` exists and no final evaluation is missing, :func:`mergestudy.experiments.worker.missing_evaluations`).
* :func:`collect`: each such run's small files (:func:`small_files`: the marker, the policy, the
  configuration, the two logs and the final evaluations) copied into ``INTO/<the same relative path>/``,
  each written atomically; nothing else (``checkpoint.pt``, ``*.out``, ``*.err``) is copied. Each
  evaluation's ``"policy"`` field is rewritten to the policy's path relative to the repository holding
  ``INTO`` (``data/results/sacd/seed2/policy.pt``). A destination whose ``policy.pt`` differs from the
  run's is a *conflict* and is left untouched; files already there are never overwritten (identical ones
  are skipped, differing ones are kept and named); missing ones are added.
* :func:`runs_table`: ``runs.md``, one row per committed training run (:func:`table_runs`) with its
  command, commit, start, training and evaluation wall time and cores, all read from its files.

Example::

    mergelab collect runs/campaign --into data --dry-run
    mergelab collect runs/campaign --into data
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from mergelab.training.checkpoint import nan_to_none, atomic_write_bytes, atomic_write_text, read_json
from mergestudy.experiments.sweep import MARKER
from mergelab.training.run_files import CONFIG_FILE, EVAL_LOG_FILE, LOG_FILE, POLICY_FILE, eval_file_name

RUNS_FILE = "runs.md"
"""The provenance table :func:`runs_table` writes, in the data directory."""
COLLECTED_FILES = (POLICY_FILE, CONFIG_FILE, LOG_FILE, EVAL_LOG_FILE)
"""A run's small files besides its final evaluations and the sweep's marker (written last): the files of
:data:`mergelab.training.run_files.RUN_FILES` except the checkpoint."""
ACTIONS = ("copied", "skipped", "conflict")
"""What :func:`collect` did with a run."""
RUNS_HEADER = """# Provenance of every committed training run

Generated from each run's `config.json` (training: command, commit, date, wall time, cores; a resumed run
lists each segment's command) and its `eval_<density>.json` files (each names its own command and commit).
Wall times were measured with other runs sharing the machine's two cores.

| run | training command | commit | started (UTC) | training wall time | final evaluations | cores |
|---|---|---|---|---|---|---|
"""


def _campaign():
    from mergestudy.experiments.campaign import CAMPAIGN_PRESETS

    return CAMPAIGN_PRESETS["paper"]


def _key(path: Path) -> tuple[str, ...]:
    """Sort key of run directories: part by part, so that ``sacd/seed0`` comes before ``sacd-lag/seed0``."""
    return Path(path).parts


def small_files(densities=None) -> list[str]:
    """The names of the files :func:`collect` copies from a run directory, in the order it writes them.

    Parameters
    ----------
    densities : sequence of str, optional
        Densities of the final evaluations (default the paper campaign's: high, medium, low); their files
        are named as :func:`mergestudy.experiments.worker.eval_file` names them.
    """
    from mergestudy.experiments.worker import eval_file

    densities = _campaign().densities if densities is None else densities
    return [*COLLECTED_FILES, *(eval_file("", d).name for d in densities), MARKER]


def finished_runs(campaign_dir: str | os.PathLike) -> list[Path]:
    """The run directories under ``campaign_dir`` that are finished and fully evaluated.

    A run counts when its state in the paper campaign's plan (:func:`mergestudy.experiments.campaign.plan`) is
    ``"finished"``: trained to the budget (``policy.pt`` and the marker ``done.json``) with every final
    evaluation present and matching. Runs still to evaluate, resume or start are left out.

    Parameters
    ----------
    campaign_dir : path-like
        A ``mergelab sweep --preset paper --out`` directory.

    Returns
    -------
    list of pathlib.Path
        Absolute run directories, ordered by their path below ``campaign_dir``.

    Raises
    ------
    ValueError
        If ``campaign_dir`` is a file or holds a plain sweep (see :func:`mergestudy.experiments.campaign.plan`).
    """
    from mergestudy.experiments.campaign import plan

    p = plan(_campaign(), campaign_dir)
    return sorted((Path(e.spec.out) for e in p.entries if e.state == "finished"),
                  key=lambda d: _key(d.relative_to(p.out)))


@dataclass
class Collected:
    """What :func:`collect` did with one run.

    Attributes
    ----------
    run : str
        The run's path below the campaign directory (and below ``into``), e.g. ``"results/sacd/seed2"``.
    action : str
        ``"copied"`` (at least one file written, or to write in a dry run), ``"skipped"`` (everything
        already there) or ``"conflict"`` (the destination's ``policy.pt`` differs; nothing written).
    reason : str
        Why, in words.
    files : list of str
        The files written (in a dry run: to write).
    kept : list of str
        Files already in the destination that differ from the run's and were left as they are.
    """

    run: str
    action: str
    reason: str
    files: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)


def repository_root(path: str | os.PathLike) -> Path:
    """The nearest directory at or above ``path`` holding ``.git``; else ``path``'s parent (so that an
    evaluation copied into ``ROOT/data`` names ``data/...``)."""
    p = Path(path).resolve()
    for d in (p, *p.parents):
        if (d / ".git").exists():
            return d
    return p.parent


def _json_bytes(obj) -> bytes:
    """``obj`` as :func:`mergelab.training.checkpoint.atomic_write_json` writes it."""
    return (json.dumps(nan_to_none(obj), indent=2, sort_keys=False) + "\n").encode("utf-8")


def _contents(src: Path, names: list[str], policy: str) -> dict[str, bytes]:
    """The bytes each file of ``src`` gets in the destination (evaluations with ``"policy"`` rewritten)."""
    out = {}
    for name in names:
        data = (src / name).read_bytes()
        if name.startswith("eval_") and name.endswith(".json"):
            rep = json.loads(data)
            if not isinstance(rep, dict):
                raise ValueError(f"{src / name}: expected an evaluation report (a JSON object)")
            data = _json_bytes({**rep, "policy": policy})
        out[name] = data
    return out


def _collect_one(src: Path, rel: Path, into: Path, root: Path, names: list[str], dry_run: bool) -> Collected:
    dst = into / rel
    run = rel.as_posix()
    if dst.exists() and not dst.is_dir():
        return Collected(run, "conflict", f"{dst} is a file; left as it is")
    theirs = dst / POLICY_FILE
    if theirs.is_file() and theirs.read_bytes() != (src / POLICY_FILE).read_bytes():
        return Collected(run, "conflict", f"{theirs} differs from {src / POLICY_FILE}; nothing written (move one "
                         "of them away to collect this run)")
    # a risk-conditioned run's evaluations at further risk preferences (eval_r<risk>_<density>.json) too
    extras = sorted(f.name for f in src.glob(eval_file_name("r*_*")) if f.name not in names)
    names = [*names[:-1], *extras, names[-1]]
    present = [n for n in names if (src / n).is_file()]
    policy = (into.resolve() / rel / POLICY_FILE).relative_to(root).as_posix()
    contents = _contents(src, present, policy)
    todo = [n for n in present if not (dst / n).exists()]
    kept = [n for n in present if (dst / n).exists() and (dst / n).read_bytes() != contents[n]]
    note = (f"; kept {', '.join(kept)} already there (differs from the run's; left as it is)" if kept else "")
    if not todo:
        return Collected(run, "skipped", ("already there" if not kept else "nothing missing") + note, [], kept)
    if not dry_run:
        dst.mkdir(parents=True, exist_ok=True)
        for n in todo:  # in small_files' order: the policy first (evaluations newer than it), the marker last
            atomic_write_bytes(dst / n, lambda f, data=contents[n]: f.write(data))
    verb = "would write" if dry_run else "wrote"
    return Collected(run, "copied", f"{verb} {len(todo)} file{'s' if len(todo) != 1 else ''}: {', '.join(todo)}"
                     + note, todo, kept)


def collect(campaign_dir: str | os.PathLike, into: str | os.PathLike = "data", dry_run: bool = False
            ) -> list[Collected]:
    """Copy the small files of every finished run under ``campaign_dir`` into ``into/<relative path>/``.

    Each file is written atomically (a temporary file in the destination directory, then
    :func:`os.replace`); files already there are never overwritten. A destination with another
    ``policy.pt`` is a conflict and gets nothing. Each ``eval_<density>.json`` is written with its
    ``"policy"`` field set to the policy's path relative to the repository holding ``into``
    (:func:`repository_root`), e.g. ``data/results/sacd/seed2/policy.pt``.

    Parameters
    ----------
    campaign_dir : path-like
        The campaign's directory (``mergelab sweep --preset paper --out``).
    into : path-like
        The data directory (created if missing, unless ``dry_run``).
    dry_run : bool
        Decide and report, write nothing.

    Returns
    -------
    list of Collected
        One per finished run, in the order of :func:`finished_runs`.
    """
    campaign = Path(campaign_dir).resolve()
    into = Path(into)
    root = repository_root(into)
    names = small_files()
    return [_collect_one(d, d.relative_to(campaign), into, root, names, dry_run) for d in finished_runs(campaign)]


# ---------------------------------------------------------------- runs.md
def _final_evaluations(d: Path, densities) -> list[dict] | None:
    from mergestudy.experiments.worker import eval_file

    reps = [read_json(eval_file(d, dens)) for dens in densities if eval_file(d, dens).is_file()]
    return [r for r in reps if isinstance(r, dict)] or None


def table_runs(data_dir: str | os.PathLike) -> list[Path]:
    """The training runs :func:`runs_table` lists: every directory under ``data_dir`` holding ``policy.pt``
    and a ``config.json`` from ``mergelab train`` with its training record (``segments`` and ``wall_time``)
    and at least one final evaluation ``eval_<density>.json`` (the campaign's runs have one per density,
    the risk dial's and the pilots' often one, at medium density).

    Left out: runs of an earlier mergelab whose ``config.json`` has no ``wall_time`` (``risk/``).
    """
    data = Path(data_dir)
    densities = _campaign().densities
    found = []
    for cfg_path in data.rglob(CONFIG_FILE):
        d = cfg_path.parent
        cfg = read_json(cfg_path)
        if not (d / POLICY_FILE).is_file() or not isinstance(cfg, dict):
            continue
        if not cfg.get("segments") or cfg.get("wall_time") is None or _final_evaluations(d, densities) is None:
            continue
        found.append(d)
    return sorted(found, key=lambda d: _key(d.relative_to(data)))


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def _started(date: str) -> str:
    t = datetime.fromisoformat(date)
    t = t.astimezone(timezone.utc) if t.tzinfo else t
    return t.strftime("%Y-%m-%d %H:%M")


def _dedupe(items) -> list:
    return list(dict.fromkeys(i for i in items if i))


def run_row(run_dir: str | os.PathLike, name: str) -> str:
    """One row of ``runs.md`` for the run in ``run_dir``, listed as ``name``.

    Cells: the training command (each segment's, in order, joined by ``;``), its commits (the newest first,
    7 characters), the first segment's start (UTC, to the minute), the training wall time with the time of
    the evaluations during training (``config.json``: ``wall_time``, ``eval_wall_time``), the summed
    ``wall_time_s`` of the final evaluations with their count and size (the size every one has at least),
    and the cores.
    """
    d = Path(run_dir)
    cfg = read_json(d / CONFIG_FILE) or {}
    segs = cfg.get("segments") or []
    command = " ; ".join(str(s.get("command", "")) for s in segs)
    commits = ", ".join(c[:7] for c in _dedupe([cfg.get("commit"), *(s.get("commit") for s in reversed(segs))]))
    started = _started(segs[0]["date"]) if segs and segs[0].get("date") else "?"
    train = f"{float(cfg.get('wall_time') or 0.0):.0f} s"
    if cfg.get("eval_wall_time"):
        train += f" + {float(cfg['eval_wall_time']):.0f} s during training"
    reps = _final_evaluations(d, _campaign().densities) or []
    evals = (f"{sum(float(r.get('wall_time_s') or 0.0) for r in reps):.0f} s "
             f"({len(reps)} × {min(int(r.get('episodes') or 0) for r in reps)} episodes)") if reps else "none"
    cores = ", ".join(str(c) for c in _dedupe([s.get("cores") for s in segs]) or [cfg.get("cores", "?")])
    cells = [f"`{name}`", f"`{command}`", commits, started, train, evals, cores]
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def runs_table(data_dir: str | os.PathLike = "data") -> str:
    """The text of ``runs.md``: a header, then one row (:func:`run_row`) per run of :func:`table_runs`,
    ordered by path."""
    data = Path(data_dir)
    rows = [run_row(d, d.relative_to(data).as_posix()) for d in table_runs(data)]
    return RUNS_HEADER + "".join(r + "\n" for r in rows)


def write_runs_table(data_dir: str | os.PathLike = "data") -> Path:
    """Regenerate ``data_dir/runs.md`` (:func:`runs_table`), atomically; returns its path."""
    return atomic_write_text(Path(data_dir) / RUNS_FILE, runs_table(data_dir))


__all__ = ["ACTIONS", "Collected", "RUNS_FILE", "collect", "finished_runs", "repository_root", "run_row",
           "runs_table", "small_files", "table_runs", "write_runs_table"]
