"""Lesson 06 (Lagrangian SACD): the answer to each exercise, and wrong answers its check rejects.

Each block is the code of one exercise cell and runs inside the lesson, with its names (``np``,
``torch``, ...), not as a script. A block starts with ``# %% <id> solution``,
``# %% <id> wrong: <the mistake> | hint: <what the check must say>`` or
``# %% <id> shortcut: <how>`` (a function that only calls the library function it should replace).
The tests put every block into its exercise cell and run the check after it: ✓ for the solution,
✗ for the placeholder and for every other block, each wrong answer with its own hint.
"""


# %% 06-1 solution
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        R = C = 0.0
        m = 0
        while m < n and t + m < T:  # at most n steps, and none past the end of the data
            R += gamma**m * rewards[t + m]
            C += gamma**m * costs[t + m]
            m += 1
            if dones[t + m - 1]:  # the episode terminated: the window ends here
                break
        last = t + m - 1  # the step whose next state the window bootstraps from
        bootstrap = 0.0 if dones[last] else gamma**m
        y[t] = R + bootstrap * next_v[last]
        y_c[t] = C + bootstrap * next_vc[last]
    return y, y_c


# %% 06-1 wrong: bootstraps after a terminal step | hint: must not bootstrap
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        R = C = 0.0
        m = 0
        while m < n and t + m < T:
            R += gamma**m * rewards[t + m]
            C += gamma**m * costs[t + m]
            m += 1
            if dones[t + m - 1]:
                break
        last = t + m - 1
        y[t] = R + gamma**m * next_v[last]
        y_c[t] = C + gamma**m * next_vc[last]
    return y, y_c


# %% 06-1 wrong: gamma^n for a window cut short by the end of the data | hint: not gamma^n
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        R = C = 0.0
        m = 0
        while m < n and t + m < T:
            R += gamma**m * rewards[t + m]
            C += gamma**m * costs[t + m]
            m += 1
            if dones[t + m - 1]:
                break
        last = t + m - 1
        bootstrap = 0.0 if dones[last] else gamma**n
        y[t] = R + bootstrap * next_v[last]
        y_c[t] = C + bootstrap * next_vc[last]
    return y, y_c


# %% 06-1 wrong: sums rewards past a terminal step into the next episode | hint: stop summing at a terminal step
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        m = min(n, T - t)
        R = sum(gamma**k * rewards[t + k] for k in range(m))
        C = sum(gamma**k * costs[t + k] for k in range(m))
        last = t + m - 1
        bootstrap = 0.0 if dones[last] else gamma**m
        y[t] = R + bootstrap * next_v[last]
        y_c[t] = C + bootstrap * next_vc[last]
    return y, y_c


# %% 06-1 wrong: no discount inside the window | hint: discount inside the window
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    y, y_c = np.zeros(T), np.zeros(T)
    for t in range(T):
        R = C = 0.0
        m = 0
        while m < n and t + m < T:
            R += rewards[t + m]
            C += costs[t + m]
            m += 1
            if dones[t + m - 1]:
                break
        last = t + m - 1
        bootstrap = 0.0 if dones[last] else gamma**m
        y[t] = R + bootstrap * next_v[last]
        y_c[t] = C + bootstrap * next_vc[last]
    return y, y_c


# %% 06-1 shortcut: mergelab's replay buffer builds the windows
def my_nstep_targets(rewards, costs, dones, next_v, next_vc, gamma, n):
    T = len(rewards)
    buf = NStepReplayBuffer(capacity=T + 1, obs_dim=1, n=n, gamma=gamma, seed=0)
    for t in range(T):
        buf.add([t], 0, rewards[t], costs[t], [t + 1], bool(dones[t]), t == T - 1 and not dones[t])
    b = buf.batch_at(np.arange(T))
    order = np.argsort(b.obs[:, 0].numpy())
    after = b.next_obs[:, 0].numpy().astype(int)[order] - 1
    keep = (b.discounts * (1 - b.dones)).numpy()[order]
    return (b.rewards.numpy()[order] + keep * np.asarray(next_v)[after],
            b.costs.numpy()[order] + keep * np.asarray(next_vc)[after])


# %% 06-2 solution
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():  # the targets: target critics and the current policy at s', no gradient
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)  # the soft value V(s')
        keep = batch.discounts * (1 - batch.dones)  # gamma^m, 0 after termination
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()  # the policy's expected cost in each state
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - batch.etas.mean())}  # each transition its own eta


# %% 06-2 wrong: the max of the twin target critics | hint: not the max
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.max(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - batch.etas.mean())}


# %% 06-2 wrong: the soft value without its entropy term | hint: keeps the entropy term
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        p_next = torch.softmax(ag.policy(batch.next_obs), -1)
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * q_next).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - batch.etas.mean())}


