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


def _words(text: str) -> str:
    """``text`` with every run of white space (line breaks, indents of list items) made one space."""
    return " ".join(text.split())


def _rows(group: str, densities) -> dict:
    """``seed -> per-episode rows`` of ``data/<group>/seed<k>/eval_<density>.json`` (the first 400 episodes of each,
    as the tables read them)."""
    out = {}
    for d in sorted((DATA / group).glob("seed*")):
        out[int(d.name[4:])] = [e for den in densities
                                for e in json.loads((d / f"eval_{den}.json").read_text())["per_episode"][:400]]
    return out


def _success(rows: list) -> float:
    return 100.0 * float(np.mean([r["success"] for r in rows]))


def test_the_prose_numbers_of_the_sigma_and_generalisation_studies_are_the_records():
    """The results document says in words how σ = 10's and the generalisation grid's failed episodes fail; every
    number it quotes is recomputed here from the committed per-episode records."""
    from mergestudy.studies.sigma_and_generalisation import failure_breakdown

    root = DATA.parent
    results = _words((root / "docs" / "results.md").read_text())

    s10 = _rows("sensitivity/sigma10", ("high", "medium", "low"))
    b = failure_breakdown(s10)
    t, c, k = b["kinds"]["timeout"], b["kinds"]["cost"], b["kinds"]["crash"]
    assert t["by_seed"] == {0: t["count"]} and c["by_seed"][2] > 0.9 * c["count"]  # one kind per seed
    for text in (f"seed 0's {t['count']} failures without a crash are timeouts",
                 f"with {t['replacements']:.1f} shield replacements each",
                 f"seed 2's {c['by_seed'][2]} are cost failures",
                 f"with {c['replacements']:.1f} replacements each, fewer than a successful episode's "
                 f"{b['success_replacements']:.1f}",
                 f"Only {k['count']} of σ = 10's {b['failures']} failures are crashes"):
        assert text in results, text
    high, low = (_rows("sensitivity/sigma10", (d,)) for d in ("high", "low"))
    assert f"Seed 0 succeeds in {_success(high[0]):.1f} % of high-density scenes and seed 2 in " \
           f"{_success(low[2]):.1f} % of low-density scenes" in results
    others = [_success(rows) for seed, rows in _rows("sensitivity/sigma10", ("high",)).items() if seed in (1, 3, 4)]
    others += [_success(_rows("sensitivity/sigma10", (d,))[s]) for d in ("medium", "low") for s in (1, 3, 4)]
    assert f"the other three seeds reach {min(others):.1f} to 100 % everywhere" in results

    low_high, high_high = _rows("generalisation/train-low", ("high",)), _rows("generalisation/train-high", ("high",))
    crashes = failure_breakdown({2: low_high[2]})["kinds"]["crash"]["count"]
    timeouts = failure_breakdown({1: high_high[1]})["kinds"]["timeout"]["count"]
    g = lambda v: f"{v:g}"  # noqa: E731
    for text in (f"Trained at low, seed 2 crashes in {crashes} of 400 high-density scenes "
                 f"({g(_success(low_high[2]))} % success); the other two seeds reach {g(_success(low_high[0]))} and "
                 f"{g(_success(low_high[1]))} %",
                 f"seed 1 times out in {timeouts} of 400 high-density scenes ({g(_success(high_high[1]))} % success)",
                 f"seeds 0 and 2 reach {g(_success(high_high[0]))} and {g(_success(high_high[2]))} %"):
        assert text in results, text


def test_the_dial_tight_seed_0_runs_reproduce_the_pilot_record_for_record_and_the_results_say_so():
    """docs/results.md says that dial-tight's risk-10 % and risk-90 % runs of seed 0 repeat the pilot that chose
    the design (same settings and seed) and so are not independent of it; the records prove it, and that the
    pilot has no risk-50 % run. The other seeds differ from the pilot."""
    def episodes(path):
        return json.loads((DATA / path).read_text())["per_episode"]

    for risk in (10, 90):
        pilot = episodes(f"dial-tight-pilot/dial-tight/risk{risk}/seed0/eval_medium.json")
        assert len(pilot) == 1000 and pilot == episodes(f"dial-tight/risk{risk}/seed0/eval_medium.json")
        assert pilot != episodes(f"dial-tight/risk{risk}/seed1/eval_medium.json")
    assert not (DATA / "dial-tight-pilot" / "dial-tight" / "risk50").exists()
    text = (DATA.parent / "docs" / "results.md").read_text()
    assert "reproduce it record for record" in text and "the pilot had no risk-50 % run" in text
