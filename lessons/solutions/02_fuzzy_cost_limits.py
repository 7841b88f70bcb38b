"""Lesson 02 (fuzzy cost limits): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``fuzzy``,
``np``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or
``# %% <id> shortcut: <how>`` (a function that only calls the library function it should replace).
The tests put every block into its exercise cell and run the check after it: ✓ for the solution,
✗ for the placeholder and for every other block, each wrong answer with its own hint.
"""


# %% 02-1 solution
def my_trap(x, a, b, c, d):
    x = np.asarray(x, dtype=float)
    if b > a:
        rise = (x - a) / (b - a)
    else:  # a vertical left edge: a step up at a
        rise = np.where(x >= a, 1.0, 0.0)
    if d > c:
        fall = (d - x) / (d - c)
    else:  # a vertical right edge: a step down after d
        fall = np.where(x <= d, 1.0, 0.0)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


# %% 02-1 wrong: the formula as printed, dividing by zero on a vertical edge | hint: divides by zero
def my_trap(x, a, b, c, d):
    x = np.asarray(x, dtype=float)
    rise = (x - a) / (b - a)
    fall = (d - x) / (d - c)
    return np.maximum(0.0, np.minimum(np.minimum(rise, fall), 1.0))


# %% 02-1 wrong: not clipped at 1 | hint: clip the membership at 1
def my_trap(x, a, b, c, d):
    x = np.asarray(x, dtype=float)
    rise = np.where(x >= a, 1.0, 0.0) if b == a else (x - a) / (b - a)
    fall = np.where(x <= d, 1.0, 0.0) if d == c else (d - x) / (d - c)
    return np.maximum(np.minimum(rise, fall), 0.0)


# %% 02-1 wrong: a strict inequality at a vertical edge | hint: the corner belongs to the set
def my_trap(x, a, b, c, d):
    x = np.asarray(x, dtype=float)
    rise = np.where(x > a, 1.0, 0.0) if b == a else (x - a) / (b - a)
    fall = np.where(x < d, 1.0, 0.0) if d == c else (d - x) / (d - c)
    return np.clip(np.minimum(rise, fall), 0.0, 1.0)


# %% 02-1 shortcut: mergelab's trap
def my_trap(x, a, b, c, d):
    return fuzzy.trap(x, a, b, c, d)


# %% 02-2 solution
def my_strengths(system, density, risk):
    mu_risk = {s.name: float(s(risk)) for s in system.risk.sets}        # fuzzification
    mu_density = {s.name: float(s(density)) for s in system.density.sets}
    out = {name: 0.0 for name in system.eta.names}                      # a set no rule names: 0
    for (r, d), eta_set in system.rules.items():
        w = min(mu_risk[r], mu_density[d])                              # AND = min
        out[eta_set] = max(out[eta_set], w)                             # OR over its rules = max
    return out


# %% 02-2 wrong: AND as the product | hint: not the product
def my_strengths(system, density, risk):
    mu_risk = {s.name: float(s(risk)) for s in system.risk.sets}
    mu_density = {s.name: float(s(density)) for s in system.density.sets}
    out = {name: 0.0 for name in system.eta.names}
    for (r, d), eta_set in system.rules.items():
        out[eta_set] = max(out[eta_set], mu_risk[r] * mu_density[d])
    return out


# %% 02-2 wrong: a later rule overwrites an earlier one with the same consequent | hint: overwrote an earlier one
def my_strengths(system, density, risk):
    mu_risk = {s.name: float(s(risk)) for s in system.risk.sets}
    mu_density = {s.name: float(s(density)) for s in system.density.sets}
    out = {name: 0.0 for name in system.eta.names}
    for (r, d), eta_set in system.rules.items():
        out[eta_set] = min(mu_risk[r], mu_density[d])
    return out


# %% 02-2 wrong: the paper's Table I instead of the system's rules | hint: use the rules of the system you are given
def my_strengths(system, density, risk):
    mu_risk = {s.name: float(s(risk)) for s in system.risk.sets}
    mu_density = {s.name: float(s(density)) for s in system.density.sets}
    out = {name: 0.0 for name in system.eta.names}
    for (r, d), eta_set in fuzzy.TABLE_I.items():
        out[eta_set] = max(out[eta_set], min(mu_risk[r], mu_density[d]))
    return out


