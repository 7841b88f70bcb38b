"""Write lessons/01_merge_as_cmdp.ipynb (without outputs) and its solutions file.

Run from the repository root:  .venv/bin/python lessons/_build/build_01.py
Change this script (and cells_01_cmdp.py), not the notebook.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbtools

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import cells_01_cmdp  # noqa: E402

OUT = HERE.parent / "01_merge_as_cmdp.ipynb"
SOLUTIONS = HERE.parent / "solutions" / "01_merge_as_cmdp.py"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 01: The merge task as a constrained MDP

**After this lesson you can**
- describe the on-ramp merge scenario of the paper and drive it with `mergelab`;
- read its state, its five actions, its reward $r = r_s + r_g + r_v$ and its cost $c = c_a + c_r + c_u$;
- state the CMDP objective and its Lagrangian, and solve a small CMDP exactly (linear programme)
  and by primal-dual iteration, seeing why a fixed penalty is not enough;
- evaluate hand-written policies on the merge at three traffic densities.

**Where this sits in the paper:** §III (Problem Statement): §III-B the CMDP (state, action, reward,
cost, Eqs. (1)–(3)), §VI-B the scenario settings, and the theoretical analysis of §V (Lemma 1,
Theorem 2) for the primal-dual part.
""")

code(r"""
import os
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")  # headless rendering (not "dummy": black frames)
FAST = bool(os.environ.get("MERGELAB_FAST"))

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, display

import mergelab
from mergelab.core import actions as A
from mergelab.core import costs
from mergelab.ui.plots import road as plots
from mergelab.sim.env import GEOMETRY
from mergelab.agents.policies import GapMergePolicy, always, run_episode

print("mergelab", mergelab.__version__)
""")

md(r"""
## 1. The scenario

The ego vehicle (green) starts on the entrance ramp, 80 m before the merge zone. The merge zone is
a 70 m acceleration lane beside the main lane, closed at its end by an obstacle. Eleven vehicles
(blue) drive on the main lane, controlled by the Intelligent Driver Model (IDM); they do not change
lane and do not cooperate. The ego must merge into a gap and reach the goal, 30 m past the end of
the merge zone, within 30 s.

| item | value |
|---|---|
| lanes | main lane at $y=0$, acceleration lane at $y=5$, width 5 m |
| merge zone | 70 m, closed by an obstacle |
| ego start | on the ramp, 80 m before the merge zone |
| goal | 30 m past the merge zone |
| simulation / decisions | 10 Hz / 2 Hz |
| episode end | collision or goal (terminated), 30 s (truncated) |
""")

code(r"""
env = gym.make("mergelab/OnRampMerge-v0", render_mode="rgb_array", config={"density": "medium"})
obs, info = env.reset(seed=0)
ax = plots.draw_road(env, title=f"reset(seed=0): rho = {info['rho']:.2f}")
plt.show()
print("merge zone:", GEOMETRY.merge_start, "to", GEOMETRY.merge_end, "m; goal at", GEOMETRY.goal_x, "m")
""")

md(r"""
An episode of the hand-written gap-merging driver (section 5), rendered headless by highway-env and
shown as an inline animation:
""")

code(r"""
frames, summary = plots.record_episode(env, GapMergePolicy(), seed=0)
step = 2 if FAST else 1
display(HTML(plots.episode_html(frames[::step], fps=10 // step,
                                captions=plots.frame_captions(summary)[::step])))
print("success:", summary["success"], " time:", summary["time"], "s  cost:", round(summary["cost"], 2))
""")

md(r"""
### Traffic density

Vehicle $i+1$ follows vehicle $i$ at the distance

$$ d_{i,i+1} = d_s + \frac{v_{i+1}}{\rho}, \qquad d_s = 12\ \text{m}, $$

that is, a time headway of $1/\rho$ seconds on top of a safety distance. A larger $\rho$ means
denser traffic. Initial speeds are drawn from $U[17, 27]$ m/s.

> **Paper note (spacing).** The paper prints $d_{i,i+1} = d_s + \rho\, v_{i+1}$ (§VI-B). With that
> formula a *larger* $\rho$ would make the traffic *sparser*, contradicting the paper's own names
> "low density $\rho\in[0.5, 0.7)$" and "high density $\rho \in (0.8, 1]$". The authors' code uses
> $v/\rho$; so does mergelab.

> **Paper note (medium density).** The paper calls $\rho \in [0.5, 1]$ "medium". That is really the
> *mixed* range that contains both others, and it is what the authors train on. mergelab keeps it:
> the preset `"medium"` draws $\rho \sim U[0.5, 1]$; `"low"` $U[0.5, 0.7)$; `"high"` $U(0.8, 1]$.
""")

