"""Cells of lesson 01 about the CMDP, its LP solution and primal-dual iteration.

``cells()`` returns the markdown and code cells (nbformat v4) that the lesson-01
builder splices in after the scenario part; ``SOLUTION`` is the exercise's
answer for ``lessons/solutions/01_merge_as_cmdp.py``. The block imports what it
uses itself (only ``mergelab.core.cmdp``, numpy and matplotlib) and runs in a few
seconds.
"""

from __future__ import annotations

from nbformat.v4 import new_code_cell, new_markdown_cell

__all__ = ["cells", "SOLUTION"]

_ANSWER = r'''
weights = np.round(np.arange(0.0, 10.0 + 1e-9, 0.01), 2)
w_min = next(float(w) for w in weights if cmdp.fixed_penalty(toy, w).j_c <= toy.eta)
reward_lost = lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r
# w_min is the first grid point above lambda*: the dual optimum is exactly where a fixed penalty starts
# to satisfy the limit. But the deterministic policy it gives over-satisfies the limit (J_C < eta) and
# loses reward: the optimum randomises in zone_no_gap, which no fixed weight produces.
is_optimal = False
'''.strip("\n")

SOLUTION = (
    "# Exercise (CMDP): the smallest fixed penalty weight that satisfies the constraint; is it optimal?\n"
    "import numpy as np\n\nfrom mergelab import cmdp\n\n"
    "toy = cmdp.merge_toy_cmdp()\nlp = cmdp.solve_lp(toy)\n" + _ANSWER + "\n\n"
    "assert lp.lam <= w_min <= lp.lam + 0.01 and reward_lost > 0.1 and is_optimal is False\n"
    'print(f"w_min = {w_min}, lambda* = {lp.lam:.4f}, reward lost = {reward_lost:.4f}")\n'
)
"""Self-contained solution of the CMDP exercise (imports, instance, answer)."""


def _md(text: str):
    return new_markdown_cell(text.strip("\n"))


def _code(text: str):
    return new_code_cell(text.strip("\n"))


