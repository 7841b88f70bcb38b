"""Lesson 01 (the merge task as a CMDP): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``env``,
``toy``, ``cmdp``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or, for an exercise that asks
for a function the library has, ``# %% <id> shortcut: <how>`` (a function that only calls the
library). The tests put every block into its exercise cell and run the check after it: ✓ for the
solution, ✗ for the placeholder and for every other block, each wrong answer with its own hint.
"""


# %% 01-1 solution
def my_gap(v_rear, rho, d_s=12.0):
    return d_s + v_rear / rho  # a time headway of 1/rho seconds on top of the safety distance


# %% 01-1 wrong: the spacing as the paper prints it, d_s + rho v | hint: as the paper prints it
def my_gap(v_rear, rho, d_s=12.0):
    return d_s + rho * v_rear


# %% 01-1 wrong: the safety distance forgotten | hint: the gap also holds the safety distance
def my_gap(v_rear, rho, d_s=12.0):
    return v_rear / rho


# %% 01-1 wrong: d_s written in as 12 m | hint: use the d_s you are given
def my_gap(v_rear, rho, d_s=12.0):
    return 12.0 + v_rear / rho


# %% 01-2 solution
def my_step_cost(s):
    c_a = 1.0 if s["crashed"] else 0.0
    # c_r (a): not merged, and the predicted position within d_x = 5 m of the merge-zone end or past it
    fail = (not s["merged"]) and s["x_sigma"] >= s["merge_end"] - 5.0
    # c_r (b): the predicted position lies in the stretch a vehicle sweeps, and in its lane
    lo, hi = np.minimum(s["x0"], s["xN"]), np.maximum(s["x0"], s["xN"])
    hit = bool(np.any((lo <= s["x_sigma"]) & (s["x_sigma"] <= hi) & (np.abs(s["y_sigma"] - s["y0"]) <= 2.0)))
    # c_r (c): in the merge zone, not merged, and a main-lane vehicle alongside at about the same speed
    occupied = bool(np.any((np.abs(s["rel_vx"]) <= 1.5) & (np.abs(s["rel_x"]) <= 5.0)))
    hard = s["in_merge_zone"] and not s["merged"] and occupied
    c_r = 0.2 * fail + 0.2 * hit + 0.1 * hard
    c_u = 0.5 if s["action"] == A.RIGHT else 0.0  # RIGHT is unexpected on the ramp and on the main lane
    return c_a + c_r + c_u


# %% 01-2 wrong: RIGHT charged only once merged | hint: RIGHT on the ramp is unexpected too
def my_step_cost(s):
    c_a = 1.0 if s["crashed"] else 0.0
    fail = (not s["merged"]) and s["x_sigma"] >= s["merge_end"] - 5.0
    lo, hi = np.minimum(s["x0"], s["xN"]), np.maximum(s["x0"], s["xN"])
    hit = bool(np.any((lo <= s["x_sigma"]) & (s["x_sigma"] <= hi) & (np.abs(s["y_sigma"] - s["y0"]) <= 2.0)))
    occupied = bool(np.any((np.abs(s["rel_vx"]) <= 1.5) & (np.abs(s["rel_x"]) <= 5.0)))
    hard = s["in_merge_zone"] and not s["merged"] and occupied
    c_u = 0.5 if s["action"] == A.RIGHT and s["merged"] else 0.0
    return c_a + 0.2 * fail + 0.2 * hit + 0.1 * hard + c_u


# %% 01-2 wrong: "within d_x of the end" read as strictly closer | hint: includes x_sigma = end - d_x exactly
def my_step_cost(s):
    c_a = 1.0 if s["crashed"] else 0.0
    fail = (not s["merged"]) and s["x_sigma"] > s["merge_end"] - 5.0
    lo, hi = np.minimum(s["x0"], s["xN"]), np.maximum(s["x0"], s["xN"])
    hit = bool(np.any((lo <= s["x_sigma"]) & (s["x_sigma"] <= hi) & (np.abs(s["y_sigma"] - s["y0"]) <= 2.0)))
    occupied = bool(np.any((np.abs(s["rel_vx"]) <= 1.5) & (np.abs(s["rel_x"]) <= 5.0)))
    hard = s["in_merge_zone"] and not s["merged"] and occupied
    c_u = 0.5 if s["action"] == A.RIGHT else 0.0
    return c_a + 0.2 * fail + 0.2 * hit + 0.1 * hard + c_u


# %% 01-2 wrong: the occupied target lane charged everywhere | hint: hard to merge counts only in the merge zone
def my_step_cost(s):
    c_a = 1.0 if s["crashed"] else 0.0
    fail = (not s["merged"]) and s["x_sigma"] >= s["merge_end"] - 5.0
    lo, hi = np.minimum(s["x0"], s["xN"]), np.maximum(s["x0"], s["xN"])
    hit = bool(np.any((lo <= s["x_sigma"]) & (s["x_sigma"] <= hi) & (np.abs(s["y_sigma"] - s["y0"]) <= 2.0)))
    hard = bool(np.any((np.abs(s["rel_vx"]) <= 1.5) & (np.abs(s["rel_x"]) <= 5.0)))
    c_u = 0.5 if s["action"] == A.RIGHT else 0.0
    return c_a + 0.2 * fail + 0.2 * hit + 0.1 * hard + c_u