code(r"""
# the spacing, checked on the built road
env.reset(seed=1, options={"config": {"density": 0.8}})
traffic = sorted(env.unwrapped.traffic(), key=lambda v: -v.position[0])
for front, rear in list(zip(traffic, traffic[1:]))[:4]:
    gap = front.position[0] - rear.position[0]
    print(f"v_rear = {rear.speed:5.2f} m/s   gap = {gap:6.2f} m   d_s + v/rho = {12 + rear.speed / 0.8:6.2f} m")
env.reset(seed=1, options={"config": {"density": "medium"}})
""")

md(r"""
## 2. State and actions

The paper describes each vehicle $i$ by $s^i = (p^i, x^i, y^i, v^i_x, v^i_y)$: a presence flag, and
position and velocity relative to the ego (§III-B, Eq. (1)). mergelab's observation is a $9\times 5$
array, flattened to 45 floats in $[-1, 1]$:

* row 0, the **ego row**: $(1,\ (x - x_{\text{merge end}})/200,\ y/15,\ v_x/30,\ v_y/30)$, absolute;
* rows 1–8: the 8 nearest other vehicles within 100 m, ahead **and** behind, relative to the ego
  (divided by 100 m, 15 m, 30 m/s), nearest first; zero rows where there is no vehicle.

> **Paper note (ego row).** The authors' code drops the ego row, so its policy cannot see where it
> is on the ramp nor how fast it goes. mergelab keeps it. The observation is computed in numpy
> (highway-env's stock `KinematicObservation` builds a pandas frame every step, about ten times slower).

The five actions are highway-env's `DiscreteMetaAction`:

| index | name | effect |
|---|---|---|
| 0 | `LEFT` | target lane: the lane to the left (from the acceleration lane: the main lane) |
| 1 | `IDLE` | keep lane, reference speed $v_r = v$ |
| 2 | `RIGHT` | target lane: the lane to the right |
| 3 | `FASTER` | $v_r = v + 5$ m/s (clipped to [0, 30]) |
| 4 | `SLOWER` | $v_r = v - 5$ m/s |

> **Paper note (action order).** The paper lists its actions as
> $[A^\triangleleft, A^\triangleright, A^\uparrow, A^\oslash, A^\downarrow]$ = [left, right,
> accelerate, idle, decelerate], a different order from highway-env's. Always map actions by
> **name** (`mergelab.core.actions.LEFT`, ...), never by position.
""")

code(r"""
rows = obs.reshape(9, 5)
print("features: p, x, y, vx, vy")
print(np.round(rows, 3))
print("ego row un-normalised: x - merge_end =", rows[0, 1] * 200, "m, y =", rows[0, 2] * 15, "m, v =", rows[0, 3] * 30, "m/s")
print({i: A.ACTION_NAMES[i] for i in range(A.N_ACTIONS)})
""")

