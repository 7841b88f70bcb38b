"""Bad input never ends in a traceback: random argument vectors at every subcommand, random
configurations at ``gym.make``, and the refusals the command line promises (one line on stderr,
exit code 2, nothing written) checked case by case.

The property tests never run real work: the functions where each subcommand's work begins
(running episodes, recording a GIF, drawing, benchmarking, evaluating a sweep, training,
starting sweep runs) are replaced by one that raises :class:`WorkStarted`, which counts as
"accepted" (exit code 0). A command must therefore check its arguments before it reaches them.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mergelab  # noqa: F401 - registers the environment
from mergelab.ui.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
PROPERTY = settings(max_examples=25, derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
BIG = str(10**30)


class WorkStarted(BaseException):
    """Raised where a subcommand's real work would begin."""


def _started(*args, **kwargs):
    raise WorkStarted()


WORK = [("mergelab.training.evaluation", "run_episodes"), ("mergelab.ui.plots.road", "record_episode"),
        ("mergestudy.figures.sweep_figures", "plot_sweep"), ("mergelab.ui.plots.fuzzy_plots", "plot_aggregation"),
        ("mergelab.bench.env_speed", "measure"), ("mergelab.bench.lattice_speed", "measure"),
        ("mergelab.bench.train_speed", "measure"), ("mergelab.bench.mpc_speed", "collect_problems"),
        ("mergelab.bench.mpc_speed", "time_decisions"), ("mergestudy.tables.results_table", "_evaluate_task"),
        ("mergestudy.experiments.sweep", "_evaluate_task"), ("concurrent.futures", "ProcessPoolExecutor"),
        ("mergestudy.experiments.sweep", "_run_local"), ("mergestudy.experiments.sweep", "_run_ray"),
        ("mergelab.training.trainer", "make_trainer"), ("mergelab.training.trainer", "resume_trainer")]
"""Where each subcommand's work begins (those of them that exist)."""


@pytest.fixture
def no_work(monkeypatch):
    """Every place where a subcommand starts its work raises WorkStarted instead."""
    import importlib

    for module, name in WORK:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        if hasattr(mod, name):
            monkeypatch.setattr(mod, name, _started)


def results_module():
    """The module with the sweep's evaluation cache (``cached_evaluation``, ``discover_runs``)."""
    try:
        from mergestudy.tables import results_table as results
    except ImportError:
        from mergestudy.experiments import sweep as results
    return results


# ---------------------------------------------------------------- a workspace of files to name
def workspace(root: Path) -> dict[str, str]:
    """Files the argument vectors may name: a text file, an empty directory, a trained policy and a
    small sweep directory (one run, a hand-written agent's cached 400-episode evaluation)."""
    (root / "afile.txt").write_text("text\n")
    (root / "adir").mkdir()
    shutil.copy(DATA / "results" / "sacd-lag-tm" / "seed0" / "policy.pt", root / "policy.pt")
    sweep = root / "sweep"
    (sweep / "sacd-lag-tm" / "seed0").mkdir(parents=True)
    for name in ("policy.pt", "log.csv"):
        shutil.copy(DATA / "results" / "sacd-lag-tm" / "seed0" / name, sweep / "sacd-lag-tm" / "seed0" / name)
    shutil.copytree(DATA / "results" / "gap", sweep / "gap")
    return {"file": "afile.txt", "dir": "adir", "policy": "policy.pt", "sweep": "sweep"}


def fill(text: str, names: dict[str, str]) -> str:
    """``text`` with ``{name}`` placeholders replaced (other braces, as in ``{'bogus': 1}``, kept)."""
    for key, value in names.items():
        text = text.replace("{" + key + "}", value)
    return text


