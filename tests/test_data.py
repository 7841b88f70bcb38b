"""The committed results in data/: policies load and evaluate, and the files say how they were made."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

import mergelab
from mergelab.core import fuzzy
from mergelab.training.evaluation import evaluate, load_policy_file

DATA = Path(mergelab.__file__).resolve().parents[1] / "data"
PER_LEVEL = {"conservative": 10, "neutral": 50, "aggressive": 90}
RUN_DIRS = {"conservative": "risk/conservative", "neutral": "results/sacd-lag-tm/seed0",
            "aggressive": "risk/aggressive"}
RUNS = list(RUN_DIRS.values()) + ["risk/risk-conditioned"]


@pytest.mark.parametrize("run", RUNS)
def test_committed_run_has_policy_log_config_and_provenance(run):
    d = DATA / run
    for name in ("policy.pt", "log.csv", "config.json"):
        assert (d / name).is_file(), f"{d / name} is missing"
    assert not (d / "checkpoint.pt").exists()  # optimiser state and replay buffers are not committed
    cfg = json.loads((d / "config.json").read_text())
    for seg in cfg["segments"]:
        assert seg["commit"] and seg["cores"] >= 1 and seg["date"]
    assert run in (DATA / "README.md").read_text()


def test_no_committed_training_episode_took_a_report_seed():
    """Every committed run's training episodes (counted from its log) were reset outside the report seeds'
    bands, so no evaluation or figure is measured on a scene a policy trained on. Most runs were trained
    before ``episode_seed`` redrew a hash in a band, so this checks the plain hash they used."""
    import csv

    from mergelab.training.seeds import REPORT_SEEDS

    runs, hits = 0, []
    for cfg in sorted(DATA.rglob("config.json")):
        rows = list(csv.DictReader((cfg.parent / "log.csv").open()))
        seed = json.loads(cfg.read_text())["train"]["seed"]
        for k in range(int(rows[-1]["episodes"]) + 2):  # + the episode running at the last row, and one more
            s = int(np.random.SeedSequence([seed, k]).generate_state(1, dtype=np.uint32)[0])
            hits += [(cfg.parent, k, s)] * any(lo <= s < hi for lo, hi in REPORT_SEEDS)
        runs += 1
    assert runs >= 60 and not hits


@pytest.mark.parametrize("name", list(PER_LEVEL))
def test_per_level_policies_load_and_evaluate(name):
    path = DATA / RUN_DIRS[name] / "policy.pt"
    loaded = load_policy_file(path, method="sacd-lag-tm")
    assert loaded.meta["eta_rule"]["risk"] == PER_LEVEL[name]
    for density in ("high", "medium", "low"):  # the committed evaluations: 400 episodes or more
        report = json.loads((path.parent / f"eval_{density}.json").read_text())
        assert report["episodes"] >= 400 and report["method"] == "sacd-lag-tm"
        assert len(report["per_episode"]) == report["episodes"] and report["seed_base"] == 100_000
    rep = evaluate(policy=path, density="medium", episodes=3)
    assert rep["shield"] == "mpc"
    # the same scenes (seeds 100000..100002) as the committed evaluation's first three: the same outcomes
    committed = json.loads((path.parent / "eval_medium.json").read_text())["per_episode"][:3]
    keys = ("seed", "success", "crashed", "merged", "cost", "return", "time", "steps")
    assert [{k: r[k] for k in keys} for r in rep["per_episode"]] == [{k: r[k] for k in keys} for r in committed]


def test_risk_conditioned_policy_evaluates_and_uses_the_risk():
    path = DATA / "risk" / "risk-conditioned" / "policy.pt"
    loaded = load_policy_file(path)
    assert loaded.meta["risk_conditioned"]
    reps = {r: evaluate(policy=path, density="high", episodes=3, risk=r) for r in (10, 90)}
    for a, b in zip(reps[10]["per_episode"], reps[90]["per_episode"]):
        assert a["eta"] == pytest.approx(float(fuzzy.cost_limit(a["rho"], 10)))
        assert b["eta"] == pytest.approx(float(fuzzy.cost_limit(b["rho"], 90)))
        assert a["eta"] < b["eta"]
    # on some committed-evaluation state the two risk levels give different greedy actions
    import gymnasium as gym

    from mergelab.sim.eta_observation import EtaObservation
    from mergelab.agents.policies import GapMergePolicy

    env = EtaObservation(gym.make("mergelab/OnRampMerge-v0", config={"density": "high"}), risk=50)
    states = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        done = False
        pol = GapMergePolicy()
        while not done:
            states.append(obs)
            obs, _, te, tr, _ = env.step(pol(env.unwrapped))
            done = te or tr
    x = torch.as_tensor(np.array(states))
    lo, hi = x.clone(), x.clone()
    lo[:, -1] = float(fuzzy.cost_limit(0.9, 10)) / 0.1
    hi[:, -1] = float(fuzzy.cost_limit(0.9, 90)) / 0.1
    with torch.no_grad():
        a_lo, a_hi = loaded.network.greedy(lo), loaded.network.greedy(hi)
    assert (a_lo != a_hi).any(), "the policy ignores its eta input"


def test_merge_gif_is_from_mergelab_render():
    assert (DATA / "merge.gif").stat().st_size > 10_000
    assert "mergelab render" in (DATA / "README.md").read_text()