def cells() -> list:
    """The CMDP block of lesson 01: markdown and code cells, in order."""
    return [
        _md(r"""
## The CMDP and its Lagrangian

The merge decision is a **constrained** MDP (paper §III, Eq. (2)): find a policy $\pi$ that

$$
\max_\pi\; J_R(\pi) = \mathbb{E}_\pi\Big[\sum_{t=0}^\infty \gamma^t r(s_t,a_t)\Big]
\quad\text{s.t.}\quad
J_C(\pi) = \mathbb{E}_\pi\Big[\sum_{t=0}^\infty \gamma^t c(s_t,a_t)\Big] \le \eta .
$$

The paper turns it into a max-min problem with a Lagrange multiplier $\lambda \ge 0$ (Eq. (3)):

$$
\max_\pi \min_{\lambda \ge 0}\; L(\pi,\lambda) = J_R(\pi) - \lambda\,\big(J_C(\pi) - \eta\big).
$$

If $\pi$ violates the limit, the inner minimum drives $\lambda \to \infty$; if it satisfies it,
$\lambda = 0$. The *dual function* $D(\lambda) = \max_\pi L(\pi,\lambda)$ is an upper bound on the
constrained optimum $J_R^\ast$ for every $\lambda \ge 0$, and for a CMDP the bound is tight
(**strong duality**): $\min_{\lambda\ge 0} D(\lambda) = J_R^\ast$, attained at $\lambda^\ast$.
Primal-dual methods such as the paper's Lagrangian SAC alternate a policy step on
$r - \lambda c$ with a step on $\lambda$ along $J_C - \eta$.

> **Paper note.** The paper's convergence section writes the dual function with the opposite sign,
> $d(\lambda) = \min_\pi -J_R^\pi + \lambda (J_C^\pi - \eta) = -D(\lambda)$, and *maximises* it
> ("dual ascent"). It is the same problem; we keep the paper's name *dual ascent* for the update
> $\lambda \leftarrow \max(0, \lambda + \alpha_\lambda (J_C - \eta))$.

Before training neural networks on the real simulator, we can see all of this **exactly** on a
small tabular CMDP: `mergelab.core.cmdp`.
"""),
        _code(r"""
import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linprog

from mergelab.core import cmdp

toy = cmdp.merge_toy_cmdp()
print(f"gamma = {toy.gamma}, eta = {toy.eta}")
for s, name in enumerate(toy.state_names):
    for a, act in enumerate(toy.action_names):
        nxt = ", ".join(f"{toy.state_names[t]} {p:.2f}" for t, p in enumerate(toy.P[s, a]) if p > 0)
        print(f"{name:>11} {act:>5}: r = {toy.r[s, a]:+5.2f}  c = {toy.c[s, a]:.2f}  -> {nxt}")
"""),
        _md(r"""
### A merge in seven states
`merge_toy_cmdp()` is a caricature of our scenario with the reward and cost terms of SPEC §1
(as expected values per step): from the `ramp` the ego enters the merge zone, where each step
shows a gap in the target lane (`zone_gap`) or not (`zone_no_gap`, cost $c_r = 0.1$ "hard to merge").
`merge` into a gap is fairly safe (5 % crash); forcing a merge into an occupied lane is fast but
risky (40 % crash, cost $c_a = 1$); `wait` costs speed reward ($r_v = -0.5$) and may run into the
`lane_end` (cost 0.2 "failing to merge"), where waiting hits the obstacle. A successful merge pays
$r_s = 5$, reaching the goal $r_g = 10$.

### The exact solution: a linear programme over occupancy measures
Write $d(s,a) = \sum_t \gamma^t \Pr(s_t = s, a_t = a)$ for the discounted **occupancy** of a policy
(we do *not* multiply by $1-\gamma$, so $\sum d = 1/(1-\gamma)$ and $J_R = \langle r, d\rangle$,
$J_C = \langle c, d\rangle$ exactly as the paper defines them). Every policy's $d$ satisfies the
flow equations, and every non-negative solution of them is some policy's occupancy. So the CMDP is
the linear programme

$$
\max_{d \ge 0} \sum_{s,a} r(s,a)\, d(s,a)
\quad\text{s.t.}\quad
\sum_a d(s',a) = \mu_0(s') + \gamma \sum_{s,a} P(s'\mid s,a)\, d(s,a)\ \ \forall s',
\qquad \sum_{s,a} c(s,a)\, d(s,a) \le \eta ,
$$

with the policy $\pi(a\mid s) = d(s,a) / \sum_{a'} d(s,a')$. The multiplier of the cost row is
$\lambda^\ast = \partial J_R^\ast / \partial \eta$: how much reward one more unit of allowed cost buys.
First from scratch with `scipy.optimize.linprog`, then with `cmdp.solve_lp`:
"""),
        _code(r"""
n_s, n_a = toy.n_states, toy.n_actions
flow = np.kron(np.eye(n_s), np.ones((1, n_a))) - toy.gamma * toy.P.reshape(n_s * n_a, n_s).T  # [s', (s, a)]
res = linprog(-toy.r.ravel(), A_ub=toy.c.reshape(1, -1), b_ub=[toy.eta],
              A_eq=flow, b_eq=toy.mu0, bounds=(0, None), method="highs")
my_j_r = -res.fun
my_lambda = -res.ineqlin.marginals[0]  # HiGHS: d(min objective)/d(b_ub) <= 0, and we minimised -J_R

lp = cmdp.solve_lp(toy)
assert np.isclose(my_j_r, lp.j_r) and np.isclose(my_lambda, lp.lam)
print(f"LP optimum J_R* = {lp.j_r:.4f}, J_C = {lp.j_c:.4f} (eta = {toy.eta}), lambda* = {lp.lam:.4f}")
for s, name in enumerate(toy.state_names[:4]):
    print(f"  pi(. | {name:>11}) = " + ", ".join(f"{a} {p:.3f}" for a, p in zip(toy.action_names, lp.policy[s])))
"""),
        _md(r"""
The optimal policy **randomises** in `zone_no_gap`: about 40 % of the time it forces the merge.
No deterministic policy reaches this value. We can check that, and that the LP's policy really is
worth what the LP says, with exact **policy evaluation**: $V = (I - \gamma P_\pi)^{-1} r_\pi$,
$J = \mu_0^\top V$.
"""),
        _code(r"""
def my_evaluate(P, r, mu0, gamma, pi):
    P_pi = np.einsum("sa,sat->st", pi, P)
    return mu0 @ np.linalg.solve(np.eye(len(mu0)) - gamma * P_pi, (pi * r).sum(axis=1))

assert np.isclose(my_evaluate(toy.P, toy.r, toy.mu0, toy.gamma, lp.policy), lp.j_r)
assert np.allclose(cmdp.policy_evaluation(toy, lp.policy), (lp.j_r, lp.j_c))

values = [cmdp.policy_evaluation(toy, pi) for pi in cmdp.deterministic_policies(toy)]
best_feasible = max(j_r for j_r, j_c in values if j_c <= toy.eta)
greedy = cmdp.fixed_penalty(toy, 0.0)  # the reward-optimal policy: force merges everywhere
print(f"{len(values)} deterministic policies: best feasible J_R = {best_feasible:.4f}; "
      f"reward-optimal J_R = {greedy.j_r:.4f} but J_C = {greedy.j_c:.4f} > eta; LP: {lp.j_r:.4f}")
assert best_feasible < lp.j_r < greedy.j_r
"""),
        _md(r"""
### (a) A fixed penalty weight either violates the limit or over-constrains
The "safety as a reward term" approach optimises $r - w\,c$ for a fixed weight $w$. Its optimum is
a deterministic policy, so as $w$ grows, $J_C$ jumps from the unsafe policy straight past $\eta$ to a
safer one: below $\lambda^\ast$ the limit is violated, above it the policy is safe but gives away
reward. `cmdp.fixed_penalty` solves the penalised MDP (policy iteration) and evaluates it exactly.
"""),
        _code(r"""
weights = np.linspace(0.0, 8.0, 161)
sweep = [cmdp.fixed_penalty(toy, w) for w in weights]
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
ax1.step(weights, [p.j_c for p in sweep], where="post", label="fixed penalty $J_C$")
ax1.axhline(toy.eta, color="k", ls="--", label=r"limit $\eta$")
ax1.axvline(lp.lam, color="C3", ls=":", label=r"$\lambda^*$")
ax1.set(xlabel="penalty weight $w$", ylabel="$J_C$", title="cost")
ax2.step(weights, [p.j_r for p in sweep], where="post", label="fixed penalty $J_R$")
ax2.axhline(lp.j_r, color="k", ls="--", label="LP optimum $J_R^*$")
ax2.axvline(lp.lam, color="C3", ls=":", label=r"$\lambda^*$")
ax2.set(xlabel="penalty weight $w$", ylabel="$J_R$", title="reward")
for ax in (ax1, ax2):
    ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
assert all(p.j_c > toy.eta or p.j_r < lp.j_r - 1e-3 for p in sweep)
"""),
        _md(r"""
### (b) Primal-dual iteration converges to the LP optimum
`cmdp.primal_dual` is the Lagrangian method in its simplest form. At iteration $k$:

1. **primal**: $\pi_k$ = an optimal policy for the reward $r - \lambda_k c$ (best response);
2. **dual ascent**: $\lambda_{k+1} = \max\big(0,\ \lambda_k + \alpha_\lambda (J_C(\pi_k) - \eta)\big)$.

The best response is deterministic, so $\pi_k$ flips between the two policies that tie at
$\lambda^\ast$ while $\lambda_k$ chatters around $\lambda^\ast$. What converges is the **average**
of the iterates (mathematically: the averaged occupancy $\bar d_K = \frac1K\sum_k d_k$, a mixture
policy). Summing the dual steps gives the average violation exactly,
$\langle c, \bar d_K\rangle - \eta = (\lambda_K - \lambda_0)/(\alpha_\lambda K) \to 0$.
Here is the loop from scratch, and the library's version:
"""),
        _code(r"""
def my_primal_dual(m, lr, iters, lam=1.0):
    lams = [lam]
    for _ in range(iters):
        best = cmdp.fixed_penalty(m, lam)              # best response to r - lam * c
        lam = max(0.0, lam + lr * (best.j_c - m.eta))  # projected dual ascent
        lams.append(lam)
    return np.array(lams)

LR, ITERS = 1.0, 1500
pd = cmdp.primal_dual(toy, lr_lambda=LR, iters=ITERS, lambda0=1.0)
assert np.allclose(my_primal_dual(toy, LR, 200), pd.lam[:201])

k = np.arange(1, ITERS + 1)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
ax1.plot(pd.lam, lw=0.8, label=r"$\lambda_k$")
ax1.axhline(lp.lam, color="k", ls="--", label=r"LP $\lambda^*$")
ax1.set(xlabel="iteration", ylabel=r"$\lambda$", title="multiplier")
ax2.plot(k, pd.j_r, lw=0.5, alpha=0.5, label=r"$J_R(\pi_k)$ (iterate)")
ax2.plot(k, pd.j_r_avg, label=r"$J_R$ of the average")
ax2.axhline(lp.j_r, color="k", ls="--", label="LP $J_R^*$")
ax2.set(xlabel="iteration", ylabel="$J_R$", title="reward", xscale="log")
for ax in (ax1, ax2):
    ax.legend(fontsize=8)
plt.tight_layout()
plt.show()
print(f"after {ITERS} iterations: |J_R(avg) - J_R*| = {abs(pd.j_r_avg[-1] - lp.j_r):.2e}, "
      f"J_C(avg) - eta = {pd.j_c_avg[-1] - toy.eta:+.2e}, "
      f"|mean lambda (2nd half) - lambda*| = {abs(pd.lam[ITERS // 2:].mean() - lp.lam):.3f}")
assert abs(pd.j_r_avg[-1] - lp.j_r) < 5e-3 and abs(pd.lam[ITERS // 2:].mean() - lp.lam) < 0.05
"""),
        _md(r"""
### (c) A too-large dual step oscillates
With a best-response primal, each dual step moves $\lambda$ by $\alpha_\lambda |J_C - \eta|$, so the
chatter has amplitude about $\alpha_\lambda \times$ (the jump of $J_C$ at $\lambda^\ast$): a large
step makes $\lambda$ and the policy swing wildly, and the *last* iterate is never the optimum.
With a soft (entropy-regularised, SAC-style) policy step, $\pi_k = \mathrm{softmax}(Q_k/\tau)$,
$J_C(\lambda)$ becomes smooth: then a small step lets even the last iterate converge, while a step
above $2/|dJ_C/d\lambda|$ sets up a lasting period-two oscillation, the instability the paper
warns about in §II ("oscillations, particularly if the learning rates are not appropriately set").
(The entropy bonus also moves the soft method's rest point slightly above $\lambda^\ast$: the soft
problem is a slightly different problem.)
"""),
        _code(r"""
pd_runs = {
    r"best response, $\alpha_\lambda=1$": cmdp.primal_dual(toy, 1.0, 300),
    r"best response, $\alpha_\lambda=50$": cmdp.primal_dual(toy, 50.0, 300),
    r"softmax $\tau=0.02$, $\alpha_\lambda=10$": cmdp.primal_dual(toy, 10.0, 300, temperature=0.02),
    r"softmax $\tau=0.02$, $\alpha_\lambda=60$": cmdp.primal_dual(toy, 60.0, 300, temperature=0.02),
}
fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
for i, (name, run) in enumerate(pd_runs.items()):
    ax = axes[i // 2]
    ax.plot(run.lam, lw=0.8, label=name)
    amplitude = np.ptp(run.lam[150:])
    print(f"{name:42s} amplitude of lambda over the last half: {amplitude:.3f}")
for ax in axes:
    ax.axhline(lp.lam, color="k", ls="--", label=r"LP $\lambda^*$")
    ax.set(xlabel="iteration", ylim=(0, 5))
    ax.legend(fontsize=8)
axes[0].set_ylabel(r"$\lambda_k$")
plt.tight_layout()
plt.show()
"""),
        _md(r"""
### (d) Imperfect dual ascent ends in a neighbourhood of $\lambda^\ast$
In SAC-λ the dual step never sees the exact $J_C(\pi_k)$: the policy step is cut short and the
cost comes from a learned critic on a batch. The paper (§VI-B) assumes the policy step is
$\epsilon$-suboptimal, $-J_R^{\pi} + \lambda(J_C^{\pi} - \eta) - d(\lambda) < \epsilon$, and shows

* **Lemma 1:** with step $\alpha_\lambda \le \mu$, $\ d(\lambda_{k+1}) \ge d(\lambda_k) + \frac{\alpha_\lambda}{2}\|\hat g_k\|^2 - \sqrt{2\epsilon/\mu}\,\|\hat g_k\|$, where $\hat g_k = (\lambda_{k+1} - \lambda_k)/\alpha_\lambda$: the dual keeps improving while the step is larger than the error;
* **Theorem 2:** the iterates reach a $\hat\lambda$ with $\min_{\lambda^\ast}\|\lambda^\ast - \hat\lambda\| \le \chi\sqrt{\epsilon/\mu}$: not $\lambda^\ast$ itself, but a neighbourhood whose size grows with the error.

We model the error where it enters the update, in the gradient: the dual step uses
$\hat J_C = J_C(\pi_k) + e_k$ with $|e_k| \le \varepsilon$ (`cost_noise`, uniform), or a Monte-Carlo
estimate from sampled episodes (`estimate_episodes`). The band drawn is the measured 95 % radius of
$|\lambda_k - \lambda^\ast|$ over the second half of the run.

> **Paper note.** The proof's "$\alpha_\lambda \le \mu$" and the constant $\chi$ (from Luo & Tseng's
> error bound) are not computable for SAC on the real task; what carries over is the *shape* of the
> result: the multiplier settles, but only to within a distance set by the estimation error, so a
> noisy cost critic leaves $\lambda$ jittering around $\lambda^\ast$ instead of converging.
"""),
        _code(r"""
LR_NOISY, ITERS_NOISY = 0.5, 1000
noise_levels = [0.0, 0.05, 0.1, 0.2, 0.3]
radius = {}
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
for eps in noise_levels:
    run = cmdp.primal_dual(toy, LR_NOISY, ITERS_NOISY, cost_noise=eps, seed=0)
    radius[eps] = np.quantile(np.abs(run.lam[ITERS_NOISY // 2:] - lp.lam), 0.95)
    if eps in (0.0, 0.1, 0.3):
        line, = ax1.plot(run.lam, lw=0.7, label=rf"$\varepsilon={eps}$")
        ax1.axhspan(lp.lam - radius[eps], lp.lam + radius[eps], xmin=0.5, color=line.get_color(), alpha=0.15)
ax1.axhline(lp.lam, color="k", ls="--", label=r"LP $\lambda^*$")
ax1.set(xlabel="iteration", ylabel=r"$\lambda_k$", title="noisy dual ascent")
ax1.legend(fontsize=8)
ax2.plot(noise_levels, [radius[e] for e in noise_levels], "o-")
ax2.set(xlabel=r"cost error bound $\varepsilon$", ylabel=r"95 % radius of $|\lambda_k-\lambda^*|$",
        title="neighbourhood size")
plt.tight_layout()
plt.show()
for eps in noise_levels:
    print(f"eps = {eps:4.2f}: radius {radius[eps]:.3f}")
assert all(radius[a] <= radius[b] for a, b in zip(noise_levels, noise_levels[1:]))
"""),
        _md(r"""
### Exercise (CMDP): the best fixed weight
Find the **smallest** penalty weight $w$ on the grid $0, 0.01, 0.02, \dots, 10$ for which
`cmdp.fixed_penalty(toy, w)` satisfies the limit ($J_C \le \eta$). Store it in `w_min`, the reward
that policy gives up against the LP optimum in `reward_lost`, and answer in `is_optimal` (a bool)
whether this fixed weight solves the CMDP. How does `w_min` compare with $\lambda^\ast$, and why?
"""),
        _code("# Your answer\n" + _ANSWER),
        _code(r"""
# Check
assert abs(w_min - lp.lam) <= 0.01 and w_min >= lp.lam, "w_min should be the first grid point at or above lambda*"
assert cmdp.fixed_penalty(toy, w_min).j_c <= toy.eta
assert cmdp.fixed_penalty(toy, round(w_min - 0.01, 2)).j_c > toy.eta, "a smaller weight also satisfies the limit"
assert np.isclose(reward_lost, lp.j_r - cmdp.fixed_penalty(toy, w_min).j_r) and reward_lost > 0.1
assert is_optimal is False
print(f"w_min = {w_min}, lambda* = {lp.lam:.4f}, reward lost = {reward_lost:.4f}: correct")
"""),
        _md(r"""
**What the CMDP block showed.** The constrained optimum of a CMDP is, in general, a *stochastic*
policy; an exact LP finds it together with $\lambda^\ast = \partial J_R^\ast/\partial\eta$. No fixed
penalty weight reproduces it (a), while Lagrangian primal-dual iteration does (b), provided the dual
step is small (c); and with the noisy cost estimates of real training, the multiplier only reaches a
neighbourhood of $\lambda^\ast$ whose size grows with the error (d), which is the paper's Theorem 2.
"""),
    ]