md(r"""
## 3. Reward

$$ r = r_s + r_g + r_v, \qquad
r_v = \begin{cases} +0.1 & |v_{\text{ego}} - v_{\text{ave}}| \le \kappa\, v_{\text{ave}} \\ -0.5 & \text{otherwise}\end{cases},
\quad \kappa = 0.2, $$

with $v_{\text{ave}}$ the mean speed of the other vehicles within 100 m; $r_s = +5$ once, when the
ego completes its merge without collision; $r_g = +10$ once, at the goal.

## 4. Cost

$$ c = c_a + c_r + c_u $$

* $c_a = 1$ when the ego collides;
* $c_r$, risky behaviour, judged on **predicted** states: the ego's predicted state
  $\sigma = 5$ steps (0.5 s) ahead under the executed action, and the other vehicles at constant
  velocity over the horizon $N = 10$:
  (a) $+0.2$ failing to merge: not merged and the predicted position within $d_x = 5$ m of the end of
  the merge zone, or past it; (b) $+0.2$ predicted collision: for some vehicle $i$,
  $x_i(0) \le x_e^\sigma \le x_i(N)$ and $|y_e^\sigma - y_i| \le d_y = 2$ m (the test of the shield's
  situation 1, lesson 04); (c) $+0.1$ hard to merge: in the merge zone, not merged, and the target
  lane occupied, $\mathbb{1}_{\text{occupied}} = \max_i [\,|v_x^i| \le 1.5 \wedge |x^i| \le 5\,]$;
* $c_u = 0.5$, unexpected decision: `RIGHT` while merged, or `RIGHT` on the ramp.

`info["cost"]` carries $c$ every step and `info["cost_terms"]` each term. The terms are pure functions
in `mergelab.core.costs`; first the occupancy indicator from scratch, then the library:
""")

code(r"""
def my_lane_occupied(rel_x, rel_vx):
    # 1_occupied = max_i [ |vx_i| <= 1.5 and |x_i| <= 5 ]
    return max((abs(vx) <= 1.5 and abs(x) <= 5.0) for x, vx in zip(rel_x, rel_vx)) if len(rel_x) else False

rng = np.random.default_rng(0)
for _ in range(200):
    rel_x, rel_vx = rng.uniform(-12, 12, 4), rng.uniform(-4, 4, 4)
    assert my_lane_occupied(rel_x, rel_vx) == costs.lane_occupied(rel_x, rel_vx)
print("from-scratch occupancy indicator agrees with mergelab.core.costs.lane_occupied")
""")

code(r"""
# the cost terms along two episodes: never merging (always IDLE) and the gap-merging driver
fig, axes = plt.subplots(1, 2, figsize=(11, 3), sharey=True, layout="constrained")
for ax, (name, policy) in zip(axes, [("always IDLE", always(A.IDLE)), ("gap merging", GapMergePolicy())]):
    res = run_episode(env, policy, seed=2)
    t = [i["time"] for i in res["infos"]]
    for term in ["c_a", "c_r_fail", "c_r_collision", "c_r_occupied", "c_u"]:
        ax.step(t, [i["cost_terms"][term] for i in res["infos"]], where="post", label=term)
    ax.set_title(f"{name}: success={res['success']}, cost={res['cost']:.1f}")
    ax.set_xlabel("time [s]")
axes[0].set_ylabel("cost term")
axes[1].legend(fontsize=8)
plt.show()
""")

md(r"""
### Exercise 1: spacing and cost

(a) At $\rho = 0.8$, how far behind its leader starts a vehicle driving at 20 m/s? Store it in
`gap_20`.
(b) Run `always(A.RIGHT)` for one episode (seed 0) and store the total of the `c_u` terms in
`total_cu`. Every `RIGHT` on the ramp costs 0.5.
""")

code(r"""
# your answer (a working answer is filled in; solutions in lessons/solutions/01_merge_as_cmdp.py)
gap_20 = 12 + 20 / 0.8
res_right = run_episode(env, always(A.RIGHT), seed=0)
total_cu = sum(i["cost_terms"]["c_u"] for i in res_right["infos"])
""")

code(r"""
# check
assert abs(gap_20 - 37.0) < 1e-9, "d = d_s + v / rho"
assert abs(total_cu - 0.5 * res_right["steps"]) < 1e-9, "each RIGHT costs c_u = 0.5"
print("Exercise 1: correct")
""")

for cell in cells_01_cmdp.cells():
    cells.append(cell)

md(r"""
## 5. Hand-written policies on the merge

Before any learning: two hand-written drivers, evaluated at the three densities.

* **always IDLE** never merges: it drives to the end of the acceleration lane and hits the obstacle.
* **gap merging** (`mergelab.agents.policies.GapMergePolicy`) accelerates on the ramp, lines up with the
  nearest main-lane gap that has room, merges when the gaps ahead and behind are large enough now
  and 2 s later, then holds its speed.

Under `MERGELAB_FAST` a few episodes per density are run (the numbers are then rough); set
`MERGELAB_FAST=` (empty) for 100.
""")

