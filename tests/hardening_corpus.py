"""A corpus of bad inputs: command lines of every subcommand, environment configurations and crafted
policy / checkpoint files, run against whatever ``mergelab`` is importable, with a count per category
of how many were refused cleanly.

Not collected by pytest (no ``test_`` prefix). Run it as a script::

    python tests/hardening_corpus.py                  # this tree
    PYTHONPATH=/path/to/other/tree python tests/hardening_corpus.py --json out.json

Refused cleanly means: exit code 2 (for a configuration: a ``ValueError`` that names the key), no
exception escaping, no pickled code run, and no file in the case's working directory created,
changed or removed. Every case runs in-process in a fresh temporary directory, with budgets so
small that a wrongly accepted input does little work; a case still running after ``--timeout``
seconds is stopped and counted as accepted.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MERGELAB_FAST", "1")

DATA = Path(__file__).resolve().parents[1] / "data"
BIG = str(10**30)
PAYLOAD_MARK = "PAYLOAD_RAN"

# ------------------------------------------------------------------ the command lines, by subcommand
# {file} an existing text file, {dir} an empty directory, {policy} a trained policy, {risky} a
# risk-conditioned policy, {sweep} a sweep directory with cached 400-episode evaluations, {badlog},
# {badsteps}, {badeval}, {noreport} sweep directories with one malformed file each, {empty} a
# directory with no runs.
EVALUATE = [
    "--agent idle --risk 150 --episodes 1", "--agent idle --risk -1 --episodes 1", "--agent idle --risk nan --episodes 1",
    "--agent idle --risk inf --episodes 1", "--agent idle --json {dir} --episodes 1",
    "--agent idle --json {file}/x.json --episodes 1", f"--agent idle --episodes {BIG}", "--agent idle --episodes 0",
    "--agent idle --episodes -5", "--agent idle --episodes 1.5", "--agent idle --episodes x", "--agent idle --episodes ''",
    "--agent idle --density foo --episodes 1", "--agent idle --density 0.3 --episodes 1",
    "--agent idle --density nan --episodes 1", "--agent idle --density inf --episodes 1",
    "--agent idle --density '' --episodes 1", "--agent idle --seed-base -1 --episodes 1",
    f"--agent idle --seed-base {BIG} --episodes 1", "--agent idle --seed-base 1.5 --episodes 1",
    "--policy nodir/policy.pt --episodes 1", "--policy {dir} --episodes 1", "--policy {file} --episodes 1",
    "--policy {policy} --json {policy} --episodes 1", "--agent foo --episodes 1", "--episodes 1",
    "--agent idle --policy {policy} --episodes 1", "--agent idle --shield bogus --episodes 1",
    "--policy {policy} --algo dueling-dqn --episodes 1", "--agent idle --bogus-flag --episodes 1",
    "--policy {risky} --episodes 1", "--policy {risky} --risk 101 --episodes 1",
]
RENDER = [
    "--seed -1 --out x.gif", f"--seed {BIG} --out x.gif", "--seed x --out x.gif", "--fps 0 --out x.gif",
    "--fps -1 --out x.gif", f"--fps {BIG} --out x.gif", "--fps 1.5 --out x.gif", "--out {dir}", "--out {file}/x.gif",
    "--out ''", "--policy nonsense --out x.gif", "--policy {file} --out x.gif", "--policy {dir} --out x.gif",
    "--density 2.0 --out x.gif", "--density nan --out x.gif", "--density foo --out x.gif",
    "--shield bogus --out x.gif", "--policy {policy} --out {policy}", "--policy {risky} --out x.gif",
    "--risk 150 --out x.gif", "--risk nan --out x.gif", "--policy {risky} --risk -3 --out x.gif",
]
PLOT = [
    "{sweep} --density foo", "{sweep} --density 2", "{sweep} --smooth 0", "{sweep} --smooth -1", f"{{sweep}} --smooth {BIG}",
    "{sweep} --confidence 0", "{sweep} --confidence 1", "{sweep} --confidence nan", "{sweep} --confidence 1.5",
    "{sweep} --confidence -0.5", "nodir", "{file}", "{badlog}", "{badsteps}", "{badeval}", "{noreport}", "{empty}",
    "{sweep} --smooth x",
]
FUZZY = [
    "--density 0.4 --risk 50", "--density 1.5 --risk 50", "--density nan --risk 50", "--density inf --risk 50",
    "--density x --risk 50", "--density 0.6 --risk -1", "--density 0.6 --risk 101", "--density 0.6 --risk nan",
    "--density 0.6 --risk inf", "--density 0.6 --risk 50 --resolution 0", "--density 0.6 --risk 50 --resolution 2",
    "--density 0.6 --risk 50 --resolution -1", f"--density 0.6 --risk 50 --resolution {BIG}",
    "--density 0.6 --risk 50 --resolution 1.5", "--density 0.6 --risk 50 --plot {dir}",
    "--density 0.6 --risk 50 --plot {file}/a.png", "--density 0.6 --risk 50 --plot x.xyz",
    "--density 0.6 --risk 50 --plot ''", "--density 0.6", "--risk 50", "--density 0.6 --risk 50 --plot {file}.gif",
]
BENCH = [
    "env --decisions 0", "env --decisions -1", f"env --decisions {BIG}", "env --decisions x", "env --rounds 0",
    "env --rounds -1", "env --decisions 5 --seed -1", "env --controller bogus", "lattice --episodes 0",
    "lattice --episodes -1", "lattice --density foo --episodes 1", "lattice --density 2 --episodes 1",
    "lattice --seed -1 --episodes 1", "train --decisions 0", "train --rounds 0", "train --updates 0",
    "train --batch-size 0", "train --batch-size -1", "train --hidden 0", "train --hidden a,b", "train --hidden ''",
    "train --threads 0", "train --threads -1", "train --algo foo", "mpc --problems 0", "mpc --problems 5",
    "mpc --decisions 0", "mpc --problems 10 --decisions 5 --seed -1", "", "bogus", f"mpc --problems {BIG}",
    "env --rounds 1 --decisions 5 --seed 1.5",
]
TABLE = [
    "{sweep} --jobs 0", "{sweep} --jobs -1", "{sweep} --episodes 0", "{sweep} --episodes -1", f"{{sweep}} --episodes {BIG}",
    "{sweep} --agents foo --episodes 1", "{sweep} --agents gap,gap", "{sweep} --densities foo", "{sweep} --densities ''",
    "{sweep} --densities high,high", "{sweep} --densities 2.0", "{sweep} --seed-base -1", "nodir", "{file}",
    "{badeval}", "{sweep} --fresh --episodes 1 --jobs 1", "{sweep} --episodes 1 --jobs 1 --seed-base 7",
]
_T = "--out run --steps 10 --quiet"
TRAIN = [
    "--out run --steps 0", "--out run --steps -1", f"--out run --steps {BIG}", f"{_T} --config hidden_sizes=-1",
    f"{_T} --config env.duration=-1", f"{_T} --config \"env.mpc={{'bogus':1}}\"", "--out {file} --steps 10 --quiet",
    f"{_T} --seed -1", f"{_T} --density foo", f"{_T} --risk 150", f"{_T} --cost-limit nan", f"{_T} --epoch-steps 0",
    f"{_T} --checkpoint-every 0", f"{_T} --threads 0", "--resume nodir", "--resume {dir}", "--resume {file}",
    f"{_T} --config batch_size=0", f"{_T} --config env.density=True", f"{_T} --config lr_policy=nan",
    f"{_T} --config env.safe_distance=-100", f"{_T} --config \"env.initial_speed=[-5,-1]\"", f"{_T} --algo trpo",
    f"{_T} --risk nan", "--steps 10",
]
_S = "--algos sacd --seeds 0 --steps 10 --jobs 1 --no-progress"
SWEEP = [
    f"{_S} --out {{file}}", "--algos sacd --seeds 0 --steps 0 --out sw --no-progress",
    "--algos sacd --seeds 0 --steps -1 --out sw --no-progress", f"{_S} --density foo --out sw", f"{_S} --seeds x --out sw",
    "--algos sacd --seeds 3-1 --steps 10 --out sw --no-progress", "--algos foo --seeds 0 --steps 10 --out sw --no-progress",
    f"{_S} --out sw --jobs 0", f"{_S} --out sw --backend bogus", f"{_S} --out sw -- --ou elsewhere",
    f"{_S} --out sw --for foo '--x 1'",
]
COMMANDS = {"evaluate": EVALUATE, "render": RENDER, "plot": PLOT, "fuzzy": FUZZY, "bench": BENCH, "table": TABLE,
            "train": TRAIN, "sweep": SWEEP}

# ------------------------------------------------------------------ environment configurations
NAN, INF = float("nan"), float("inf")
ENV_CONFIGS = [
    ("density", {"density": True}), ("duration", {"duration": -1}), ("initial_speed", {"initial_speed": [-5, -1]}),
    ("collision", {"cost": {"collision": "x"}}), ("safe_distance", {"safe_distance": -100}),
    ("safe_distance", {"safe_distance": NAN}), ("dict", "medium"), ("vehicles_count", {"observation": {"vehicles_count": -1}}),
    ("bogus", {"mpc": {"bogus": 1}}), ("vehicles_count", {"vehicles_count": 0}), ("vehicles_count", {"vehicles_count": -3}),
    ("vehicles_count", {"vehicles_count": 2.5}), ("screen_width", {"screen_width": -5}), ("screen_height", {"screen_height": 0}),
    ("horizon", {"horizon": 0}), ("sigma", {"sigma": 2.5}), ("sigma", {"sigma": 0}), ("shield_sigma", {"shield_sigma": 0}), ("shield_sigma", {"shield_sigma": 1.5}),
    ("shield_sigma", {"shield_sigma": 11}), ("horizon", {"mpc": {"horizon": 3}}),
    ("other_vehicles_type", {"other_vehicles_type": "os.system"}), ("other_vehicles_type", {"other_vehicles_type": 3}),
    ("policy_frequency", {"policy_frequency": 3}), ("policy_frequency", {"policy_frequency": 0}),
    ("simulation_frequency", {"simulation_frequency": 0}), ("simulation_frequency", {"simulation_frequency": 2.5}),
    ("duration", {"duration": NAN}), ("duration", {"duration": INF}), ("duration", {"duration": "30"}),
    ("initial_speed", {"initial_speed": [27, 17]}), ("initial_speed", {"initial_speed": 20}),
    ("initial_speed", {"initial_speed": [NAN, 20]}), ("leader_jitter", {"leader_jitter": -1}),
    ("leader_jitter", {"leader_jitter": NAN}), ("controller", {"controller": "pid"}), ("predictor", {"predictor": 1}),
    ("reward", {"reward": {"goal_reward": NAN}}), ("reward", {"reward": 5}), ("cost", {"cost": {"bogus": 1}}),
    ("cost", {"cost": {"collision": -1}}), ("action", {"action": {"type": "ContinuousAction"}}),
    ("observation", {"observation": {"type": "Kinematics"}}), ("perception_distance", {"observation": {"perception_distance": -1}}),
    ("scaling", {"scaling": 0}), ("centering_position", {"centering_position": [NAN, 0.5]}),
    ("show_trajectories", {"show_trajectories": "yes"}), ("density", {"density": 0.3}), ("density", {"density": "dense"}),
    ("density", {"density": NAN}), ("dict", 5), ("dict", ["density"]), ("a_max", {"mpc": {"a_max": -1}}),
    ("safe_distance", {"safe_distance": INF}), ("vehicles_count", {"vehicles_count": 10**9}),
]

# ------------------------------------------------------------------ crafted policy files
FILE_KINDS = ["empty", "random_bytes", "text", "truncated", "pickle_payload", "numpy", "json", "int", "no_kind",
              "wrong_kind", "no_policy", "policy_int", "state_dict_int", "state_dict_wrong_shapes", "state_dict_str",
              "obs_dim_str", "obs_dim_negative", "hidden_negative", "nan_weights", "inf_weights", "format_unknown",
              "n_actions_zero"]


class _Payload:
    """Unpickling it would create the file PAYLOAD_MARK in the working directory."""

    def __reduce__(self):
        return (open, (PAYLOAD_MARK, "w"))


def craft(kind: str, path: Path) -> None:
    """Write the crafted policy file ``kind`` at ``path`` (from the committed trained policy)."""
    import pickle

    import numpy as np
    import torch

    src = DATA / "results" / "sacd-lag-tm" / "seed0" / "policy.pt"
    good = torch.load(src, weights_only=True)
    pol = good["policy"]
    simple = {"empty": b"", "random_bytes": os.urandom(4096), "text": b"not a policy\n",
              "truncated": src.read_bytes()[:2000], "pickle_payload": pickle.dumps({"kind": _Payload()})}
    if kind in simple:
        path.write_bytes(simple[kind])
        return
    if kind == "numpy":
        with open(path, "wb") as f:
            np.save(f, np.zeros(3))
        return
    if kind == "json":
        path.write_text(json.dumps({"kind": good["kind"]}))
        return
    edits = {
        "int": lambda g: 5, "no_kind": lambda g: {k: v for k, v in g.items() if k != "kind"},
        "wrong_kind": lambda g: {**g, "kind": "something.else/1"}, "no_policy": lambda g: {k: v for k, v in g.items() if k != "policy"},
        "policy_int": lambda g: {**g, "policy": 5}, "state_dict_int": lambda g: {**g, "policy": {**pol, "state_dict": 3}},
        "state_dict_wrong_shapes": lambda g: {**g, "policy": {**pol, "state_dict": {k: torch.zeros(2) for k in pol["state_dict"]}}},
        "state_dict_str": lambda g: {**g, "policy": {**pol, "state_dict": "weights"}},
        "obs_dim_str": lambda g: {**g, "policy": {**pol, "obs_dim": "x"}},
        "obs_dim_negative": lambda g: {**g, "policy": {**pol, "obs_dim": -4}},
        "hidden_negative": lambda g: {**g, "policy": {**pol, "hidden_sizes": (-1,)}},
        "nan_weights": lambda g: {**g, "policy": {**pol, "state_dict": {k: torch.full_like(v, NAN) for k, v in pol["state_dict"].items()}}},
        "inf_weights": lambda g: {**g, "policy": {**pol, "state_dict": {k: torch.full_like(v, INF) for k, v in pol["state_dict"].items()}}},
        "format_unknown": lambda g: {**g, "policy": {**pol, "format": "other/9"}},
        "n_actions_zero": lambda g: {**g, "n_actions": 0, "policy": {**pol, "n_actions": 0}},
    }
    torch.save(edits[kind](good), path)


# ------------------------------------------------------------------ running
class _Timeout(BaseException):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def cli_main():
    import mergelab

    if (Path(mergelab.__file__).parent / "ui" / "cli.py").exists():
        from mergelab.ui.cli import main
    else:  # the flat layout of older trees (an editable install could resolve mergelab.ui elsewhere)
        from mergelab.cli import main
    return main


def fill(text: str, names: dict[str, str]) -> str:
    """``text`` with ``{name}`` placeholders replaced (other braces, as in ``{'bogus': 1}``, kept)."""
    for key, value in names.items():
        text = text.replace("{" + key + "}", value)
    return text


def snapshot(root: Path) -> dict[str, str]:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_file():
            out[str(p.relative_to(root))] = hashlib.sha1(p.read_bytes()).hexdigest()
    return out


def _sweep(root: Path, name: str) -> Path:
    """A sweep directory: the committed gap-driver evaluations (400 episodes) and one trained run."""
    d = root / name
    shutil.copytree(DATA / "results" / "gap", d / "gap")
    run = d / "sacd-lag-tm" / "seed0"
    shutil.copytree(DATA / "results" / "sacd-lag-tm" / "seed0", run)
    now = time.time()
    os.utime(run / "policy.pt", (now - 10, now - 10))
    for f in run.glob("eval_*.json"):
        os.utime(f, (now, now))
    return d


def fixtures(root: Path) -> dict[str, str]:
    """The files the placeholders name, created in ``root``."""
    (root / "afile.txt").write_text("some text\n")
    (root / "adir").mkdir()
    (root / "empty").mkdir()
    shutil.copy(DATA / "results" / "sacd-lag-tm" / "seed0" / "policy.pt", root / "policy.pt")
    shutil.copy(DATA / "risk" / "risk-conditioned" / "policy.pt", root / "risky.pt")
    names = {"file": "afile.txt", "dir": "adir", "empty": "empty", "policy": "policy.pt", "risky": "risky.pt"}
    for name in ("sweep", "badlog", "badsteps", "badeval", "noreport"):
        names[name] = str(_sweep(root, name).relative_to(root))
    (root / "badlog" / "sacd-lag-tm" / "seed0" / "log.csv").write_text("a,b\n1,2\n")
    (root / "badsteps" / "sacd-lag-tm" / "seed0" / "log.csv").write_text("env_steps,return,cost,crash\nx,1,2,3\n")
    (root / "badeval" / "gap" / "eval_medium.json").write_text("5\n")
    (root / "noreport" / "gap" / "eval_medium.json").write_text('{"agent": "gap", "episodes": 3}\n')
    return names


def run_cli(argv: list[str], timeout: float) -> dict:
    main = cli_main()
    out, err = io.StringIO(), io.StringIO()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(int(timeout))
    result = {"rc": None, "exception": None}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                result["rc"] = main(argv)
            except SystemExit as e:
                result["rc"] = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except _Timeout:
        result["rc"] = "timeout"
    except BaseException as e:  # noqa: BLE001 - a traceback is what we are counting
        result["exception"] = f"{type(e).__name__}: {e}"[:300]
    finally:
        signal.alarm(0)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip() and "%|" not in ln]
    result["stderr"] = lines[-1][:300] if lines else ""
    result["traceback"] = result["exception"] is not None or "Traceback" in err.getvalue()
    return result


def run_env(config, timeout: float) -> dict:
    import gymnasium as gym

    import mergelab  # noqa: F401 - registers the environment

    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(int(timeout))
    try:
        env = gym.make("mergelab/OnRampMerge-v0", config=config)
        env.reset(seed=0)
        for _ in range(3):
            env.step(1)
        return {"outcome": "accepted"}
    except ValueError as e:
        return {"outcome": "ValueError", "message": str(e)[:300]}
    except _Timeout:
        return {"outcome": "timeout"}
    except Exception as e:  # noqa: BLE001
        return {"outcome": type(e).__name__, "message": str(e)[:300]}
    finally:
        signal.alarm(0)


def cases(only: str | None = None):
    """``(category, label, kind, payload)`` for every case."""
    import shlex

    for cmd, lines in COMMANDS.items():
        for line in lines:
            yield f"cli {cmd}", f"{cmd} {line}", "cli", [cmd, *shlex.split(line)]
    for key, cfg in ENV_CONFIGS:
        yield "env config", f"{cfg!r}", "env", (key, cfg)
    for kind in FILE_KINDS:
        yield "policy file", f"evaluate --policy <{kind}>", "cli", ["evaluate", "--policy", f"<{kind}>", "--episodes", "1"]
        yield "policy file", f"render --policy <{kind}>", "cli", ["render", "--policy", f"<{kind}>", "--out", "x.gif"]


def run_case(category: str, label: str, kind: str, payload, timeout: float) -> dict:
    with tempfile.TemporaryDirectory(prefix="corpus-") as tmp:
        root = Path(tmp)
        here = os.getcwd()
        os.chdir(root)
        try:
            if kind == "env":
                key, cfg = payload
                res = run_env(cfg, timeout)
                msg = res.get("message", "")
                named = key in msg or (key == "dict" and "dict" in msg)
                res["clean"] = res["outcome"] == "ValueError" and named
                return {"category": category, "case": label, **res}
            names = fixtures(root)
            argv = []
            for a in payload:
                if a.startswith("<") and a.endswith(">"):
                    craft(a[1:-1], root / "crafted.pt")
                    a = "crafted.pt"
                argv.append(fill(a, names))
            before = snapshot(root)
            res = run_cli(argv, timeout)
            after = snapshot(root)
            changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
            res["changed"] = changed[:5]
            res["payload_ran"] = (root / PAYLOAD_MARK).exists()
            res["clean"] = res["rc"] == 2 and not res["traceback"] and not changed and not res["payload_ran"]
            return {"category": category, "case": label, **res}
        finally:
            os.chdir(here)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", help="write every case's outcome here")
    parser.add_argument("--timeout", type=float, default=20.0, help="seconds per case (default 20)")
    parser.add_argument("--only", help="run only the categories containing this text")
    args = parser.parse_args()
    import mergelab

    print(f"mergelab from {Path(mergelab.__file__).parent}", file=sys.stderr)
    results = []
    for category, label, kind, payload in cases():
        if args.only and args.only not in category:
            continue
        t0 = time.perf_counter()
        res = run_case(category, label, kind, payload, args.timeout)
        res["seconds"] = round(time.perf_counter() - t0, 2)
        results.append(res)
        print(f"{'ok ' if res['clean'] else 'BAD'} {res['seconds']:6.1f}s {label}: "
              f"{res.get('rc', res.get('outcome'))} {res.get('exception') or res.get('stderr') or res.get('message', '')}"[:220],
              file=sys.stderr, flush=True)
    table: dict[str, list[int]] = {}
    for r in results:
        t = table.setdefault(r["category"], [0, 0])
        t[0] += 1
        t[1] += bool(r["clean"])
    print(f"{'category':16s} {'tried':>6s} {'clean':>6s}")
    for cat, (n, ok) in table.items():
        print(f"{cat:16s} {n:6d} {ok:6d}")
    print(f"{'total':16s} {sum(v[0] for v in table.values()):6d} {sum(v[1] for v in table.values()):6d}")
    if args.json:
        Path(args.json).write_text(json.dumps({"table": table, "cases": results}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
