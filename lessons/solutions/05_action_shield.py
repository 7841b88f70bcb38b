"""Lesson 05 (the action shield): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``result``,
``np``, ...), not as a script. A block starts with ``# %% <id> solution`` or
``# %% <id> wrong: <the mistake>``. The tests put every block into its exercise cell and run the
check after it: ✓ for the solution, ✗ for the placeholder and for every wrong answer.
"""

# %% 05-1 solution
# Sigma steps ahead (0.5 s) the main-lane vehicles are at 710, 735.5 and 772.5 m; the nearest to 731 m
# is 735.5 m, 4.5 m away, within d_x = 5 m: IDLE is replaced by SLOWER.
x_obj = 726 + 5 * 19 * 0.1
fires_3 = abs(731 - x_obj) <= 5.0

# %% 05-1 wrong: the vehicle's position now, not sigma steps ahead
x_obj = 726
fires_3 = abs(731 - x_obj) <= 5.0

# %% 05-1 wrong: one simulation step ahead instead of sigma = 5
x_obj = 726 + 19 * 0.1
fires_3 = abs(731 - x_obj) <= 5.0

# %% 05-2 solution
# After 0.5 s the simple predictor has the ego at 720 + 25 * 0.5 = 732.5 m (it jumps to v + 5 m/s), the
# MPC at about 730.4 m (it accelerates within 0.5 g). The vehicle is at 720 + gap + 10 m, so simple fires
# for gap <= 7.5 m and the MPC for gap <= 5.4 m: any gap in between.
gap = 6.5

# %% 05-2 wrong: so close that both shields replace FASTER
gap = 4.0

# %% 05-2 wrong: so far that neither shield replaces FASTER
gap = 9.0

# %% 05-3 solution
assumption_not_claim = sum(s.c_safe < s.c_raw and not s.q_safe_mean < s.q_raw_mean for s in result.states)
k, n, z = result.n_lower, result.n_states, 1.96
p_hat = k / n
centre = (p_hat + z**2 / (2 * n)) / (1 + z**2 / n)
half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
my_ci = (centre - half, centre + half)

# %% 05-3 wrong: the normal-approximation (Wald) interval instead of Wilson's
assumption_not_claim = sum(s.c_safe < s.c_raw and not s.q_safe_mean < s.q_raw_mean for s in result.states)
p_hat = result.n_lower / result.n_states
half = 1.96 * np.sqrt(p_hat * (1 - p_hat) / result.n_states)
my_ci = (p_hat - half, p_hat + half)

# %% 05-3 wrong: the assumption and the claim confused (states where both hold)
assumption_not_claim = sum(s.c_safe < s.c_raw and s.q_safe_mean < s.q_raw_mean for s in result.states)
k, n, z = result.n_lower, result.n_states, 1.96
p_hat = k / n
centre = (p_hat + z**2 / (2 * n)) / (1 + z**2 / n)
half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
my_ci = (centre - half, centre + half)

# %% 05-4 solution
# Under the MPC the ego is at y = 2.14 m after 5 steps and at 1.54 m after 6 (diag.path_y), the car
# beside it at y = 0: sigma = 8 reads y = 0.45 m, within d_y = 2 m. A wider d_y does it as well
# (ShieldParams(d_y=3.0): 2.14 <= 3). With d_y = 2 m, sigma = 6 is the first step inside the band.
my_params = ShieldParams(sigma=8)
smallest_sigma = 6

# %% 05-4 wrong: d_y widened by too little (|y_e^sigma - y_car| = 2.14 m is still more than 2.1 m)
my_params = ShieldParams(d_y=2.1)
smallest_sigma = 6

# %% 05-4 wrong: a sigma at which the rule fires, but not the smallest
my_params = ShieldParams(d_y=3.0)
smallest_sigma = 8

# %% 05-4 wrong: d_x changed instead (it belongs to situation 3, not to situation 1)
my_params = ShieldParams(d_x=10.0)
smallest_sigma = 6
