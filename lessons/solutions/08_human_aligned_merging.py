"""Lesson 08 (the risk dial): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``fuzzy``,
``np``, ``stats``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or ``# %% <id> shortcut: <how>``
(a function that only calls the library function it should replace). The tests put every block into
its exercise cell and run the check after it: ✓ for the solution, ✗ for the placeholder and for every
other block, each wrong answer with its own hint.
"""


# %% 08-1 solution
def my_user_limit(system, density, risk):
    w = system.firing_strengths(density, risk)               # one strength per output set
    u = np.linspace(system.eta.low, system.eta.high, 2001)   # the output's own universe
    clipped = [np.minimum(s(u), w[s.name]) for s in system.eta.sets]   # min implication
    mu = np.max(clipped, axis=0)                              # max aggregation
    return float(np.sum(u * mu) / np.sum(mu))                 # centroid (a plain sum is fine on a uniform grid)


# %% 08-1 wrong: product implication | hint: it does not scale it (product)
def my_user_limit(system, density, risk):
    w = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 2001)
    scaled = [s(u) * w[s.name] for s in system.eta.sets]
    mu = np.max(scaled, axis=0)
    return float(np.sum(u * mu) / np.sum(mu))


# %% 08-1 wrong: the mean of the maxima | hint: that is the mean of the maxima
def my_user_limit(system, density, risk):
    w = system.firing_strengths(density, risk)
    u = np.linspace(system.eta.low, system.eta.high, 2001)
    clipped = [np.minimum(s(u), w[s.name]) for s in system.eta.sets]
    mu = np.max(clipped, axis=0)
    return float(u[np.isclose(mu, mu.max())].mean())


# %% 08-1 wrong: the paper's universe [0, 0.1] whatever the system | hint: integrate over the output's own universe
def my_user_limit(system, density, risk):
    w = system.firing_strengths(density, risk)
    u = np.linspace(0.0, 0.1, 2001)
    clipped = [np.minimum(s(u), w[s.name]) for s in system.eta.sets]
    mu = np.max(clipped, axis=0)
    return float(np.sum(u * mu) / np.sum(mu))


# %% 08-1 shortcut: the system's own cost_limit
def my_user_limit(system, density, risk):
    return float(system.cost_limit(density, risk))


# %% 08-2 solution
def my_dial_difference(low, high, metric, alternative):
    def seed_mean(rows):
        if metric == "time_to_merge":
            rows = [r for r in rows if r["success"]]        # only a successful episode has a time to merge
        return np.mean([r[metric] for r in rows])
    seeds = sorted(set(low) & set(high))                     # pair by training seed
    d = np.array([seed_mean(high[s]) - seed_mean(low[s]) for s in seeds])
    n = len(d)
    se = np.std(d, ddof=1) / np.sqrt(n)
    half = stats.t.ppf(0.975, n - 1) * se
    t = d.mean() / se
    p = stats.t.cdf(t, n - 1) if alternative == "less" else stats.t.sf(t, n - 1)
    return d.mean(), d.mean() - half, d.mean() + half, p


# %% 08-2 wrong: unpaired, Welch's test on the seed means | hint: pair them
def my_dial_difference(low, high, metric, alternative):
    def seed_mean(rows):
        if metric == "time_to_merge":
            rows = [r for r in rows if r["success"]]
        return np.mean([r[metric] for r in rows])
    a = np.array([seed_mean(high[s]) for s in sorted(high)])
    b = np.array([seed_mean(low[s]) for s in sorted(low)])
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    se = np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    diff = a.mean() - b.mean()
    half = stats.t.ppf(0.975, df) * se
    p = stats.t.cdf(diff / se, df) if alternative == "less" else stats.t.sf(diff / se, df)
    return diff, diff - half, diff + half, p


# %% 08-2 wrong: the episodes of all seeds pooled | hint: the unit of replication is the training seed
def my_dial_difference(low, high, metric, alternative):
    def pooled(level):
        rows = [r for s in level for r in level[s]]
        if metric == "time_to_merge":
            rows = [r for r in rows if r["success"]]
        return np.array([r[metric] for r in rows], dtype=float)
    a, b = pooled(high), pooled(low)
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    se = np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    diff = a.mean() - b.mean()
    half = stats.t.ppf(0.975, df) * se
    p = stats.t.cdf(diff / se, df) if alternative == "less" else stats.t.sf(diff / se, df)
    return diff, diff - half, diff + half, p


# %% 08-2 wrong: time to merge averaged over every episode, failures included | hint: over the successful episodes only
def my_dial_difference(low, high, metric, alternative):
    def seed_mean(rows):
        return np.mean([r[metric] for r in rows])
    seeds = sorted(set(low) & set(high))
    d = np.array([seed_mean(high[s]) - seed_mean(low[s]) for s in seeds])
    n = len(d)
    se = np.std(d, ddof=1) / np.sqrt(n)
    half = stats.t.ppf(0.975, n - 1) * se
    t = d.mean() / se
    p = stats.t.cdf(t, n - 1) if alternative == "less" else stats.t.sf(t, n - 1)
    return d.mean(), d.mean() - half, d.mean() + half, p


# %% 08-2 wrong: the two-sided p | hint: not the two-sided one
def my_dial_difference(low, high, metric, alternative):
    def seed_mean(rows):
        if metric == "time_to_merge":
            rows = [r for r in rows if r["success"]]
        return np.mean([r[metric] for r in rows])
    seeds = sorted(set(low) & set(high))
    d = np.array([seed_mean(high[s]) - seed_mean(low[s]) for s in seeds])
    n = len(d)
    se = np.std(d, ddof=1) / np.sqrt(n)
    half = stats.t.ppf(0.975, n - 1) * se
    t = d.mean() / se
    p = 2 * stats.t.sf(abs(t), n - 1)
    return d.mean(), d.mean() - half, d.mean() + half, p


# %% 08-2 wrong: the difference low − high | hint: yours has the other sign
def my_dial_difference(low, high, metric, alternative):
    def seed_mean(rows):
        if metric == "time_to_merge":
            rows = [r for r in rows if r["success"]]
        return np.mean([r[metric] for r in rows])
    seeds = sorted(set(low) & set(high))
    d = np.array([seed_mean(low[s]) - seed_mean(high[s]) for s in seeds])
    n = len(d)
    se = np.std(d, ddof=1) / np.sqrt(n)
    half = stats.t.ppf(0.975, n - 1) * se
    t = d.mean() / se
    p = stats.t.cdf(t, n - 1) if alternative == "less" else stats.t.sf(t, n - 1)
    return d.mean(), d.mean() - half, d.mean() + half, p


# %% 08-2 shortcut: mergestudy's paired test
def my_dial_difference(low, high, metric, alternative):
    seeds = sorted(set(low) & set(high))
    pick = (lambda rows: [r for r in rows if r["success"]]) if metric == "time_to_merge" else (lambda rows: rows)
    a = [np.mean([r[metric] for r in pick(high[s])]) for s in seeds]
    b = [np.mean([r[metric] for r in pick(low[s])]) for s in seeds]
    t = paired_test(a, b, alternative=alternative)
    return t.mean, t.lo, t.hi, t.p
