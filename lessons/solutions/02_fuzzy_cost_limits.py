"""Lesson 02 (fuzzy cost limits): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``fuzzy``,
``np``, ...), not as a script. A block starts with ``# %% <id> solution`` or
``# %% <id> wrong: <the mistake>``. The tests put every block into its exercise cell and run the
check after it: ✓ for the solution, ✗ for the placeholder and for every wrong answer.
"""

# %% 02-1 solution
# risk 60 -> conservative 0, neutral (75-60)/25 = 0.6, aggressive (60-50)/20 = 0.5;
# density 0.75 -> low 0, medium 1, high 0.
# large:  max(min(neutral, low), min(aggressive, medium), min(aggressive, low)) = max(0, 0.5, 0) = 0.5
# medium: max(min(conservative, low), min(neutral, medium), min(aggressive, high)) = max(0, 0.6, 0) = 0.6
strength_large = 0.5
strength_medium = 0.6

# %% 02-1 wrong: AND taken as max instead of min (large = max(aggressive, medium) = 1)
strength_large = 1.0
strength_medium = 1.0

# %% 02-1 wrong: the neutral and aggressive degrees swapped
strength_large = 0.6
strength_medium = 0.5

# %% 02-2 solution
print("before:", fuzzy.firing_strengths(0.95, 50), fuzzy.cost_limit(0.95, 50))
# At 0.95 both "high" (0.75) and "medium" (0.25) fire; neutral + medium -> medium pulls eta up.
# End the medium-density set at 0.9, so 0.95 is only "high" and only "small" fires.
tighter = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.7, 0.8, 0.9))
print("after: ", tighter.cost_limit(0.95, 50))

# %% 02-2 wrong: a rule changed instead of a set
tighter = fuzzy.DEFAULT.with_rule("neutral", "medium", "small")

# %% 02-2 wrong: the "small" output set widened, which also moves the worked example
tighter = fuzzy.DEFAULT.with_set("eta", "small", "tri", (0.0, 0.0, 0.08))

# %% 02-3 solution
grid_rho = np.linspace(0.5, 1.0, 501)
eta_line = fuzzy.cost_limit(grid_rho, 90.0)
rising = grid_rho[1:][np.diff(eta_line) > 1e-12]
wiggle = (float(rising.min()), float(rising.max()))

# %% 02-3 wrong: the densities where eta falls, not rises
grid_rho = np.linspace(0.5, 1.0, 501)
eta_line = fuzzy.cost_limit(grid_rho, 90.0)
falling = grid_rho[1:][np.diff(eta_line) < -1e-12]
wiggle = (float(falling.min()), float(falling.max()))

# %% 02-3 wrong: a grid too coarse to see where the rise starts (11 points)
grid_rho = np.linspace(0.5, 1.0, 11)
eta_line = fuzzy.cost_limit(grid_rho, 90.0)
rising = grid_rho[1:][np.diff(eta_line) > 1e-12]
wiggle = (float(rising.min()), float(rising.max()))
