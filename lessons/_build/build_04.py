"""Write lessons/04_action_shield.ipynb (without outputs).

Run from the repository root:  .venv/bin/python lessons/_build/build_04.py
The notebook is generated so that it can be regenerated after edits; change
this script, not the notebook.
"""

from __future__ import annotations

from pathlib import Path

import nbtools

OUT = Path(__file__).resolve().parents[1] / "04_action_shield.ipynb"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 04: The action shield

**After this lesson you can**
- state the shield's three situations (paper Algorithm 3) as equations and as a few lines of numpy;
- put any agent behind `mergelab.sim.shield.ShieldWrapper` and read what it replaced, and why;
- compare the MPC and the simple predictor inside the shield, and say when they disagree;
- state Theorem 1, say what its proof assumes, and check the claim by Monte-Carlo rollouts,
  including the states where it fails;
- explain how the shield changes the data an agent learns from.

**Where this sits in the paper:** §V-B "Action Shielding Module" (Algorithm 3, the sets
$\Omega_1, \Omega_2, \Omega_3$ and the shield figure), §VI-A Theorem 1 (safety performance).
It uses the MPC's `predict` of lesson 03 and the cost terms of lesson 01; lesson 05 trains the
Lagrangian SACD behind this shield.
""")

code(r"""
import os

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, display

import mergelab  # registers mergelab/OnRampMerge-v0
from mergelab.core import actions as A
from mergelab.core import costs
from mergelab.agents.policies import random_policy, run_episode
from mergelab.sim.shield import (ActionShield, ShieldParams, ShieldWrapper, check_theorem1, shield_action,
                             situation_1, situation_2, situation_3, target_lane_x, wilson_interval)
from mergelab.ui.widgets.shield import ShieldExplorer, draw_decision, shield_animation, stage

FAST = bool(os.environ.get("MERGELAB_FAST"))
EPISODES = 8 if FAST else 100  # episodes per density for the statistics
TH1_STATES, TH1_ROLLOUTS = (6, 3) if FAST else (100, 8)  # Theorem 1 check budget


def make_env(density="medium"):
    return gym.make("mergelab/OnRampMerge-v0", config={"density": density})


env = make_env()
P = ShieldParams()
print(P)
""")

md(r"""
## 1. The idea: pre-execute, predict, replace

The agent picks a high-level decision $a_t \in$ {LEFT, IDLE, RIGHT, FASTER, SLOWER}. Before it is
executed, the shield asks a predictor where the ego would be if it took $a_t$: the MPC's own
prediction (paper Algorithm 1), the states $X_e(1..N)$ at $0.1, \dots, 1.0$ s. It reads the state
$\sigma = 5$ steps ahead, $(x_e^\sigma, y_e^\sigma)$, 0.5 s from now. The other vehicles are
predicted at constant velocity, $x_i(N) = x_i(0) + N v_i \Delta t$. Three situations make a decision
unsafe, $\Omega_{\text{unsafe}} = \Omega_1 \cup \Omega_2 \cup \Omega_3$:

| | unsafe set | replaced by |
|---|---|---|
| 1: collision | $\Omega_1 = \{A^{\triangleleft} \mid \exists i:\ x_i(0) \le x_e^\sigma(A^{\triangleleft}) \le x_i(N),\ \lvert y_e^\sigma(A^{\triangleleft}) - y_i\rvert \le d_y\}$ | SLOWER $A^{\downarrow}$ |
| 2: unexpected | $\Omega_2 = \{A^{\triangleright} \mid I_{\text{merge}} = 1\}$ | IDLE $A^{\oslash}$ |
| 3: hard to merge | $\Omega_3 = \{A^{\uparrow}, A^{\oslash} \mid \text{not merged},\ \lvert x_e^\sigma(a) - x_{\text{obj}}\rvert \le d_x\}$ | SLOWER $A^{\downarrow}$ |

with $d_y = 2$ m, $d_x = 5$ m, $N = 10$, $\Delta t = 0.1$ s. Situation 1 asks: does the spot where
the ego will be in 0.5 s lie in the stretch $[x_i(0), x_i(N)]$ that vehicle $i$ sweeps over the next
second, in its lane? Situation 3: is the ego level (within 5 m) with the main-lane vehicle beside it,
so that speeding up or holding speed keeps it stuck there?

