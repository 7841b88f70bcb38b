"""Lesson 03 (the bicycle model and MPC): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``lane_change``, ``MPCConfig``, ...), not as a script. A block starts with ``# %% <id> solution`` or
``# %% <id> wrong: <the mistake>``. The tests put every block into its exercise cell and run the
check after it: ✓ for the solution, ✗ for the placeholder and for every wrong answer.
"""


# %% 03-1 solution
# beta' = l_r L / (L^2 cos^2 delta + l_r^2 sin^2 delta), L = l_f + l_r
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r**2 * np.sin(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / l_r]])


# %% 03-1 wrong: the paper's printed B (minus sign in row 2, v / l in row 4, its denominator)
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    L = l_f + l_r
    beta = np.arctan(l_r / L * np.tan(delta))
    db = l_r * L / (L**2 * np.cos(delta) ** 2 + l_r * np.tan(delta) ** 2)
    return np.array([[0.0, -v * np.sin(phi + beta) * db],
                     [0.0, -v * np.cos(phi + beta) * db],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) * db / L]])


# %% 03-1 wrong: the chain rule forgotten (d beta / d delta taken as 1)
def my_B(X, U, l_f=2.5, l_r=2.5):
    v, phi, delta = X[2], X[3], U[1]
    beta = np.arctan(l_r / (l_f + l_r) * np.tan(delta))
    return np.array([[0.0, -v * np.sin(phi + beta)],
                     [0.0, v * np.cos(phi + beta)],
                     [1.0, 0.0],
                     [0.0, v * np.cos(beta) / l_r]])


# %% 03-2 solution
# A ten times heavier steering weight delays the correction (1.0 s -> 1.5 s to come within 0.25 m of the
# new centre) and, because the correction comes late, overshoots more (0.15 m -> 0.51 m).
takes_longer = True
overshoots_more = True

# %% 03-2 wrong: "a heavier steering weight steers more gently, so it overshoots less"
takes_longer = True
overshoots_more = False

# %% 03-3 solution
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
print({N: round(o, 3) for N, o in overshoot.items()})
smallest_horizon = min(N for N, o in overshoot.items() if o < 0.25)

# %% 03-3 wrong: the horizon with the least overshoot, not the smallest one that is good enough
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
smallest_horizon = min(overshoot, key=overshoot.get)

# %% 03-3 wrong: the threshold read as "at most 0.3 m"
overshoot = {N: lane_change(MPCConfig(horizon=N))[1] for N in range(2, 11)}
smallest_horizon = min(N for N, o in overshoot.items() if o < 0.3)