# %% 06-2 wrong: the policy loss at one sampled action instead of the expectation | hint: no action is sampled
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    sampled = torch.multinomial(p.detach(), 1, generator=torch.Generator().manual_seed(0))
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": inner.gather(1, sampled).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - batch.etas.mean())}


# %% 06-2 wrong: lambda's loss with its sign reversed | hint: reversed its sign
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": lam * (qc_est.mean() - batch.etas.mean())}


# %% 06-2 wrong: eta from a setting instead of per transition | hint: take eta from the batch
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - eta)}


# %% 06-2 wrong: log alpha where alpha's loss needs alpha | hint: not log_alpha itself
def my_sacd_losses(ag, batch):
    a = batch.actions[:, None]
    alpha = ag.log_alpha.exp()
    with torch.no_grad():
        logp_next = torch.log_softmax(ag.policy(batch.next_obs), -1)
        p_next = logp_next.exp()
        q_next = torch.min(ag.q1_target(batch.next_obs), ag.q2_target(batch.next_obs))
        v_next = (p_next * (q_next - alpha * logp_next)).sum(-1)
        keep = batch.discounts * (1 - batch.dones)
        y = batch.rewards + keep * v_next
        y_c = batch.costs + keep * (p_next * ag.qc_target(batch.next_obs)).sum(-1)
    q1, q2, qc = ag.q1(batch.obs), ag.q2(batch.obs), ag.qc(batch.obs)
    logp = torch.log_softmax(ag.policy(batch.obs), -1)
    p = logp.exp()
    lam = ag.lagrange.lam
    qc_est = (p * qc).sum(-1).detach()
    inner = alpha.detach() * logp - torch.min(q1, q2).detach() + lam.detach() * qc.detach()
    return {"q1_loss": 0.5 * ((q1.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "q2_loss": 0.5 * ((q2.gather(1, a).squeeze(1) - y) ** 2).mean(),
            "cost_loss": 0.5 * ((qc.gather(1, a).squeeze(1) - y_c) ** 2).mean(),
            "policy_loss": (p * inner).sum(-1).mean(),
            "alpha_loss": -(ag.log_alpha * ((p * logp).sum(-1).detach() + ag.target_entropy)).mean(),
            "lambda_loss": -lam * (qc_est.mean() - batch.etas.mean())}


# %% 06-2 shortcut: the agent's own update reports the losses
def my_sacd_losses(ag, batch):
    stats = copy.deepcopy(ag).update(batch)
    return {k: torch.tensor(stats[k]) for k in ("q1_loss", "q2_loss", "cost_loss", "policy_loss", "alpha_loss",
                                                "lambda_loss")}


# %% 06-3 solution
def my_lambda_step(lam, cost_estimate, etas, lr):
    cost_estimate = np.asarray(cost_estimate, dtype=float)
    etas = np.asarray(etas, dtype=float)
    violation = cost_estimate.mean() - etas.mean()  # Q_c − eta, each transition with its own eta
    grad = -violation  # dJ/dlambda of J(lambda) = −lambda (Q_c − eta)
    lam = lam - lr * grad  # one step of gradient descent
    return max(0.0, lam)  # the projection onto lambda ≥ 0


# %% 06-3 wrong: the step's sign reversed | hint: the sign is reversed
def my_lambda_step(lam, cost_estimate, etas, lr):
    cost_estimate = np.asarray(cost_estimate, dtype=float)
    etas = np.asarray(etas, dtype=float)
    violation = cost_estimate.mean() - etas.mean()
    grad = -violation
    lam = lam + lr * grad
    return max(0.0, lam)


# %% 06-3 wrong: lambda not projected onto lambda >= 0 | hint: project it back onto lambda ≥ 0
def my_lambda_step(lam, cost_estimate, etas, lr):
    cost_estimate = np.asarray(cost_estimate, dtype=float)
    etas = np.asarray(etas, dtype=float)
    violation = cost_estimate.mean() - etas.mean()
    grad = -violation
    lam = lam - lr * grad
    return lam


# %% 06-3 wrong: eta from a setting instead of per transition | hint: take eta per transition
def my_lambda_step(lam, cost_estimate, etas, lr):
    cost_estimate = np.asarray(cost_estimate, dtype=float)
    violation = cost_estimate.mean() - eta
    grad = -violation
    lam = lam - lr * grad
    return max(0.0, lam)


# %% 06-3 shortcut: the Lagrange object's loss and projection
def my_lambda_step(lam, cost_estimate, etas, lr):
    lg = Lagrange(init=float(lam), lr=float(lr))
    lg.loss(torch.as_tensor(cost_estimate), torch.as_tensor(etas)).backward()
    with torch.no_grad():
        lg.lam -= lr * lg.lam.grad
    lg.project()
    return lg.value