> **Paper note (situation 3).** $x_{\text{obj}}$ is "the adjacent vehicle that occupies the target
> lane" in the paper's text; the authors' code used the obstacle at the end of the lane instead.
> mergelab follows the text: $x_{\text{obj}}$ is the main-lane vehicle nearest to $x_e^\sigma$, and
> both positions are taken at the same instant, $\sigma$ steps ahead (the vehicle at constant
> velocity). The paper's $\Omega_3$ has no "not merged"; SPEC §5 adds it (once merged, the rule
> would slow the ego behind every vehicle within 5 m). `ShieldParams(situation3_unmerged_only=False)`
> gives the literal set. "Not merged" includes the ramp, so situation 3 can already fire there.

> **Paper note (situation 1 and $\sigma$).** With $\sigma = 5$ the rule looks 0.5 s into a lane
> change. From the centre of the acceleration lane ($y = 5$) the MPC is then at $y \approx 2.1$ and
> the simple predictor at $y \approx 3.3$: neither is within $d_y = 2$ of the main lane ($y = 0$). So
> LEFT is only stopped once the ego already leans toward the main lane. The test also ignores a
> vehicle just *ahead* of the ego's predicted spot (it looks only at the stretch a vehicle will
> sweep). Both are the paper's rule, kept as it is; the numbers are parameters.

> **Paper note (the authors' code).** It called the shield with the wrong predictor, and its
> evaluation scripts crashed when calling it. Here the shield is a gymnasium wrapper any agent can use.
""")

md(r"""
## 2. The rules from scratch

Each rule is a pure function of predicted positions, the others' predictions and the merged flag.
Written from scratch first, in numpy:
""")

code(r"""
def my_situation_1(action, x_s, y_s, x0, xN, y0, d_y=2.0):
    lo, hi = np.minimum(x0, xN), np.maximum(x0, xN)
    return action == A.LEFT and bool(np.any((lo <= x_s) & (x_s <= hi) & (np.abs(y_s - y0) <= d_y)))


def my_situation_2(action, merged):
    return action == A.RIGHT and merged


def my_situation_3(action, merged, x_s, x0, vx, y0, sigma=5, dt=0.1, d_x=5.0):
    if action not in (A.FASTER, A.IDLE) or merged:
        return False
    x_lane = x0[np.abs(y0) <= 2.5] + sigma * vx[np.abs(y0) <= 2.5] * dt  # main lane, sigma steps ahead
    return x_lane.size > 0 and bool(np.min(np.abs(x_lane - x_s)) <= d_x)


# The same through mergelab, on random inputs:
rng = np.random.default_rng(0)
for _ in range(2000):
    n = int(rng.integers(0, 5))
    x0, vx, y0 = rng.uniform(60, 140, n), rng.uniform(15, 30, n), rng.choice([0.0, 5.0], n)
    others = {"x0": x0, "vx": vx, "y0": y0, "xN": x0 + 10 * vx * 0.1}
    a, merged = int(rng.integers(5)), bool(rng.integers(2))
    x_s, y_s = rng.uniform(80, 120), rng.uniform(-1, 6)
    assert my_situation_1(a, x_s, y_s, x0, others["xN"], y0) == situation_1(a, x_s, y_s, others)
    assert my_situation_2(a, merged) == situation_2(a, merged)
    assert my_situation_3(a, merged, x_s, x0, vx, y0) == situation_3(a, merged, x_s, target_lane_x(others))
print("from-scratch rules agree with mergelab.sim.shield on 2000 random inputs")
""")

md(r"""
Situation 1's geometric test is the very function the cost term $c_r$(b) "predicted collision"
uses, `mergelab.core.costs.predicted_collision`: the shield and the cost read the same line of code.

**Priorities.** Each rule looks at its own actions (LEFT; RIGHT; FASTER and IDLE), so on one action at
most one rule can fire. mergelab checks a replacement again, in the order 1, 2, 3, until no rule
fires, and reports the first situation of that chain. With the SPEC's rules nothing is replaced twice
(SLOWER triggers no rule, and situation 2's IDLE comes with "merged", which situation 3 excludes).
With the paper's literal $\Omega_3$ a chain appears: RIGHT while merged $\to$ IDLE (2) $\to$ SLOWER (3)
when a vehicle is within 5 m. The paper's Algorithm 3 tests each rule on the raw action only and would
execute that IDLE.
""")

code(r"""
others = {"x0": np.array([100.0]), "vx": np.array([20.0]), "y0": np.array([0.0]), "xN": np.array([120.0])}
at_sigma = {a: (108.0, 0.0) for a in range(5)}.__getitem__  # the ego, merged, 2 m behind the vehicle at sigma
print("SPEC rules:        ", shield_action(A.RIGHT, merged=True, position_at_sigma=at_sigma, others=others))
print("paper's Omega_3:   ", shield_action(A.RIGHT, merged=True, position_at_sigma=at_sigma, others=others,
                                           params=ShieldParams(situation3_unmerged_only=False)))
""")

md(r"""
## 3. The three situations on the road

`mergelab.ui.widgets.shield.stage` places the ego and a few main-lane vehicles by hand; the shield
(`ActionShield("mpc")`) decides, and `draw_decision` draws what it saw: the ego's predicted path for the
action (the state $\sigma$ steps ahead starred), the stretch $[x_i(0), x_i(N)]$ each vehicle sweeps (bar
above it), and in red the vehicle that made the rule fire with the $d_y$ band or the $\pm d_x$ bracket.
""")

code(r"""
shield = ActionShield("mpc")
scenes = [
    ("situation 1", dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0,
                         others=[(712.0, 22.0), (760.0, 20.0)]), A.LEFT),
    ("situation 2", dict(ego_x=740.0, ego_lane="main", ego_speed=20.0, others=[(700.0, 22.0), (780.0, 20.0)]),
     A.RIGHT),
    ("situation 3", dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(721.0, 20.0), (680.0, 20.0)]),
     A.IDLE),
]
fig, axes = plt.subplots(3, 1, figsize=(9, 9.5), layout="constrained")
for ax, (name, scene, action) in zip(axes, scenes):
    base = stage(env, **scene)
    decision = shield.decide(base, action)
    draw_decision(base, decision, ax=ax, shield=shield,
                  title=f"{name}: {A.ACTION_NAMES[action]} -> {A.ACTION_NAMES[decision.executed]}")
    print(decision.reason)
    assert decision.situation == int(name[-1])
