"""Lesson 04 (measuring policies): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``stats``, ``wilson_interval``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or ``# %% <id> shortcut: <how>``
(a function that only calls the library function it should replace). The tests put every block into
its exercise cell and run the check after it: ✓ for the solution, ✗ for the placeholder and for every
other block, each wrong answer with its own hint.
"""


# %% 04-1 solution
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf((1 + confidence) / 2)     # two-sided: (1 - c)/2 in each tail
    p_hat = k / n
    denominator = 1 + z**2 / n
    centre = (p_hat + z**2 / (2 * n)) / denominator
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / denominator
    return centre - half, centre + half


# %% 04-1 wrong: the Wald interval | hint: that is the Wald interval
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf((1 + confidence) / 2)
    p_hat = k / n
    half = z * np.sqrt(p_hat * (1 - p_hat) / n)
    lo, hi = p_hat - half, p_hat + half
    return max(lo, 0.0), min(hi, 1.0)


# %% 04-1 wrong: z of a one-sided bound | hint: leave (1 − c)/2 in each tail
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf(confidence)
    p_hat = k / n
    denominator = 1 + z**2 / n
    centre = (p_hat + z**2 / (2 * n)) / denominator
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / denominator
    return centre - half, centre + half


# %% 04-1 wrong: z fixed at 1.96 whatever the confidence | hint: use the confidence you are given
def my_wilson(k, n, confidence=0.95):
    z = 1.96
    p_hat = k / n
    denominator = 1 + z**2 / n
    centre = (p_hat + z**2 / (2 * n)) / denominator
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / denominator
    return centre - half, centre + half


# %% 04-1 wrong: the centre left at p_hat | hint: the centre moves too
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf((1 + confidence) / 2)
    p_hat = k / n
    denominator = 1 + z**2 / n
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / denominator
    return max(p_hat - half, 0.0), min(p_hat + half, 1.0)


# %% 04-1 wrong: the z²/4n² term missing under the root | hint: under the square root goes z²/4n²
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf((1 + confidence) / 2)
    p_hat = k / n
    denominator = 1 + z**2 / n
    centre = (p_hat + z**2 / (2 * n)) / denominator
    half = z * np.sqrt(p_hat * (1 - p_hat) / n) / denominator
    return centre - half, centre + half


# %% 04-1 wrong: the half-width not divided by 1 + z²/n | hint: divide the half-width by 1 + z²/n
def my_wilson(k, n, confidence=0.95):
    z = stats.norm.ppf((1 + confidence) / 2)
    p_hat = k / n
    centre = (p_hat + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2))
    return centre - half, centre + half


# %% 04-1 shortcut: mergelab's wilson_interval
def my_wilson(k, n, confidence=0.95):
    return wilson_interval(k, n, confidence)


# %% 04-2 solution
def my_seed_interval(episodes, confidence=0.95):
    means = np.array([np.mean(e) for e in episodes])   # one value per training seed
    n = len(means)
    s = np.std(means, ddof=1)                          # sample standard deviation over seeds
    t = stats.t.ppf((1 + confidence) / 2, n - 1)       # Student t, n - 1 degrees of freedom
    half = t * s / np.sqrt(n)
    return means.mean() - half, means.mean() + half


# %% 04-2 wrong: the normal z instead of Student's t | hint: not the normal z
def my_seed_interval(episodes, confidence=0.95):
    means = np.array([np.mean(e) for e in episodes])
    n = len(means)
    s = np.std(means, ddof=1)
    z = stats.norm.ppf((1 + confidence) / 2)
    half = z * s / np.sqrt(n)
    return means.mean() - half, means.mean() + half


# %% 04-2 wrong: the standard deviation with ddof=0 | hint: divide by n − 1 (np.std(..., ddof=1))
def my_seed_interval(episodes, confidence=0.95):
    means = np.array([np.mean(e) for e in episodes])
    n = len(means)
    s = np.std(means)
    t = stats.t.ppf((1 + confidence) / 2, n - 1)
    half = t * s / np.sqrt(n)
    return means.mean() - half, means.mean() + half


# %% 04-2 wrong: n degrees of freedom | hint: n − 1 degrees of freedom here, not n
def my_seed_interval(episodes, confidence=0.95):
    means = np.array([np.mean(e) for e in episodes])
    n = len(means)
    s = np.std(means, ddof=1)
    t = stats.t.ppf((1 + confidence) / 2, n)
    half = t * s / np.sqrt(n)
    return means.mean() - half, means.mean() + half


# %% 04-2 wrong: all episodes pooled, as if each were a replication | hint: the unit of replication is the training seed
def my_seed_interval(episodes, confidence=0.95):
    values = np.concatenate([np.asarray(e, dtype=float) for e in episodes])
    n = len(values)
    s = np.std(values, ddof=1)
    t = stats.t.ppf((1 + confidence) / 2, n - 1)
    half = t * s / np.sqrt(n)
    return values.mean() - half, values.mean() + half


