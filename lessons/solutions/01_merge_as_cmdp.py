"""Solutions of lesson 01 (the merge task as a CMDP). Run: python lessons/solutions/01_merge_as_cmdp.py"""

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

# Exercise (CMDP): the smallest fixed penalty weight that satisfies the constraint; is it optimal?
import numpy as np

from mergelab import cmdp

toy = cmdp.merge_toy_cmdp()
lp = cmdp.solve_lp(toy)
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = next(float(w) for w in weights if cmdp.fixed_penalty(toy, w).j_c <= toy.eta)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r
# w_min is the first grid point above lambda*: the dual optimum is exactly where a fixed penalty starts
# to satisfy the limit. But the deterministic policy it gives over-satisfies the limit (J_C < eta) and
# loses reward: the optimum randomises in zone_no_gap, which no fixed weight produces.
is_optimal = False

assert lp.lam <= w_min <= lp.lam + 0.01 and reward_lost > 0.1 and is_optimal is False
print(f"w_min = {w_min}, lambda* = {lp.lam:.4f}, reward lost = {reward_lost:.4f}")


# Exercise 3: merge at once on entering the merge zone
def my_policy(env):
    return A.LEFT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
print("merge-at-once collision rate:", np.mean([r["crashed"] for r in runs]))