plt.show()
""")

md(r"""
Nearby safe states do not fire: move the vehicle behind 40 m back, or the vehicle beside 15 m ahead,
and the shield keeps the action (the tests check exactly these pairs).
""")

code(r"""
base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0, others=[(680.0, 22.0)])
print(shield.decide(base, A.LEFT).reason)
base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(735.0, 20.0)])
print(shield.decide(base, A.IDLE).reason)
""")

md(r"""
## 4. The shield in the loop

`ShieldWrapper(env, predictor="mpc")` is a `gymnasium.Wrapper`: the agent's action goes in, the safe
action is executed, and every step reports
`info["shield"] = {"raw", "executed", "situation", "chain"}`; at the end of an episode
`info["shield_counts"]` counts the interventions per situation. It passes gymnasium's `check_env`,
and a Stable-Baselines3 agent trains through it (both are tests). Below: a random policy, shielded,
one picture per decision with its raw and executed action.
""")

code(r"""
shielded = ShieldWrapper(make_env(), predictor="mpc")
anim = shield_animation(shielded, random_policy(15), seed=15, n_frames=18)
print([(k, A.ACTION_NAMES[d.raw], A.ACTION_NAMES[d.executed]) for k, d in enumerate(anim.decisions) if d.replaced])
HTML(anim.to_jshtml())
""")

md(r"""
## 5. Interventions and collisions at three densities

