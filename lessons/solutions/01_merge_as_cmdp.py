"""Lesson 01 (the merge task as a CMDP): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``env``,
``toy``, ``lp``, ...), not as a script. A block starts with ``# %% <id> solution`` or
``# %% <id> wrong: <the mistake>``. The tests put every block into its exercise cell and run the
check after it: ✓ for the solution, ✗ for the placeholder and for every wrong answer.
"""

# %% 01-1 solution
gap_20 = 12 + 20 / 0.8  # d = d_s + v / rho = 37 m
res_right = run_episode(env, always(A.RIGHT), seed=0)
total_cu = sum(i["cost_terms"]["c_u"] for i in res_right["infos"])  # 0.5 for every RIGHT

# %% 01-1 wrong: the spacing as the paper prints it, d_s + rho v
gap_20 = 12 + 0.8 * 20
res_right = run_episode(env, always(A.RIGHT), seed=0)
total_cu = sum(i["cost_terms"]["c_u"] for i in res_right["infos"])

# %% 01-1 wrong: the whole episode cost instead of its c_u terms
gap_20 = 12 + 20 / 0.8
res_right = run_episode(env, always(A.RIGHT), seed=0)
total_cu = res_right["cost"]

# %% 01-2 solution
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = next(float(w) for w in weights if cmdp.fixed_penalty(toy, w).j_c <= toy.eta)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r
# w_min is the first grid point above lambda*: the dual optimum is exactly where a fixed penalty starts
# to satisfy the limit. But the deterministic policy it gives over-satisfies the limit (J_C < eta) and
# loses reward: the optimum randomises in zone_no_gap, which no fixed weight produces.
is_optimal = False

# %% 01-2 wrong: the LP multiplier rounded to the grid (it can round down, into violation)
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = float(np.floor(lp.lam * 100) / 100)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r
is_optimal = False

# %% 01-2 wrong: "the weight at lambda* is the Lagrangian optimum, so it solves the CMDP"
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = next(float(w) for w in weights if cmdp.fixed_penalty(toy, w).j_c <= toy.eta)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r
is_optimal = True

# %% 01-2 wrong: the reward lost measured on the Lagrangian, not on J_R
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = next(float(w) for w in weights if cmdp.fixed_penalty(toy, w).j_c <= toy.eta)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).lagrangian
is_optimal = False


# %% 01-3 solution
def my_policy(env):
    return A.LEFT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))
print("merge-at-once collision rate:", my_collision)


# %% 01-3 wrong: RIGHT to merge (the main lane is to the LEFT of the acceleration lane)
def my_policy(env):
    return A.RIGHT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))


# %% 01-3 wrong: merges half-way along the merge zone, not on entering it
def my_policy(env):
    halfway = GEOMETRY.merge_start + 0.5 * (GEOMETRY.merge_end - GEOMETRY.merge_start)
    return A.LEFT if env.in_merge_zone() and env.vehicle.position[0] > halfway else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))
