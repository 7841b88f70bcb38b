"""Write lessons/07_human_aligned_merging.ipynb (without outputs) and its solutions file.

Run from the repository root:  .venv/bin/python lessons/_build/build_07.py
Change this script, not the notebook.
"""

from __future__ import annotations

from pathlib import Path

import nbtools

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "07_human_aligned_merging.ipynb"
SOLUTIONS = HERE.parent / "solutions" / "07_human_aligned_merging.py"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 07: The risk dial — human-aligned merging end to end

**After this lesson you can**
- follow a person's risk preference through the fuzzy cost limit (lesson 02) to the merge the car performs;
- compare policies trained for a conservative, a neutral and an aggressive user;
- use one risk-conditioned policy for every user (beyond the paper), and say where it matches the
  separately trained policies and where it does not;
- drive the merge yourself and compare your driving with the policy's.

**Where this sits in the paper:** §III-C (risk levels and cost limits), §VII (results per risk level,
the human-driver comparison figure). The risk-conditioned policy goes beyond the paper, which
retrains a policy for every user.
""")

code(r"""
import json
import os
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
FAST = bool(os.environ.get("MERGELAB_FAST"))

from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import display

import mergelab
from mergelab.core import fuzzy
from mergelab.ui.plots import road as plots
from mergelab.run.drive import drive
from mergelab.run.evaluate import load_policy_fn
from mergelab.agents.policies import GapMergePolicy
from mergelab.sim.shield import ShieldWrapper
from mergelab.ui.widgets.drive import DrivePanel
from mergelab.ui.widgets.risk import RiskDial

ROOT = Path(mergelab.__file__).resolve().parents[1]
DATA = ROOT / "data"
USERS = {"conservative": 10, "neutral": 50, "aggressive": 90}
RUN_DIRS = {"conservative": DATA / "risk" / "conservative", "neutral": DATA / "results" / "sacd-lag-tm" / "seed0",
            "aggressive": DATA / "risk" / "aggressive"}
PER_LEVEL = {USERS[name]: d / "policy.pt" for name, d in RUN_DIRS.items()}
CONDITIONED = DATA / "risk" / "risk-conditioned" / "policy.pt"
DENSITIES = ["high", "medium", "low"]
""")

md(r"""
## 1. From a person and the traffic to a cost limit

Lesson 02 turned a risk preference (0–100 %) and the traffic density $\rho$ into the CMDP's cost limit
$\eta$ by Mamdani inference. For the three users of this lesson:
""")

code(r"""
rhos = np.linspace(0.5, 1.0, 51)
fig, ax = plt.subplots(figsize=(6, 3.2), layout="constrained")
for name, risk in USERS.items():
    ax.plot(rhos, fuzzy.cost_limit(rhos, risk), label=f"{name} ({risk} %)")
ax.set_xlabel("traffic density ρ"); ax.set_ylabel("cost limit η"); ax.legend()
plt.show()
for name, risk in USERS.items():
    print(f"{name:12s} eta at rho 0.6 / 0.75 / 0.9:", [round(float(fuzzy.cost_limit(r, risk)), 4) for r in (0.6, 0.75, 0.9)])
""")

md(r"""
During training the density of each episode is drawn from the "medium" range $U[0.5, 1]$, so $\eta$
changes from episode to episode. The trainer computes $\eta$ from each episode's own $\rho$ and stores
it beside the transitions; the multiplier's loss is linear in $\eta$, so the multiplier follows the
mean limit of the transitions in the replay buffer. A single $\lambda$ therefore prices cost for a
*mixture* of limits: it cannot be exactly right for dense and light traffic at once, which is one
reason to let the policy see $\eta$ (section 3).

## 2. Three users, three policies

Each policy is SACD-λ-TM trained on medium density with the fuzzy $\eta$ of its user (commands,
commits, wall times and cores in `data/README.md`). Each was evaluated with `mergelab evaluate` on
400 episodes at each density, with the same evaluation seeds.
""")

code(r"""
def load_eval(path):
    return json.loads(Path(path).read_text())["metrics"]

def table(rows):
    head = f"{'policy':28s} " + " ".join(f"{d + ' ' + k:>14s}" for d in DENSITIES for k in ("succ%", "coll"))
    print(head)
    for name, evals in rows.items():
        print(f"{name:28s} " + " ".join(f"{evals[d]['success_rate']:14.1f} {evals[d]['collision_rate']:14.3f}" for d in DENSITIES))

per_level = {name: {d: load_eval(RUN_DIRS[name] / f"eval_{d}.json") for d in DENSITIES} for name in USERS}
table(per_level)
print()
print(f"{'policy':28s} " + " ".join(f"{d + ' cost':>12s} {d + ' time':>12s}" for d in DENSITIES))
for name, evals in per_level.items():
    print(f"{name:28s} " + " ".join(f"{evals[d]['average_cost']:12.3f} {evals[d]['average_time']:12.2f}" for d in DENSITIES))