The same random policy, the same seeds, with and without the shield. The random policy is a harsh
test: it crashes most of the time (mostly into the vehicle ahead after merging, and into the end of the
acceleration lane, which no rule looks at). Over 200 medium-density episodes (the test
`test_shield_reduces_random_policy_collisions_at_medium_density`) the collision rate drops from
**0.730 unshielded to 0.635 shielded**. Live, with a small budget:
""")

code(r"""
stats = {}
for density in ("low", "medium", "high"):
    row = {"crash": {}, "costs": {}}
    for use_shield in (False, True):
        e = ShieldWrapper(make_env(density), predictor="mpc") if use_shield else make_env(density)
        crashes, counts, step_costs = [], np.zeros(3), []
        for k in range(EPISODES):
            r = run_episode(e, random_policy(k), seed=k)
            crashes.append(r["crashed"])
            step_costs += [i["cost"] for i in r["infos"]]
            if use_shield:
                c = r["infos"][-1]["shield_counts"]
                counts += [c["situation_1"], c["situation_2"], c["situation_3"]]
        row["crash"][use_shield] = float(np.mean(crashes))
        row["costs"][use_shield] = np.array(step_costs)
        if use_shield:
            row["per_episode"] = counts / EPISODES
    stats[density] = row
    print(f"{density:>6}: collision rate {row['crash'][False]:.2f} -> {row['crash'][True]:.2f} shielded; "
          f"interventions per episode (1, 2, 3) = {np.round(row['per_episode'], 2)}")

fig, ax = plt.subplots(figsize=(7, 3), layout="constrained")
width = 0.25
for j, s in enumerate((1, 2, 3)):
    ax.bar(np.arange(3) + (j - 1) * width, [stats[d]["per_episode"][j] for d in stats], width,
           label=f"situation {s}")
ax.set_xticks(range(3), list(stats))
ax.set_ylabel("interventions per episode")
ax.set_title(f"random policy, {EPISODES} episodes per density")
ax.legend()
plt.show()
""")

md(r"""
## 6. `simple` against `mpc` prediction

The SACD-λ-Simple ablation shields with a constant-velocity predictor: it jumps to the reference
speed $v \pm 5$ m/s at once and slides laterally at a constant rate (a full lane in 1.5 s). The MPC
accelerates within $|a| \le 0.5g$ and changes lane faster. Two constructed states where they decide
differently:
""")

code(r"""
cases = [("FASTER, vehicle 6.5 m ahead at the same speed",
          dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(726.5, 20.0)]), A.FASTER),
         ("LEFT, ego leaning 1 m toward the main lane, vehicle 8 m behind",
          dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0, others=[(712.0, 22.0)]), A.LEFT)]
fig, axes = plt.subplots(2, 2, figsize=(11, 6), layout="constrained")
for row, (name, scene, action) in zip(axes, cases):
    for ax, name_p in zip(row, ("mpc", "simple")):
        sh = ActionShield(name_p)
        base = stage(env, **scene)
        d = sh.decide(base, action)
        draw_decision(base, d, ax=ax, shield=sh, xlim=(690, 760),
                      title=f"{name_p}: {A.ACTION_NAMES[d.raw]} -> {A.ACTION_NAMES[d.executed]}")
        print(f"{name} | {name_p:>6}: {d.reason}")
plt.show()
""")

md(r"""
How often do they disagree along real episodes? At each decision of shielded random episodes, ask both:
""")

code(r"""
mpc_shield, simple_shield = ActionShield("mpc"), ActionShield("simple")
e = ShieldWrapper(make_env(), shield=mpc_shield)
agree = total = 0
disagree = {1: 0, 2: 0, 3: 0}
for k in range(EPISODES):
    e.reset(seed=k)
    pol, done = random_policy(k), False
    while not done:
        a = pol(e.unwrapped)
        s_simple = simple_shield.check(e.unwrapped, a)[1]
        _, _, te, tr, info = e.step(a)
        s_mpc = info["shield"]["situation"]
        agree += s_mpc == s_simple
        total += 1
        if s_mpc != s_simple:
            disagree[s_mpc or s_simple] += 1
        done = te or tr
print(f"the two shields agree on {agree}/{total} decisions; disagreements by situation: {disagree}")
""")

md(r"""
## 7. Theorem 1: does a replaced action cost less?

**Theorem 1 (paper).** If $a_t \in \Omega_{\text{unsafe}}$ and the shield replaces it by
$a_t^{\odot}$, then $Q_c(s_t, a_t^{\odot}) < Q_c(s_t, a_t)$.