# %% 04-2 shortcut: mergelab's seed_interval
def my_seed_interval(episodes, confidence=0.95):
    return seed_interval([np.mean(e) for e in episodes], confidence)


# %% 04-3 solution
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    n = len(episodes)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = rng.integers(0, n, size=n)                     # n seeds, with replacement
        seed_means = [rng.choice(episodes[i], size=len(episodes[i])).mean() for i in drawn]  # then episodes
        means[b] = np.mean(seed_means)                         # each drawn seed counts once
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: the episodes of all seeds resampled pooled | hint: resampled the episodes of all seeds pooled
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    pooled = np.concatenate([np.asarray(e, dtype=float) for e in episodes])
    means = np.empty(resamples)
    for b in range(resamples):
        means[b] = rng.choice(pooled, size=len(pooled)).mean()
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: every seed kept once, only its episodes resampled | hint: draw the seeds too
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    means = np.empty(resamples)
    for b in range(resamples):
        seed_means = [rng.choice(e, size=len(e)).mean() for e in episodes]
        means[b] = np.mean(seed_means)
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: seeds resampled, their episodes not | hint: resample the episodes within each drawn seed
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    seed_means = np.array([np.mean(e) for e in episodes])
    n = len(seed_means)
    means = np.empty(resamples)
    for b in range(resamples):
        means[b] = seed_means[rng.integers(0, n, size=n)].mean()
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: all drawn episodes averaged together | hint: each seed counts once
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    n = len(episodes)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = rng.integers(0, n, size=n)
        means[b] = np.concatenate([rng.choice(episodes[i], size=len(episodes[i])) for i in drawn]).mean()
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: np.percentile given fractions | hint: np.percentile takes percents
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    n = len(episodes)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = rng.integers(0, n, size=n)
        means[b] = np.mean([rng.choice(episodes[i], size=len(episodes[i])).mean() for i in drawn])
    return tuple(np.percentile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-3 wrong: the percentiles of a 95 % interval whatever the confidence | hint: use the confidence you are given
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    n = len(episodes)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = rng.integers(0, n, size=n)
        means[b] = np.mean([rng.choice(episodes[i], size=len(episodes[i])).mean() for i in drawn])
    return tuple(np.percentile(means, [2.5, 97.5]))


# %% 04-3 wrong: numpy's global generator instead of rng | hint: draw every random number from the generator rng
def my_seed_bootstrap(episodes, confidence, resamples, rng):
    episodes = [np.asarray(e, dtype=float) for e in episodes]
    n = len(episodes)
    means = np.empty(resamples)
    for b in range(resamples):
        drawn = np.random.randint(0, n, size=n)
        means[b] = np.mean([np.random.choice(episodes[i], size=len(episodes[i])).mean() for i in drawn])
    return tuple(np.quantile(means, [(1 - confidence) / 2, (1 + confidence) / 2]))


# %% 04-4 solution
def my_paired_p(a, b):
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)   # one difference per training seed
    n = len(d)
    se = np.std(d, ddof=1) / np.sqrt(n)
    t = d.mean() / se
    return stats.t.cdf(t, n - 1)                                  # one-sided: P(T <= t), claim "a lower"


# %% 04-4 wrong: an unpaired (Welch) test | hint: the same seeds were measured twice
def my_paired_p(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    t = (a.mean() - b.mean()) / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return stats.t.cdf(t, df)


# %% 04-4 wrong: the two-sided p | hint: give the one-sided p
def my_paired_p(a, b):
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(d)
    t = d.mean() / (np.std(d, ddof=1) / np.sqrt(n))
    return 2 * stats.t.sf(abs(t), n - 1)


# %% 04-4 wrong: the upper tail | hint: its p is the lower tail
def my_paired_p(a, b):
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(d)
    t = d.mean() / (np.std(d, ddof=1) / np.sqrt(n))
    return stats.t.sf(t, n - 1)


# %% 04-4 wrong: the normal distribution for the p | hint: not the normal distribution
def my_paired_p(a, b):
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(d)
    t = d.mean() / (np.std(d, ddof=1) / np.sqrt(n))
    return stats.norm.cdf(t)


# %% 04-4 wrong: n degrees of freedom | hint: n − 1 degrees of freedom here, not n
def my_paired_p(a, b):
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    n = len(d)
    t = d.mean() / (np.std(d, ddof=1) / np.sqrt(n))
    return stats.t.cdf(t, n)


# %% 04-4 shortcut: scipy's paired t test
def my_paired_p(a, b):
    return stats.ttest_rel(a, b, alternative="less").pvalue


# %% 04-4 shortcut: mergelab's paired interval, turned into a p
def my_paired_p(a, b):
    d, lo, hi = paired_interval(a, b)
    se = (hi - lo) / 2 / stats.t.ppf(0.975, len(a) - 1)
    return stats.t.cdf(d / se, len(a) - 1)