code(r"""
n_episodes = 8 if FAST else 100
table = {}
for name, policy in [("always IDLE", always(A.IDLE)), ("gap merging", GapMergePolicy())]:
    for density in ["low", "medium", "high"]:
        e = gym.make("mergelab/OnRampMerge-v0", config={"density": density})
        runs = [run_episode(e, policy, seed=10_000 + k) for k in range(n_episodes)]
        table[name, density] = {
            "success": np.mean([r["success"] for r in runs]),
            "collision": np.mean([r["crashed"] for r in runs]),
            "cost": np.mean([r["cost"] for r in runs]),
            "time": np.mean([r["time"] for r in runs if r["success"]]) if any(r["success"] for r in runs) else float("nan"),
        }
print(f"{'policy':12s} {'density':8s} {'success':>8s} {'collision':>9s} {'cost':>6s} {'time [s]':>8s}")
for (name, density), m in table.items():
    print(f"{name:12s} {density:8s} {m['success']:8.2f} {m['collision']:9.2f} {m['cost']:6.2f} {m['time']:8.2f}")
assert table["always IDLE", "low"]["collision"] == 1.0  # it never merges
""")

md(r"""
### Exercise 3: your own driver

Write a policy `my_policy(env) -> action` (it receives the unwrapped environment; use
`env.in_merge_zone()`, `env.is_merged()`, `env.vehicle.speed`, `env.traffic_arrays()`) that merges
**immediately** on entering the merge zone, whatever the traffic. Evaluate it on 8 episodes at low
density and compare its collision rate with the gap-merging driver's.
""")

code(r"""
def my_policy(env):
    if env.in_merge_zone():
        return A.LEFT
    return A.IDLE

e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = np.mean([r["crashed"] for r in runs])
print("merge-at-once collision rate:", my_collision)
""")

code(r"""
# check: the policy merges (it reaches the main lane in every episode) and its collision rate is a rate
assert all(r["merged"] or r["crashed"] for r in runs)
assert any(A.LEFT in r["actions"] for r in runs), "the policy should choose LEFT in the merge zone"
assert 0.0 <= my_collision <= 1.0
print("Exercise 3: your driver runs; compare", my_collision, "with", table["gap merging", "low"]["collision"])
""")

md(r"""
## Summary

* The merge is a CMDP: a reward for merging, reaching the goal and keeping with the traffic; a
  separate cost for collisions, risky behaviour judged on predicted states, and unexpected decisions.
* `mergelab/OnRampMerge-v0` implements it on highway-env, with the ego row in the observation, the
  $d_s + v/\rho$ spacing and named actions.
* A constrained problem is not a weighted sum: the LP optimum of a CMDP can be stochastic, a fixed
  penalty weight either violates the limit or over-constrains, and the Lagrangian's primal-dual
  iteration finds the optimum when its dual step is right, oscillates when it is too large, and ends
  in a neighbourhood of $\lambda^*$ when the cost estimates are imperfect.

**Next:** lesson 02 computes the cost limit $\eta$ from a person's risk preference and the traffic
density by fuzzy inference.
""")


def solutions() -> str:
    return '''"""Solutions of lesson 01 (the merge task as a CMDP). Run: python lessons/solutions/01_merge_as_cmdp.py"""

import gymnasium as gym
import numpy as np

import mergelab  # noqa: F401
from mergelab.core import actions as A
from mergelab.agents.policies import run_episode

# Exercise 1
gap_20 = 12 + 20 / 0.8  # d = d_s + v / rho = 37 m
env = gym.make("mergelab/OnRampMerge-v0")
res_right = run_episode(env, lambda e: A.RIGHT, seed=0)
total_cu = sum(i["cost_terms"]["c_u"] for i in res_right["infos"])  # 0.5 per RIGHT
assert abs(gap_20 - 37.0) < 1e-9 and abs(total_cu - 0.5 * res_right["steps"]) < 1e-9

''' + cells_01_cmdp.SOLUTION + '''

# Exercise 3: merge at once on entering the merge zone
def my_policy(env):
    return A.LEFT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
print("merge-at-once collision rate:", np.mean([r["crashed"] for r in runs]))
'''


if __name__ == "__main__":
    write(OUT, (SOLUTIONS, solutions()))