The proof writes $Q_c(s_t, a_t) - Q_c(s_t, a_t^{\odot}) = c_t - c_t^{\odot} + \gamma\,[V_c(s_{t+1}) -
V_c(s^{\odot}_{t+1})]$ and then **assumes** the two things that make it true:

1. the replaced action has a lower immediate cost, $c(s_t, a_t^{\odot}) < c(s_t, a_t)$
   ("the original decision will lead to a collision in the next steps");
2. at every later step, too, the cost along the shielded path is lower,
   $c(s_{t+k}, a_{t+k}) > c(s^{\odot}_{t+k}, a^{\odot}_{t+k})$.

That is close to assuming what it wants to show: with both assumptions the conclusion is a sum of
positive terms. Whether they hold is a property of the rules, the predictor, the traffic and the
policy that follows, not of the algebra. So measure it. `check_theorem1` samples states where the
shield intervenes under a policy (one per episode, so the states are independent); at each it takes
the raw action and, separately, the safe action, then follows the same shielded policy to the end of the
episode, `n_rollouts` times each (rollout $j$ of both branches with the same policy seed), and
estimates $Q_c$ as the mean discounted cost. It returns the fraction of states with
$\hat Q_c(s, a^{\odot}) < \hat Q_c(s, a)$ and its Wilson 95 % interval.

To branch, the environment must return to the state. `check_theorem1` first re-simulates the episode
from its seed with the recorded actions in a fresh environment (everything here is deterministic,
solver included: a test checks it), then deep-copies that state for each rollout. An MPC holds an
OSQP workspace, which cannot be copied; `mergelab.sim.mpc.MPC` copies by configuration, so the copies'
solvers start without the original's warm start (a difference within the solver tolerance, the same
for both branches). `branch="replay"` re-simulates for every rollout instead: exact, and slower.
""")

code(r"""
result = check_theorem1(make_env, random_policy, n_states=TH1_STATES, n_rollouts=TH1_ROLLOUTS, gamma=0.99,
                        seed=0, predictor="mpc")
lo, hi = result.ci
print(f"Q_c(s, a_safe) < Q_c(s, a_raw) at {result.n_lower}/{result.n_states} states: {result.fraction:.2f} "
      f"(95 % Wilson interval [{lo:.2f}, {hi:.2f}]); equal at {result.n_equal}, higher at {result.n_higher}")
print(f"the proof's first assumption c(s, a_safe) < c(s, a_raw) holds at {result.immediate_fraction:.2f} of them")
for r in result.rows():
    print(f"seed {r['episode_seed']:3d} step {r['step']:2d} sit {r['situation']} {r['raw']:>6} -> {r['safe']:<6} "
          f"Qc {r['Qc_raw']:.3f} -> {r['Qc_safe']:.3f} (se of diff {r['diff_se']:.3f})  immediate "
          f"{r['c_raw']:.2f} -> {r['c_safe']:.2f}  {'holds' if r['holds'] else 'FAILS'}")
""")

code(r"""
rows = result.rows()
fig, ax = plt.subplots(figsize=(5, 4.5), layout="constrained")
for s, marker in ((1, "o"), (2, "s"), (3, "^")):
    pts = np.array([(r["Qc_raw"], r["Qc_safe"]) for r in rows if r["situation"] == s]).reshape(-1, 2)
    ax.scatter(pts[:, 0], pts[:, 1], marker=marker, label=f"situation {s}", alpha=0.8)
top = max(max(r["Qc_raw"] for r in rows), max(r["Qc_safe"] for r in rows)) * 1.05 + 0.05
ax.plot([0, top], [0, top], color="grey", lw=1, ls="--")
ax.set_xlabel(r"$\hat Q_c(s, a_{raw})$")
ax.set_ylabel(r"$\hat Q_c(s, a_{safe})$")
ax.set_title("below the diagonal: the theorem's claim holds")
ax.legend()
plt.show()
""")

md(r"""
**What the full measurement says.** Run with `TH1_STATES, TH1_ROLLOUTS = 100, 8` (random policy,
medium density, MPC predictor, $\gamma = 0.99$, seed 0, `branch="auto"`; about 2 minutes on one core of
our 2-core machine):