""")

md(r"""
The expectation (the paper's, and this issue's) is that the conservative policy has the lowest
average cost and the longest average time, and the aggressive one the reverse. The cell below
checks it on the measured numbers and prints the verdict either way: a result is reported as
measured, not as hoped.
""")

code(r"""
for d in DENSITIES:
    cost = {n: per_level[n][d]["average_cost"] for n in USERS}
    time_ = {n: per_level[n][d]["average_time"] for n in USERS}
    c_ok = cost["conservative"] <= min(cost.values()) and cost["aggressive"] >= max(cost.values())
    t_ok = time_["conservative"] >= max(time_.values()) and time_["aggressive"] <= min(time_.values())
    print(f"{d:6s}: cost order {'as expected' if c_ok else 'NOT as expected'} {cost}; "
          f"time order {'as expected' if t_ok else 'NOT as expected'} { {k: round(v, 2) for k, v in time_.items()} }")
""")

md(r"""
## 3. One policy for every user (beyond the paper)

The risk-conditioned SACD-λ-TM (`mergelab train --algo sacd-lag-tm --risk-conditioned`) gets $\eta/0.1$
as an extra input of its policy and critics. During training each episode draws a risk preference
from $U[0, 100]\,\%$ and its $\eta$ from the fuzzy module, so the agent sees the whole range of limits.
The multiplier becomes a function of $\eta$: a **table over $\eta$ bins** (six bins of 0.01 over
[0.02, 0.08]). Each bin is its own constraint with its own projected dual ascent, exactly as in
lesson 05 for one $\lambda$; a small network would couple the multipliers and lose that per-constraint
meaning and the projection, for no gain on a one-dimensional, narrow input.

`mergelab evaluate --policy P --risk R` evaluates it at any risk level without retraining. Against
the separately trained policies, on the same evaluation seeds:
""")

code(r"""
conditioned = {name: {d: load_eval(CONDITIONED.parent / f"eval_r{risk}_{d}.json") for d in DENSITIES}
               for name, risk in USERS.items()}
rows = {}
for name in USERS:
    rows[f"{name} (separate)"] = per_level[name]
    rows[f"{name} (conditioned)"] = conditioned[name]
table(rows)
print()
for name in USERS:
    for d in DENSITIES:
        s, c = per_level[name][d], conditioned[name][d]
        print(f"{name:12s} {d:6s} cost separate {s['average_cost']:.3f} conditioned {c['average_cost']:.3f}   "
              f"time separate {s['average_time']:.2f} conditioned {c['average_time']:.2f}")
""")

md(r"""
What the committed numbers show (one seed each, 400 episodes per cell, so differences of a few
tenths of a percent are one or two episodes):

* The separately trained policies all merge almost always (≥ 99.25 % success). The conservative one
  takes the longest at every density, as expected; its average cost is *not* the lowest — at every
  density it is the highest of the three. With costs this small (0.003–0.015 per episode, against
  limits of 0.02–0.08) every policy meets its own limit by a wide margin, and the ordering of the
  costs is noise and training-run differences rather than the limit at work.
* The risk-conditioned policy orders its cost by risk at medium and light traffic (medium:
  0.012 → 0.017 → 0.022; low: 0.004 → 0.015 → 0.043 for risk 10 → 50 → 90 %), and its time grows a
  little with risk instead of shrinking. In dense traffic it is at 100 % for every user. Where the
  limit is loose (aggressive user, light traffic) it spends the cost it is allowed, and its success
  rate drops to 95 % there: success also requires an episode cost below 0.5.
* So one network does follow the dial, without retraining, but the dial moves cost more than it
  moves time; matching the separate policies is closest for the conservative user.
""")

code(r"""
obj = torch.load(CONDITIONED, weights_only=True)
table_ = obj["policy"]["lambdas"]
centres = np.linspace(0.025, 0.075, len(table_))
fig, ax = plt.subplots(figsize=(5, 3), layout="constrained")
ax.bar(centres, table_, width=0.008)
ax.set_xlabel("η bin"); ax.set_ylabel("λ"); ax.set_title("the multiplier table after training")
plt.show()
""")

md(r"""
## 4. The risk dial

Turn the risk preference and pick the traffic: the dial computes $\eta$, takes the risk-conditioned
policy, runs one shielded episode and shows it. (Headless, one run is made below with fixed values.)
""")

code(r"""
dial = RiskDial(conditioned=CONDITIONED, per_level=PER_LEVEL, risk=20, density="high", seed=3,
                frame_step=3 if FAST else 1)
display(dial)
res = dial.run()
print(res["how"], "| eta =", round(res["eta"], 4), "| success:", res["summary"]["success"])
""")

md(r"""
## 5. A human at the wheel

The paper compares its policy with a person driving by keyboard. Below, five buttons step the
environment one decision per click and show the road after each step; the trajectory is recorded.
For headless runs a scripted "human" stands in: it holds its speed, lines up with a gap and merges
into the first gap larger than a threshold (`mergelab.agents.policies.GapMergePolicy`).
""")

code(r"""
panel = DrivePanel(density="medium", seed=7)
display(panel)
for a in ["FASTER", "IDLE", "IDLE"]:  # what three clicks do
    panel.press(a)