# %% 01-2 shortcut: the library's decision_costs plus c_a
def my_step_cost(s):
    terms = costs.decision_costs(action=s["action"], merged=s["merged"], in_merge_zone=s["in_merge_zone"],
                                 ego_x_sigma=s["x_sigma"], ego_y_sigma=s["y_sigma"], merge_end=s["merge_end"],
                                 others={"x0": s["x0"], "xN": s["xN"], "y0": s["y0"]},
                                 target_rel_x=s["rel_x"], target_rel_vx=s["rel_vx"])
    return sum(terms.values()) + (1.0 if s["crashed"] else 0.0)


# %% 01-3 solution
def smallest_safe_weight(m, weights):
    for w in weights:
        best = cmdp.fixed_penalty(m, float(w))
        if best.j_c <= m.eta:  # the first weight on the grid whose penalised policy keeps the limit
            return float(w), cmdp.solve_lp(m).j_r - best.j_r


# The smallest safe weight sits just above lambda*, but its deterministic policy over-satisfies the limit
# and gives away reward: the optimum randomises in zone_no_gap, which no fixed weight produces.
solves_cmdp = False


# %% 01-3 wrong: lambda* rounded down to the grid | hint: rounding lambda* down
def smallest_safe_weight(m, weights):
    lp_m = cmdp.solve_lp(m)
    w = float(np.floor(lp_m.lam * 100) / 100)
    return w, lp_m.j_r - cmdp.fixed_penalty(m, w).j_r


solves_cmdp = False


# %% 01-3 wrong: the reward lost measured on the Lagrangian | hint: not on the penalised objective
def smallest_safe_weight(m, weights):
    for w in weights:
        best = cmdp.fixed_penalty(m, float(w))
        if best.j_c <= m.eta:
            return float(w), cmdp.solve_lp(m).j_r - best.lagrangian


solves_cmdp = False


# %% 01-3 wrong: "the weight at lambda* is the Lagrangian optimum, so it solves the CMDP" | hint: solves_cmdp: compare
def smallest_safe_weight(m, weights):
    for w in weights:
        best = cmdp.fixed_penalty(m, float(w))
        if best.j_c <= m.eta:
            return float(w), cmdp.solve_lp(m).j_r - best.j_r


solves_cmdp = True


# %% 01-4 solution
def my_primal_dual(m, lr, iters, lam0=1.0):
    lam, lams, total, j_c_avg = lam0, [lam0], 0.0, []
    for k in range(iters):
        best = cmdp.fixed_penalty(m, lam)              # primal: best response to r - lam c
        lam = max(0.0, lam + lr * (best.j_c - m.eta))  # projected dual ascent
        lams.append(lam)
        total += best.j_c
        j_c_avg.append(total / (k + 1))                # J_C of the mixture of pi_0 .. pi_k
    return np.array(lams), np.array(j_c_avg)


# %% 01-4 wrong: no projection onto lambda >= 0 | hint: project the multiplier onto lambda >= 0
def my_primal_dual(m, lr, iters, lam0=1.0):
    lam, lams, total, j_c_avg = lam0, [lam0], 0.0, []
    for k in range(iters):
        best = cmdp.fixed_penalty(m, lam)
        lam = lam + lr * (best.j_c - m.eta)
        lams.append(lam)
        total += best.j_c
        j_c_avg.append(total / (k + 1))
    return np.array(lams), np.array(j_c_avg)


# %% 01-4 wrong: descent instead of ascent on the dual | hint: dual ascent raises lambda
def my_primal_dual(m, lr, iters, lam0=1.0):
    lam, lams, total, j_c_avg = lam0, [lam0], 0.0, []
    for k in range(iters):
        best = cmdp.fixed_penalty(m, lam)
        lam = max(0.0, lam - lr * (best.j_c - m.eta))
        lams.append(lam)
        total += best.j_c
        j_c_avg.append(total / (k + 1))
    return np.array(lams), np.array(j_c_avg)


# %% 01-4 wrong: each iterate's own cost instead of the running average | hint: the cost of the mixture
def my_primal_dual(m, lr, iters, lam0=1.0):
    lam, lams, j_c = lam0, [lam0], []
    for _ in range(iters):
        best = cmdp.fixed_penalty(m, lam)
        lam = max(0.0, lam + lr * (best.j_c - m.eta))
        lams.append(lam)
        j_c.append(best.j_c)
    return np.array(lams), np.array(j_c)


# %% 01-4 shortcut: the library's primal_dual
def my_primal_dual(m, lr, iters, lam0=1.0):
    res = cmdp.primal_dual(m, lr, iters, lam0)
    return res.lam, res.j_c_avg


# %% 01-5 solution
def my_policy(env):
    if env.in_merge_zone() and not env.is_merged():
        return A.LEFT   # merge at the first decision in the merge zone, whatever the traffic
    return A.IDLE       # keep lane and speed everywhere else


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))
print("merge-at-once collision rate:", my_collision)


# %% 01-5 wrong: LEFT everywhere, on the ramp too | hint: no lane to merge into before the merge zone
def my_policy(env):
    return A.LEFT


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))


# %% 01-5 wrong: RIGHT to merge | hint: the main lane is to the LEFT
def my_policy(env):
    return A.RIGHT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.mean([r["crashed"] for r in runs]))


# %% 01-5 wrong: the number of collisions, not the rate | hint: a rate is the number of collisions divided
def my_policy(env):
    return A.LEFT if env.in_merge_zone() else A.IDLE


e = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
runs = [run_episode(e, my_policy, seed=10_000 + k) for k in range(8)]
my_collision = float(np.sum([r["crashed"] for r in runs]))
