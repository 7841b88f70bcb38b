"""Lesson 08 (the risk dial): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``fuzzy``,
``np``, ...), not as a script. A block starts with ``# %% <id> solution`` or
``# %% <id> wrong: <the mistake>``. The tests put every block into its exercise cell and run the
check after it: ✓ for the solution, ✗ for the placeholder and for every wrong answer.
"""

# %% 08-1 solution
u, mu = fuzzy.aggregate(0.85, 30)
eta_30 = float(np.trapezoid(u * mu, u) / np.trapezoid(mu, u))  # centroid defuzzification
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))

# %% 08-1 wrong: the grid point of largest membership (mean-of-maximum) instead of the centroid
u, mu = fuzzy.aggregate(0.85, 30)
eta_30 = float(u[mu == mu.max()].mean())
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))

# %% 08-1 wrong: the plain mean of u * mu, not normalised by the area under mu
u, mu = fuzzy.aggregate(0.85, 30)
eta_30 = float(np.mean(u * mu))
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))

# %% 08-2 solution
# the nearest trained level: |65 - 50| = 15 < |65 - 90| = 25; |85 - 90| = 5
level_for_65 = 50
level_for_85 = 90

# %% 08-2 wrong: "anything above neutral is aggressive"
level_for_65 = 90
level_for_85 = 90

# %% 08-2 wrong: "only the extremes get their own policy"
level_for_65 = 50
level_for_85 = 50