print("after three clicks:", panel.session.trajectory().t[-1] + 0.1, "s recorded")
""")

code(r"""
seed = 7
human = drive(GapMergePolicy(min_front=10.0, min_rear=12.0), seed=seed, density="medium")
shielded = ShieldWrapper(gym.make("mergelab/OnRampMerge-v0", config={"density": "medium"}), predictor="mpc")
agent = drive(load_policy_fn(PER_LEVEL[50]), seed=seed, env=shielded)
fig = plots.compare_trajectories({"scripted human": human, "SACD-λ-TM (neutral)": agent})
plt.show()
for name, tr in [("scripted human", human), ("policy", agent)]:
    print(f"{name:15s} merged at {tr.merge_time} s, episode {tr.duration} s, success {tr.success}")
""")

md(r"""
The scripted human and the policy merge within half a second of each other on this seed; both
brake early on the ramp to line up with a gap and both use the full steering range briefly when
they change lane (the MPC's steering bound $\pi/8$, dashed). The paper's figure compares a person
at a keyboard; the panel above lets you make that run yourself and put it in the same figure with
`panel.session.trajectory()`.
""")

md(r"""
## 6. What "human-aligned" means here, and what it does not

* It means: the constraint of the CMDP is set by a function of a stated risk preference and of the
  traffic, and the policy (one per user, or one conditioned on $\eta$) keeps its expected cost under
  that limit. Different users get measurably different merges where the table in section 2 shows it.
* It does not mean that the car drives like a person, nor that the mapping is right for anyone: the
  fuzzy sets and rules are one expert's choice (paper Table I), there is no user study, and the risk
  preference is a number the user types, not something measured. The limit is on a cost the
  designers defined (collisions, predicted risk, unexpected decisions), not on the person's
  perceived risk.
* The numbers are simulation results on highway-env with IDM traffic that does not react to
  intentions; see lesson 06 for how they compare with the paper's.

## Exercises
""")

md(r"""
### Exercise 1: the limit a user gets

A user who says "risk 30 %" merges in traffic of density 0.85. Compute the cost limit with the fuzzy
module and store it in `eta_30`. Is it smaller than the neutral user's in the same traffic? Store the
answer in `stricter`.
""")

code(r"""
# your answer
eta_30 = float(fuzzy.cost_limit(0.85, 30))
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))
""")

code(r"""
# check
assert abs(eta_30 - float(fuzzy.cost_limit(0.85, 30))) < 1e-12
assert stricter == (float(fuzzy.cost_limit(0.85, 30)) < float(fuzzy.cost_limit(0.85, 50)))
print("Exercise 1:", round(eta_30, 4), "stricter than neutral:", stricter)
""")

md(r"""
### Exercise 2: the dial's choice

Without a risk-conditioned policy, which per-level policy does the dial use for a user at 65 %?
Use `mergelab.ui.widgets.risk.choose_policy` and store the path in `chosen`.
""")

code(r"""
from mergelab.ui.widgets.risk import choose_policy
chosen, how = choose_policy(65, conditioned=None, per_level=PER_LEVEL)
print(how)
""")

code(r"""
# check
assert chosen == PER_LEVEL[50], "65 % is nearer to 50 % than to 90 %"
print("Exercise 2: correct")
""")

md(r"""
## Summary

* A risk preference becomes a cost limit through the fuzzy module, and the limit becomes a policy
  through constrained RL; the per-level tables show what that changes in the merge.
* One risk-conditioned policy, with $\eta$ in its input and a multiplier per $\eta$ bin, serves every
  user without retraining; the comparison above says where it matches the separate policies.
* A person (or a scripted driver) can be put beside the policy on the same seed, with the paper's
  speed/acceleration/steering/yaw figure.

This is the last lesson: the library behind it is `mergelab`, and every number shown came from a
command you can run again.
""")


def solutions() -> str:
    return '''"""Solutions of lesson 07 (the risk dial). Run: python lessons/solutions/07_human_aligned_merging.py"""

from pathlib import Path

from mergelab.core import fuzzy
from mergelab.ui.widgets.risk import choose_policy

# Exercise 1
eta_30 = float(fuzzy.cost_limit(0.85, 30))
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))
print("eta(0.85, 30 %) =", round(eta_30, 4), "stricter than neutral:", stricter)

# Exercise 2: the nearest per-level risk to 65 % is 50 %
per_level = {10: Path("data/risk/conservative/policy.pt"), 50: Path("data/results/sacd-lag-tm/seed0/policy.pt"),
             90: Path("data/risk/aggressive/policy.pt")}
chosen, how = choose_policy(65, conditioned=None, per_level=per_level)
assert chosen == per_level[50]
print(how)
'''


if __name__ == "__main__":
    write(OUT, (SOLUTIONS, solutions()))
