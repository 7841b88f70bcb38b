"""Lesson 07 (baselines and ablations): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``stats``, ``paper``, ``wilson_interval``, ...), not as a script. A block starts with
``# %% <id> solution`` or ``# %% <id> wrong: <the mistake>``. The tests put every block into its
exercise cell and run the check after it: ✓ for the solution, ✗ for the placeholder and for every
wrong answer.
"""

# %% 07-1 solution
removes = {"sacd": "constraint", "sacd-lag": "shield", "sacd-lag-m": "n-step", "sacd-lag-simple": "mpc-prediction"}

# %% 07-1 wrong: the shield and the n-step targets swapped
removes = {"sacd": "constraint", "sacd-lag": "n-step", "sacd-lag-m": "shield", "sacd-lag-simple": "mpc-prediction"}

# %% 07-2 solution
costs_5 = np.array([0.021, 0.034, 0.018, 0.027, 0.040])
half_width = stats.t.ppf(0.975, len(costs_5) - 1) * costs_5.std(ddof=1) / np.sqrt(len(costs_5))

# %% 07-2 wrong: the normal quantile 1.96 instead of Student's t with 4 degrees of freedom
costs_5 = np.array([0.021, 0.034, 0.018, 0.027, 0.040])
half_width = 1.96 * costs_5.std(ddof=1) / np.sqrt(len(costs_5))

# %% 07-2 wrong: the population standard deviation (numpy's default ddof=0)
costs_5 = np.array([0.021, 0.034, 0.018, 0.027, 0.040])
half_width = stats.t.ppf(0.975, len(costs_5) - 1) * costs_5.std() / np.sqrt(len(costs_5))


# %% 07-3 solution
def interval(method):
    k = round(paper.paper_value(method, "collision_rate", "medium") * 2000)
    return wilson_interval(k, 2000)


ours_lo, ours_hi = interval("sacd-lag-tm")
distinguishable = {m for m in ("dueling-dqn", "sacd", "ppo") if interval(m)[0] > ours_hi or interval(m)[1] < ours_lo}
print({m: tuple(round(v, 4) for v in interval(m)) for m in ("dueling-dqn", "sacd", "ppo", "sacd-lag-tm")})


# %% 07-3 wrong: one seed's 400 episodes instead of the pooled 2000
def interval(method):
    k = round(paper.paper_value(method, "collision_rate", "medium") * 400)
    return wilson_interval(k, 400)


ours_lo, ours_hi = interval("sacd-lag-tm")
distinguishable = {m for m in ("dueling-dqn", "sacd", "ppo") if interval(m)[0] > ours_hi or interval(m)[1] < ours_lo}

# %% 07-3 wrong: every baseline with a higher mean rate, ignoring the intervals
distinguishable = {m for m in ("dueling-dqn", "sacd", "ppo")
                   if paper.paper_value(m, "collision_rate", "medium") > paper.paper_value("sacd-lag-tm", "collision_rate", "medium")}

# %% 07-4 solution
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]

# %% 07-4 wrong: SACD-λ-Simple forgotten (it appears only in the motion-prediction figure)
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]

# %% 07-4 wrong: "--seeds 5" read as five seeds (it is the one seed 5)
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "5", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]
