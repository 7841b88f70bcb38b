"""Lesson 07 (baselines and ablations): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``torch``, ``stats``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or ``# %% <id> shortcut: <how>``
(a function that only calls the library function it should replace). The tests put every block into
its exercise cell and run the check after it: ✓ for the solution, ✗ for the placeholder and for every
other block, each wrong answer with its own hint.
"""

# %% 07-1 solution
removes = {"sacd": "constraint", "sacd-lag": "shield", "sacd-lag-m": "n-step", "sacd-lag-simple": "mpc-prediction"}

# %% 07-1 wrong: the shield and the n-step targets swapped | hint: one of the two runs behind a shield
removes = {"sacd": "constraint", "sacd-lag": "n-step", "sacd-lag-m": "shield", "sacd-lag-simple": "mpc-prediction"}

# %% 07-1 wrong: SACD-λ-Simple read as removing the shield | hint: their shields predict the ego's motion differently
removes = {"sacd": "constraint", "sacd-lag": "shield", "sacd-lag-m": "n-step", "sacd-lag-simple": "shield"}


# %% 07-2 solution
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):                         # Q = V + A - mean_a A, from the trunk and two heads
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)   # the online net picks
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)   # the target net values
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: the maximum advantage subtracted | hint: not their maximum
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.max(dim=-1, keepdim=True).values

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: V + A, nothing subtracted | hint: V + A alone is not what the network learned
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        return net.value(h) + net.advantage(h)

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: the target network both picks and values (plain DQN) | hint: you let the target network do both
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        q_next = q_values(target, batch.next_obs).max(dim=-1).values
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: the online network both picks and values | hint: you used the online network for both
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        q_next = q_values(online, batch.next_obs).max(dim=-1).values
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: bootstrapping past the end of an episode | hint: multiply the bootstrap by (1 − done)
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards - batch.costs + batch.discounts * q_next


# %% 07-2 wrong: the reward alone, cost forgotten | hint: subtract the batch's costs
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-2 wrong: a fixed gamma instead of the window's discount | hint: not a fixed γ
def my_double_dqn_target(online, target, batch):
    def q_values(net, obs):
        h = torch.relu(net.trunk(obs))
        v, a = net.value(h), net.advantage(h)
        return v + a - a.mean(dim=-1, keepdim=True)

    with torch.no_grad():
        a_star = q_values(online, batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = q_values(target, batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards - batch.costs + 0.99 * (1.0 - batch.dones) * q_next


# %% 07-2 shortcut: the networks' own forward, which aggregates the heads
def my_double_dqn_target(online, target, batch):
    with torch.no_grad():
        a_star = online(batch.next_obs).argmax(dim=-1, keepdim=True)
        q_next = target(batch.next_obs).gather(1, a_star).squeeze(1)
        return batch.rewards - batch.costs + batch.discounts * (1.0 - batch.dones) * q_next


# %% 07-3 solution
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]

# %% 07-3 wrong: SACD-λ-Simple forgotten (it appears only in the motion-prediction figure) | hint: SACD-λ-Simple is missing
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]

# %% 07-3 wrong: "--seeds 5" read as five seeds (it is the one seed 5) | hint: a single number is one seed
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "5", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]

# %% 07-3 wrong: Lattice trained too | hint: Lattice does not learn
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple,lattice",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]


# %% 07-4 solution
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.array([np.mean(e) for e in family[name][0]])   # one value per training seed
        b = np.array([np.mean(e) for e in family[name][1]])
        va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
        t = (a.mean() - b.mean()) / np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))   # Welch–Satterthwaite
        p.append(stats.t.sf(t, df))                            # one-sided: a higher than b
    m, adjusted, running = len(p), np.empty(len(p)), 0.0
    for rank, i in enumerate(np.argsort(p, kind="stable")):    # Holm: smallest p first
        running = max(running, min(1.0, (m - rank) * p[i]))    # never below the one before
        adjusted[i] = running
    return {name: (p[k], adjusted[k]) for k, name in enumerate(names)}