# %% 02-2 shortcut: the system's own firing_strengths
def my_strengths(system, density, risk):
    return {k: float(v) for k, v in system.firing_strengths(density, risk).items()}


# %% 02-3 solution
def my_cost_limit(system, density, risk):
    strengths = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 1001)
    clipped = [np.minimum(s(u), strengths[s.name]) for s in system.eta.sets]  # implication = min (clip)
    union = np.maximum.reduce(clipped)                                          # aggregation = max
    return float(np.trapezoid(u * union, u) / np.trapezoid(union, u))           # centroid


# %% 02-3 wrong: each set scaled by its strength instead of clipped | hint: it does not scale it (product)
def my_cost_limit(system, density, risk):
    strengths = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 1001)
    scaled = [s(u) * strengths[s.name] for s in system.eta.sets]
    union = np.maximum.reduce(scaled)
    return float(np.trapezoid(u * union, u) / np.trapezoid(union, u))


# %% 02-3 wrong: the mean of the maxima instead of the centroid | hint: that is the mean of the maxima
def my_cost_limit(system, density, risk):
    strengths = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 1001)
    union = np.maximum.reduce([np.minimum(s(u), strengths[s.name]) for s in system.eta.sets])
    top = np.isclose(union, union.max())
    return float(u[top].mean())


# %% 02-3 wrong: the clipped sets summed instead of their union | hint: not their sum
def my_cost_limit(system, density, risk):
    strengths = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 1001)
    total = np.sum([np.minimum(s(u), strengths[s.name]) for s in system.eta.sets], axis=0)
    return float(np.trapezoid(u * total, u) / np.trapezoid(total, u))


# %% 02-3 shortcut: the system's own cost_limit
def my_cost_limit(system, density, risk):
    return float(system.cost_limit(density, risk))


# %% 02-4 solution
print("before:", fuzzy.firing_strengths(0.95, 50), fuzzy.cost_limit(0.95, 50))
# At 0.95 both "high" (0.75) and "medium" (0.25) fire; neutral + medium -> medium pulls eta up.
# End the medium-density set at 0.9, so 0.95 is only "high" and only "small" fires.
tighter = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.7, 0.8, 0.9))
print("after: ", tighter.cost_limit(0.95, 50))

# %% 02-4 wrong: a rule changed instead of a set | hint: change a set, not the rules
tighter = fuzzy.DEFAULT.with_rule("neutral", "medium", "small")

# %% 02-4 wrong: the medium density narrowed on both sides, which also moves the worked example | hint: the worked example moved
tighter = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.6, 0.7, 0.8, 0.9))

# %% 02-4 wrong: the "small" output set widened: it pulls eta up, not down | hint: still above 0.03
tighter = fuzzy.DEFAULT.with_set("eta", "small", "tri", (0.0, 0.0, 0.08))

# %% 02-4 wrong: two sets changed at once | hint: change exactly one set
tighter = (fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.7, 0.8, 0.9))
           .with_set("density", "high", "trap", (0.75, 1.0, 1.0, 1.0)))


# %% 02-5 solution
def rising_band(system, risk):
    rho = np.linspace(system.density.low, system.density.high, 501)
    eta = system.cost_limit(rho, float(risk))
    rising = rho[1:][np.diff(eta) > 1e-12]  # where eta went up since the previous grid point
    return float(rising.min()), float(rising.max())


# %% 02-5 wrong: where eta falls, not rises | hint: those are the densities where eta falls
def rising_band(system, risk):
    rho = np.linspace(system.density.low, system.density.high, 501)
    eta = system.cost_limit(rho, float(risk))
    falling = rho[1:][np.diff(eta) < -1e-12]
    return float(falling.min()), float(falling.max())


# %% 02-5 wrong: the paper's system instead of the one given | hint: evaluate the system you are given
def rising_band(system, risk):
    rho = np.linspace(0.5, 1.0, 501)
    eta = fuzzy.cost_limit(rho, float(risk))
    rising = rho[1:][np.diff(eta) > 1e-12]
    return float(rising.min()), float(rising.max())


# %% 02-5 wrong: a grid of 11 densities | hint: a grid this coarse
def rising_band(system, risk):
    rho = np.linspace(system.density.low, system.density.high, 11)
    eta = system.cost_limit(rho, float(risk))
    rising = rho[1:][np.diff(eta) > 1e-12]
    return float(rising.min()), float(rising.max())