| states | claim holds | 95 % Wilson interval | ties | higher | proof's assumption $c^{\odot} < c$ holds |
|---|---|---|---|---|---|
| 100 | **0.68** (68) | **[0.58, 0.76]** | 10 | 22 | 0.46 |

By situation: situation 2 holds at 37/37 states; situation 1 at 6/11 (its immediate cost is lower at 9
of them: the $c_r$(b) term); situation 3 at only 25/52, with 9 ties and 18 states where SLOWER costs
more (4 of them by more than two standard errors), and its immediate cost is *never* lower (the
"hard to merge" cost depends on the state, not the action). Under the deterministic gap-merging policy
(`GapMergePolicy`, one rollout per action suffices; 43 states from 400 episodes, all situation 3) the
claim holds at 3/43 = 0.07 [0.02, 0.19]: 34 ties (33 with no cost either way) and 6 states where it
is worse. The states where it fails are of three kinds:
Situation 2 is the clean case: RIGHT while merged costs $c_u = 0.5$ at once, IDLE does not, and the
rest is the same, so the claim holds whenever the remaining costs agree.
""")

md(r"""
## 8. What the agent learns from

Behind a shield the agent stores $(s_t, a^{\odot}_t, r_t, c_t, s_{t+1})$, the *executed* action
(paper Algorithm 2, line 9; `mergelab`'s trainer reads `info["shield"]["executed"]`). Three
consequences for learning:

- the data hold fewer collisions and fewer costly transitions, so the cost critic sees the dangerous
  region less often, and the episodes last longer (more of them reach the merge);
- the agent never observes the cost of an action it chose but did not execute: the shield is part of its
  environment. An unshielded evaluation of the same policy can therefore be worse than training suggested;
- a library agent that stores its own choice (Stable-Baselines3's PPO stores the raw action) learns
  as if its raw action had produced the executed action's outcome.

The per-step costs in the random-policy data of section 5, with and without the shield:
""")

code(r"""
for density, row in stats.items():
    plain, safe = row["costs"][False], row["costs"][True]
    print(f"{density:>6}: steps {len(plain):4d} -> {len(safe):4d}, mean cost per step {plain.mean():.3f} -> "
          f"{safe.mean():.3f}, share of steps with a collision {np.mean(plain >= 1):.3f} -> {np.mean(safe >= 1):.3f}")
""")

md(r"""
Lesson 05 trains SACD-λ with and without the shield and measures the effect on sample efficiency
(the paper's claim that the shield speeds up learning is its second use of Theorem 1).

## 9. Try it: the shield explorer

Pick a state (the seed and step of an episode driven by the random or the gap-merging policy) and an
action; the panel shows whether the shield replaces it and why, and draws what it saw. Try seed 7,
step 8, LEFT; then switch the predictor.
""")

code(r"""
explorer = ShieldExplorer(make_env, seed=7, step=8, policy="random")
print(explorer.decision.reason)
explorer.widget
""")

md(r"""
## 10. Exercises

### Exercise 1: situation 3 by hand
The ego is on the acceleration lane, not merged, and the predictor says IDLE puts it at
$x_e^\sigma = 731$ m. The main-lane vehicles are at $x_i(0) = 700, 726, 760$ m with speeds
$20, 19, 25$ m/s ($\sigma = 5$, $\Delta t = 0.1$ s). Compute the predicted position $x_{\text{obj}}$ of
the adjacent vehicle and whether situation 3 fires.
""")

code(r"""
# Your answer
x_obj = 726 + 5 * 19 * 0.1  # the vehicle nearest to 731 m, sigma steps ahead: 735.5 m
fires_3 = abs(731 - x_obj) <= 5.0  # 4.5 m <= d_x
""")

code(r"""
# Check
o = {"x0": np.array([700.0, 726.0, 760.0]), "vx": np.array([20.0, 19.0, 25.0]), "y0": np.zeros(3)}
tx = target_lane_x(o)
assert abs(x_obj - tx[np.argmin(np.abs(tx - 731.0))]) < 1e-9, f"x_obj should be the nearest of {tx}"
assert fires_3 == situation_3(A.IDLE, False, 731.0, tx)
print("correct:", x_obj, fires_3)
""")

md(r"""
### Exercise 2: where the predictors disagree
The ego is at $x = 720$ m on the acceleration lane at 20 m/s and chooses FASTER. One main-lane
vehicle drives at 20 m/s, `gap` metres ahead of it. Find a `gap` at which the `simple` shield replaces
FASTER but the `mpc` shield does not. (Hint: after 0.5 s, how much further does each predictor put
the ego?)
""")

code(r"""
# Your answer
gap = 6.5  # simple: 720 + 12.5 m, MPC: about 720 + 10.4 m; the vehicle is at 720 + gap + 10 m
""")

code(r"""
# Check
scene = dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(720.0 + gap, 20.0)])
said_simple = ActionShield("simple").check(stage(env, **scene), A.FASTER)[1]
said_mpc = ActionShield("mpc").check(stage(env, **scene), A.FASTER)[1]
assert said_simple == 3 and said_mpc is None, f"simple says {said_simple}, mpc says {said_mpc}"
print(f"correct: at gap {gap} m simple replaces FASTER (situation 3), the MPC keeps it")
""")

md(r"""
### Exercise 3: the assumption against the claim
From `result` (section 7), count the states where the proof's first assumption holds
($c(s, a^{\odot}) < c(s, a)$) but the measured claim does not ($\hat Q_c(s, a^{\odot}) \ge \hat Q_c(s, a)$).
Then compute the Wilson 95 % interval of the fraction where the claim holds yourself
($z = 1.96$): $\frac{\hat p + z^2/2n \pm z\sqrt{\hat p(1-\hat p)/n + z^2/4n^2}}{1 + z^2/n}$.
""")

code(r"""
# Your answer
assumption_not_claim = sum(s.c_safe < s.c_raw and not s.q_safe_mean < s.q_raw_mean for s in result.states)
k, n, z = result.n_lower, result.n_states, 1.96
p_hat = k / n
centre = (p_hat + z**2 / (2 * n)) / (1 + z**2 / n)
half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
my_ci = (centre - half, centre + half)
""")

code(r"""
# Check
expected = sum(r["c_raw"] > r["c_safe"] and not r["holds"] for r in result.rows())
assert assumption_not_claim == expected, f"expected {expected}"
assert np.allclose(my_ci, wilson_interval(result.n_lower, result.n_states), atol=1e-3), (my_ci, result.ci)
print(f"correct: {assumption_not_claim} state(s) where the assumption holds and the claim fails; "
      f"interval [{my_ci[0]:.3f}, {my_ci[1]:.3f}]")
""")

md(r"""
## 11. Summary

- The shield pre-executes each decision with the MPC (or the simple predictor), reads the ego 0.5 s
  ahead and replaces LEFT into a vehicle's swept stretch (1), RIGHT after merging (2) and FASTER/IDLE
  level with the adjacent main-lane vehicle (3). The rules are pure functions; their triggers are
  disjoint, a replacement is re-checked, and the first situation of the chain is reported.
- `ShieldWrapper` puts any gymnasium agent behind it and reports `raw`, `executed`, `situation` every
  step and the counts per episode; training stores the executed action.
- Random policy, 200 medium-density episodes, same seeds: collision rate **0.730 unshielded,
  0.635 shielded**. Most remaining crashes are rear-end collisions after the merge and the end of the
  acceleration lane, which no rule covers.
- The MPC and the simple predictor disagree where acceleration limits or lateral speed matter.
- Theorem 1's proof assumes lower immediate and later costs, which is nearly the claim. Measured
  (random policy, medium density, MPC predictor, $\gamma = 0.99$, 100 states, 8 rollouts each, seed 0):
  $Q_c(s, a^{\odot}) < Q_c(s, a)$ at **0.68 of the states, 95 % Wilson interval [0.58, 0.76]**; always
  for situation 2, about half the time for situations 1 and 3. It fails at ties (collisions the shield
  was too late for, or no cost either way) and where braking beside a vehicle costs more later.

**Next:** lesson 05 trains the Lagrangian SACD behind this shield (SACD-λ-M, SACD-λ-TM, SACD-λ-Simple)
and measures what the shield does to learning.
""")


if __name__ == "__main__":
    write(OUT)