# %% 07-4 wrong: the episodes pooled | hint: pooling the episodes treats every episode as a separate run
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.concatenate(family[name][0]).astype(float)
        b = np.concatenate(family[name][1]).astype(float)
        va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
        t = (a.mean() - b.mean()) / np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        p.append(stats.t.sf(t, df))
    m, adjusted, running = len(p), np.empty(len(p)), 0.0
    for rank, i in enumerate(np.argsort(p, kind="stable")):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return {name: (p[k], adjusted[k]) for k, name in enumerate(names)}


# %% 07-4 wrong: the two-sided p | hint: give the one-sided p
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.array([np.mean(e) for e in family[name][0]])
        b = np.array([np.mean(e) for e in family[name][1]])
        va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
        t = (a.mean() - b.mean()) / np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        p.append(2 * stats.t.sf(abs(t), df))
    m, adjusted, running = len(p), np.empty(len(p)), 0.0
    for rank, i in enumerate(np.argsort(p, kind="stable")):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return {name: (p[k], adjusted[k]) for k, name in enumerate(names)}


# %% 07-4 wrong: Student's pooled-variance t | hint: that is Student's t with a pooled variance
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.array([np.mean(e) for e in family[name][0]])
        b = np.array([np.mean(e) for e in family[name][1]])
        na, nb = len(a), len(b)
        pooled = ((na - 1) * a.var(ddof=1) + (nb - 1) * b.var(ddof=1)) / (na + nb - 2)
        t = (a.mean() - b.mean()) / np.sqrt(pooled * (1 / na + 1 / nb))
        p.append(stats.t.sf(t, na + nb - 2))
    m, adjusted, running = len(p), np.empty(len(p)), 0.0
    for rank, i in enumerate(np.argsort(p, kind="stable")):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return {name: (p[k], adjusted[k]) for k, name in enumerate(names)}


# %% 07-4 wrong: Bonferroni instead of Holm | hint: that is Bonferroni's m·p
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.array([np.mean(e) for e in family[name][0]])
        b = np.array([np.mean(e) for e in family[name][1]])
        va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
        t = (a.mean() - b.mean()) / np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        p.append(stats.t.sf(t, df))
    m = len(p)
    return {name: (p[k], min(1.0, m * p[k])) for k, name in enumerate(names)}


# %% 07-4 wrong: Holm's steps without the running maximum | hint: take the running maximum
def my_family_test(family):
    names, p = list(family), []
    for name in names:
        a = np.array([np.mean(e) for e in family[name][0]])
        b = np.array([np.mean(e) for e in family[name][1]])
        va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
        t = (a.mean() - b.mean()) / np.sqrt(va + vb)
        df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
        p.append(stats.t.sf(t, df))
    m, adjusted = len(p), np.empty(len(p))
    for rank, i in enumerate(np.argsort(p, kind="stable")):
        adjusted[i] = min(1.0, (m - rank) * p[i])
    return {name: (p[k], adjusted[k]) for k, name in enumerate(names)}


# %% 07-4 shortcut: mergestudy's welch_test and holm
def my_family_test(family):
    p = [welch_test([np.mean(e) for e in a], [np.mean(e) for e in b], "greater").p for a, b in family.values()]
    adjusted, _ = holm(p)
    return {name: (p[k], adjusted[k]) for k, name in enumerate(family)}


# %% 07-4 shortcut: scipy's Welch test
def my_family_test(family):
    p = [stats.ttest_ind([np.mean(e) for e in a], [np.mean(e) for e in b], equal_var=False,
                         alternative="greater").pvalue for a, b in family.values()]
    m, order = len(p), np.argsort(p)
    adjusted = np.maximum.accumulate([min(1.0, (m - r) * p[i]) for r, i in enumerate(order)])
    return {name: (p[k], adjusted[list(order).index(k)]) for k, name in enumerate(family)}