def snapshot(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def run_main(argv: list[str]) -> tuple[int | str, str]:
    """``(exit code, stderr)``; WorkStarted counts as 0. Any other exception fails the test."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 0
        except WorkStarted:
            rc = 0
    return rc, err.getvalue()


OUTPUT_FLAGS = ("--out", "--json", "--plot")


def check_vector(argv: list[str]) -> None:
    """Run ``argv`` in a fresh workspace: no traceback, exit code 0 or 2, a refusal is one line and
    changes nothing, an accepted command changes only what it was told to write."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        names = workspace(root)
        argv = [fill(a, names) for a in argv]
        here = os.getcwd()
        os.chdir(root)
        try:
            before = snapshot(root)
            rc, err = run_main(argv)
            after = snapshot(root)
        finally:
            os.chdir(here)
    assert "Traceback" not in err, (argv, err)
    assert rc in (0, 2), (argv, rc, err)
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    if rc == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("mergelab"), (argv, err)
        assert not changed, (argv, changed)
    else:
        named = [argv[i + 1] for i, a in enumerate(argv[:-1]) if a in OUTPUT_FLAGS]
        if argv[0] in ("table", "plot"):
            named += [a for a in argv[1:2]]  # they write into the sweep directory
        for path in changed:
            assert any(path == n or path.startswith(n.rstrip("/") + "/") for n in named), (argv, path)


# ---------------------------------------------------------------- argument vectors
# each option: (values that may be fine, values that are wrong); a vector mostly takes fine ones, so
# that both the accepted and the refused paths are exercised
INTS = (["1", "2", "3"], ["0", "-1", BIG, "1.5", "x", "", "nan"])
SEEDS = (["0", "7", "100000"], ["-1", BIG, "1.5", "x", ""])
FLOATS = (["0", "0.5", "50", "100"], ["150", "-1", "nan", "inf", "-inf", "x", ""])
DENSITIES = (["low", "medium", "high", "0.5", "0.75", "1"], ["0.3", "2", "nan", "foo", ""])
OUT = (["out.json", "out.gif", "out.png", "sub/out.png"], ["{dir}", "{file}", "{file}/x", "", "{policy}", "x.xyz"])
POLICY = (["{policy}"], ["{dir}", "{file}", "nodir/p.pt", "", "{sweep}"])
SWEEP_DIR = (["{sweep}"], ["{dir}", "{file}", "nodir"])
JUNK = ["--bogus", "-x", "--", "extra"]


def one_of(good, bad=()):
    return (list(good), list(bad))


OPTIONS = {
    "evaluate": {"--agent": one_of(["idle", "gap", "random", "lattice"], ["foo"]), "--policy": POLICY,
                 "--density": DENSITIES, "--episodes": INTS, "--seed-base": SEEDS,
                 "--shield": one_of(["auto", "none", "mpc", "simple"], ["bogus"]), "--risk": FLOATS, "--json": OUT,
                 "--algo": one_of(["sacd-lag-tm"], ["dqn", ""])},
    "render": {"--policy": one_of(["idle", "random", "gap", "{policy}"], ["nonsense", *POLICY[1]]),
               "--density": DENSITIES, "--seed": SEEDS, "--out": OUT, "--fps": INTS,
               "--shield": one_of(["none", "mpc", "simple"], ["bogus"]), "--risk": FLOATS},
    "fuzzy": {"--density": one_of(["0.5", "0.75", "1"], FLOATS[1] + ["0.4"]), "--risk": FLOATS,
              "--resolution": one_of(["3", "101", "1001"], INTS[1]), "--plot": OUT},
    "plot": {"": SWEEP_DIR, "--smooth": INTS, "--density": DENSITIES,
             "--confidence": one_of(["0.5", "0.95"], ["0", "1", "nan", "1.5", "x"])},
    "table": {"": SWEEP_DIR, "--episodes": one_of(["400"], INTS[0] + INTS[1]),
              "--densities": one_of(["high", "low,medium"], ["foo", "high,high", "2", ""]),
              "--agents": one_of(["gap"], ["lattice", "foo", "gap,gap"]), "--seed-base": SEEDS, "--jobs": INTS},
    "bench env": {"--decisions": INTS, "--rounds": INTS, "--seed": SEEDS,
                  "--controller": one_of(["default", "mpc", "highway"], ["x"])},
    "bench lattice": {"--episodes": INTS, "--density": DENSITIES, "--seed": SEEDS},
    "bench train": {"--algo": one_of(["sacd", "sacd-lag-tm"], ["foo"]), "--decisions": INTS, "--rounds": INTS,
                    "--updates": INTS, "--batch-size": INTS, "--hidden": one_of(["8", "8,8"], ["0", "a", ""]),
                    "--threads": INTS, "--seed": SEEDS},
    "bench mpc": {"--problems": one_of(["10", "20"], INTS[1] + ["5"]), "--decisions": INTS, "--seed": SEEDS},
    "train": {"--algo": one_of(["sacd", "sacd-lag-tm", "dueling-dqn"], ["trpo"]), "--density": DENSITIES,
              "--steps": one_of(["10", "100"], INTS[1]), "--seed": SEEDS,
              "--out": one_of(["run", "sub/run"], ["{dir}", "{file}", "{sweep}", ""]), "--risk": FLOATS,
              "--epoch-steps": INTS, "--checkpoint-every": INTS, "--threads": INTS,
              "--config": one_of(["batch_size=8", "env.duration=10"],
                                 ["batch_size=0", "hidden_sizes=-1", "env.duration=-1", "env.mpc={'bogus':1}", "lr=x"])},
    "sweep": {"--algos": one_of(["sacd", "sacd,sacd-lag"], ["foo", "sacd,sacd", ""]),
              "--seeds": one_of(["0", "0-1"], ["3-1", "x", ""]), "--steps": one_of(["10"], INTS[1]),
              "--density": DENSITIES, "--out": one_of(["sw"], ["{file}", ""]), "--jobs": INTS,
              "--backend": one_of(["local"], ["bogus"])},
}
REQUIRED = {"evaluate": ["--agent"], "fuzzy": ["--density", "--risk"], "plot": [""], "table": [""],
            "train": ["--out"], "sweep": ["--algos", "--steps", "--out"]}
LEAD: dict[str, str] = {}
"""Subcommands whose checks are known to be incomplete: command -> reason (marked xfail)."""


@st.composite
def vectors(draw, command: str):
    options = OPTIONS[command]
    argv = command.split()
    required = [f for f in REQUIRED.get(command, []) if draw(st.integers(0, 5))]
    others = draw(st.lists(st.sampled_from(sorted(set(options) - set(required))), unique=True, max_size=3))
    for flag in required + others:
        good, bad = options[flag]
        value = draw(st.sampled_from(bad if bad and draw(st.integers(0, 3)) == 0 else good))
        argv += [value] if flag == "" else [flag, value]
    if draw(st.integers(0, 5)) == 0:
        argv.append(draw(st.sampled_from(JUNK)))
    return argv


def _param(command: str):
    marks = [pytest.mark.xfail(strict=False, reason=LEAD[command])] if command in LEAD else []
    return pytest.param(command, marks=marks, id=command.replace(" ", "-"))


@pytest.mark.parametrize("command", [_param(c) for c in OPTIONS])
def test_random_argument_vectors_are_accepted_or_refused_cleanly(command, no_work):
    @PROPERTY
    @given(vectors(command))
    def prop(argv):
        check_vector(argv)

    prop()


# ---------------------------------------------------------------- random environment configurations
CONFIG_VALUES = {
    "density": st.sampled_from(["low", "medium", "high", "dense", True, 0.3, 0.75, 1.0, math.nan, None, [0.6]]),
    "duration": st.sampled_from([-1, 0, 0.5, 10.0, math.inf, math.nan, "30", True]),
    "vehicles_count": st.sampled_from([-3, 0, 1, 5, 2.5, 10**9, "11", None]),
    "safe_distance": st.sampled_from([-100, 0, 5.0, math.nan, math.inf, "12"]),
    "initial_speed": st.sampled_from([[-5, -1], [27, 17], [0, 0], [10, 20], 20, [math.nan, 20], [1, 2, 3], "fast"]),
    "leader_jitter": st.sampled_from([-1, 0, 0.5, math.nan, None]),
    "controller": st.sampled_from(["mpc", "highway", "pid", 1]),
    "predictor": st.sampled_from(["mpc", "simple", "x", None]),
    "horizon": st.sampled_from([0, 1, 5, 10, 2.5, -1]),
    "sigma": st.sampled_from([0, 1, 5, 11, 2.5]),
    "simulation_frequency": st.sampled_from([0, 5, 10, 2.5, -10]),
    "policy_frequency": st.sampled_from([0, 1, 2, 3, 0.5]),
    "cost": st.sampled_from([{}, {"collision": "x"}, {"collision": -1}, {"bogus": 1}, {"d_x": math.nan}, 5]),
    "reward": st.sampled_from([{}, {"goal_reward": math.nan}, {"kappa": 0.3}, {"bogus": 1}, []]),
    "mpc": st.sampled_from([{}, {"bogus": 1}, {"horizon": 3}, {"a_max": -1}, {"dt": math.nan}, "fast"]),
    "observation": st.sampled_from([{"vehicles_count": 4}, {"vehicles_count": -1}, {"type": "Kinematics"},
                                    {"perception_distance": 0}, None]),
    "screen_width": st.sampled_from([-5, 0, 100, 2.5]),
    "scaling": st.sampled_from([0, 2.0, math.nan]),
    "other_vehicles_type": st.sampled_from(["os.system", "mergelab.sim.traffic.MainLaneIDMVehicle", 3]),
    "bogus_key": st.just(1),
}


@PROPERTY
@given(st.one_of(st.dictionaries(st.sampled_from(sorted(CONFIG_VALUES)), st.none(), max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries({k: CONFIG_VALUES[k] for k in keys})),
    st.sampled_from(["medium", 5, ["density"], None])))
def test_random_configurations_are_accepted_or_refused_with_a_value_error(config):
    try:
        env = gym.make("mergelab/OnRampMerge-v0", config=config)
    except ValueError as err:
        assert "\n" not in str(err)
        keys = list(config) if isinstance(config, dict) else ["dict"]
        assert any(k in str(err) for k in keys), (config, str(err))
        return
    obs, _ = env.reset(seed=0)
    obs, reward, *_ , info = env.step(1)
    assert np.all(np.isfinite(obs)) and math.isfinite(reward) and math.isfinite(info["cost"])


# ---------------------------------------------------------------- the environment, case by case
@pytest.mark.parametrize("config, text", [
    ({"density": True}, "density=True"), ({"duration": -1}, "duration=-1"),
    ({"initial_speed": [-5, -1]}, "initial_speed[0]=-5"), ({"cost": {"collision": "x"}}, "cost.collision='x'"),
    ({"safe_distance": -100}, "safe_distance=-100"), ({"safe_distance": math.nan}, "safe_distance=nan"),
    ("medium", "expected a dict"), ({"observation": {"vehicles_count": -1}}, "observation.vehicles_count=-1"),
    ({"mpc": {"bogus": 1}}, "mpc has unknown key(s) ['bogus']"), ({"vehicles_count": 0}, "vehicles_count=0"),
])
def test_bad_configurations_name_key_value_and_expectation(config, text):
    with pytest.raises(ValueError) as err:
        gym.make("mergelab/OnRampMerge-v0", config=config)
    assert text in str(err.value) and "expected" in str(err.value)


def test_configure_refuses_without_changing_the_configuration():
    env = gym.make("mergelab/OnRampMerge-v0").unwrapped
    with pytest.raises(ValueError, match="duration"):
        env.configure({"duration": -1, "density": "high"})
    assert env.config["duration"] == 30.0 and env.config["density"] == "medium"


def test_step_refuses_a_non_integral_action_and_takes_numpy_integers():
    env = gym.make("mergelab/OnRampMerge-v0")
    env.reset(seed=0)
    for bad in (1.5, math.nan, math.inf):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    info = env.step(np.int64(1))[-1]
    assert info["action"] == 1


def test_shield_refuses_another_environment():
    from mergelab.sim.shield import ShieldWrapper

    with pytest.raises(ValueError, match="merge scenario"):
        ShieldWrapper(gym.make("CartPole-v1"))


# ---------------------------------------------------------------- the command line, case by case
@pytest.mark.parametrize("argv, text", [
    (["evaluate", "--agent", "idle", "--risk", "150"], "--risk 150.0: expected a finite number in [0, 100]"),
    (["evaluate", "--agent", "idle", "--json", "{dir}"], "--json 'adir': expected a file path"),
    (["evaluate", "--agent", "idle", "--episodes", BIG], f"--episodes {BIG}: expected an integer in 1..100000"),
    (["evaluate", "--policy", "{policy}", "--json", "{policy}"], "which would be overwritten"),
    (["render", "--seed", "-1"], "--seed -1: expected an integer"),
    (["render", "--fps", "0"], "--fps 0: expected an integer in 1..100"),
    (["render", "--fps", "-1"], "--fps -1"), (["render", "--out", "{dir}"], "--out 'adir'"),
    (["plot", "{sweep}", "--density", "foo"], "--density 'foo'"),
    (["fuzzy", "--density", "0.6", "--risk", "5", "--plot", "{dir}"], "--plot 'adir'"),
    (["bench", "env", "--decisions", "0"], "--decisions 0"), (["bench", "env", "--decisions", "-1"], "--decisions -1"),
    (["bench", "env", "--rounds", "0"], "--rounds 0"), (["table", "{sweep}", "--jobs", "0"], "--jobs 0"),
    (["table", "{sweep}", "--agents", "foo", "--episodes", "1"], "'foo' is not one of"),
])
def test_bad_arguments_are_one_line_naming_the_argument(argv, text, no_work):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        names = workspace(root)
        here = os.getcwd()
        os.chdir(root)
        try:
            before = snapshot(root)
            rc, err = run_main([fill(a, names) for a in argv])
            assert snapshot(root) == before
        finally:
            os.chdir(here)
    assert rc == 2 and text in err and len(err.strip().splitlines()) == 1, err


def test_malformed_sweep_files_are_refused(tmp_path, no_work):
    names = workspace(tmp_path)
    sweep = tmp_path / names["sweep"]
    (sweep / "sacd-lag-tm" / "seed0" / "log.csv").write_text("a,b\n1,2\n")
    rc, err = run_main(["plot", str(sweep)])
    assert rc == 2 and "log.csv: expected a training log with the columns ['env_steps'" in err
    (sweep / "sacd-lag-tm" / "seed0" / "log.csv").unlink()
    (sweep / "gap" / "eval_low.json").write_text("5\n")
    for argv in (["plot", str(sweep)], ["table", str(sweep)]):
        rc, err = run_main(argv)
        assert rc == 2 and "eval_low.json: expected an evaluation report" in err


def test_a_policy_whose_state_dict_is_an_int_is_refused(tmp_path, no_work):
    import torch

    good = torch.load(DATA / "results" / "sacd-lag-tm" / "seed0" / "policy.pt", weights_only=True)
    torch.save({**good, "policy": {**good["policy"], "state_dict": 3}}, tmp_path / "int.pt")
    nan = {k: torch.full_like(v, math.nan) for k, v in good["policy"]["state_dict"].items()}
    torch.save({**good, "policy": {**good["policy"], "state_dict": nan}}, tmp_path / "nan.pt")
    for name, text in (("int.pt", "cannot be rebuilt"), ("nan.pt", "not all finite")):
        for argv in (["evaluate", "--policy", str(tmp_path / name)], ["render", "--policy", str(tmp_path / name),
                                                                       "--out", str(tmp_path / "x.gif")]):
            rc, err = run_main(argv)
            assert rc == 2 and text in err, err
    assert not (tmp_path / "x.gif").exists()


def test_ctrl_c_is_one_line_and_exit_code_130(monkeypatch):
    from mergelab.training import evaluation as evaluate

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(evaluate, "run_episodes", interrupted)
    rc, err = run_main(["evaluate", "--agent", "idle", "--episodes", "1"])
    assert rc == 130 and err.strip() == "mergelab evaluate: interrupted"


def test_render_help_and_risk(capsys):
    with pytest.raises(SystemExit):
        main(["render", "--help"])
    text = capsys.readouterr().out
    assert "--risk" in text and "when mergelab" not in text


# ---------------------------------------------------------------- the evaluation cache of `table`
def test_table_reads_a_longer_cache_and_never_replaces_it_with_a_shorter_one(tmp_path):
    from mergelab.training.evaluation import evaluate

    sweep = tmp_path / "sweep"
    sweep.mkdir()
    base = ["table", str(sweep), "--densities", "low", "--jobs", "1"]
    assert run_main([*base, "--agents", "gap", "--episodes", "3"])[0] == 0
    cache = sweep / "gap" / "eval_low.json"
    written = cache.read_bytes()
    assert json.loads(written)["episodes"] == 3
    assert run_main([*base, "--episodes", "2"])[0] == 0  # read from the 3-episode cache
    assert cache.read_bytes() == written
    fresh = evaluate(agent="gap", density="low", episodes=2)["metrics"]
    S = results_module()
    run = S.discover_runs(sweep)[0]
    cut = S.cached_evaluation(run, "low", 2, 100_000)
    assert cut["episodes"] == 2 and cut["metrics"] == fresh
    for extra in (["--fresh", "--episodes", "1"], ["--episodes", "1", "--seed-base", "7"]):
        rc, err = run_main([*base, *extra])
        assert rc == 2 and "holds a 3-episode evaluation" in err
        assert cache.read_bytes() == written
    rc, err = run_main([*base, "--agents", "foo", "--episodes", "1"])
    assert rc == 2 and "'foo'" in err and cache.read_bytes() == written
