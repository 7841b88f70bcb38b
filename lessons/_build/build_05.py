"""Write lessons/05_lagrangian_sacd.ipynb (without outputs) and its solutions file.

Run from the repository root:  .venv/bin/python lessons/_build/build_05.py
Change this script, not the notebook.
"""

from __future__ import annotations

from pathlib import Path

import nbtools

HERE = Path(__file__).resolve().parent
OUT = HERE.parent / "05_lagrangian_sacd.ipynb"
SOLUTIONS = HERE.parent / "solutions" / "05_lagrangian_sacd.py"

md, code, write = nbtools.builder()
cells = md.cells


md(r"""
# Lesson 05: Lagrangian SAC-Discrete with a cost critic and n-step targets

**After this lesson you can**
- write the losses of discrete Soft Actor-Critic (soft value, critics, policy, temperature);
- add a cost critic and a Lagrange multiplier, and say what drives the multiplier up or down;
- build n-step targets that keep termination and truncation apart;
- compute one update by hand and check it against `mergelab.agents.SACD`;
- train SACD-λ-TM (the paper's method) with the shield in the loop and the fuzzy cost limit, and
  read its training curves, including the multiplier against the paper's Lemma 1 / Theorem 2.

**Where this sits in the paper:** §V-A (Lagrangian-based discrete SAC, Eqs. for the soft value,
the critic and cost-critic losses, the n-step targets, the Lagrangian policy objective and the
multiplier loss), Algorithm 2, §V-C (Lemma 1, Theorem 2), Table III (hyperparameters).
""")

code(r"""
import dataclasses
import json
import os
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
FAST = bool(os.environ.get("MERGELAB_FAST"))

import csv
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch
from IPython.display import HTML, display

import mergelab
from mergelab.ui.plots import road as plots
from mergelab.agents import SACD, SACDConfig, get_preset
from mergelab.agents.replay import Batch, NStepReplayBuffer
from mergelab.run.evaluate import load_policy_fn
from mergelab.sim.shield import ShieldWrapper
from mergelab.run.train import TrainConfig, train

ROOT = Path(mergelab.__file__).resolve().parents[1]
DATA = ROOT / "data" / "results" / "sacd-lag-tm" / "seed0"  # the neutral user's run (issue 6)
torch.set_num_threads(1)
print("committed run:", DATA.relative_to(ROOT), "->", sorted(p.name for p in DATA.iterdir()))
""")

md(r"""
## 1. Discrete SAC

With a finite action set the policy $\pi_\theta(\cdot\mid s)$ is a categorical distribution and every
expectation over actions is a sum, so no action needs to be sampled (Christodoulou 2019). With two
critics $Q_{\omega_1}, Q_{\omega_2}$, their target copies $\bar Q$ and the temperature $\xi$
(`alpha` in the code):

* soft state value: $\;V(s') = \sum_a \pi(a\mid s')\,\big[\min_i \bar Q_i(s',a) - \xi \log \pi(a\mid s')\big]$
* critic target and loss: $\;y = r + \gamma (1 - d)\, V(s'), \qquad J_Q(\omega_i) = \tfrac12\,\mathbb{E}\big[(Q_{\omega_i}(s,a) - y)^2\big]$
* policy loss: $\;J_\pi(\theta) = \mathbb{E}_s \sum_a \pi(a\mid s)\,\big[\xi \log\pi(a\mid s) - \min_i Q_i(s,a)\big]$
* temperature loss: $\;G(\xi) = \mathbb{E}_s \sum_a \pi(a\mid s)\,\big[-\xi\,(\log\pi(a\mid s) + \bar{\mathcal H})\big]$,
  with target entropy $\bar{\mathcal H} = 0.5 \log |A|$.

> **Paper note (target entropy).** The authors' code uses $\bar{\mathcal H} = -|A|$, a habit from
> continuous SAC. A categorical policy's entropy lies in $[0, \log|A|]$, so $-|A| = -5$ can never be
> binding and the temperature only shrinks. mergelab uses a fraction of $\log|A|$ (SPEC §6).

## 2. The cost critic and the Lagrange multiplier

A third critic learns the discounted cost-to-go, from the **costs** (no entropy term):

$$ y_c = c + \gamma (1-d) \sum_a \pi(a\mid s')\, \bar Q_c(s',a), \qquad
   J_{Q_c} = \tfrac12\,\mathbb{E}\big[(Q_c(s,a) - y_c)^2\big]. $$

The policy minimises the Lagrangian, charging each action its cost at the price $\lambda$,

$$ J_\pi(\theta) = \mathbb{E}_s \sum_a \pi(a\mid s)\,\big[\xi \log\pi(a\mid s) - \min_i Q_i(s,a) + \lambda\, Q_c(s,a)\big], $$

and the multiplier follows the paper's loss $J(\lambda) = -\lambda\,\big(Q_c(s,a) - \eta\big)$: gradient
descent on it *raises* $\lambda$ while the cost estimate exceeds the limit $\eta$ and lowers it
otherwise; after each step $\lambda \leftarrow \max(0, \lambda)$ (projection; SPEC §6). $\eta$ comes from
lesson 02's fuzzy inference, for the episode's own density.

> **Paper note (costs in the buffer).** The authors' replay buffer cast costs to `uint8`, so every
> shaping cost (0.1, 0.2, 0.5) became 0 and only collisions were ever seen by the cost critic.
> mergelab stores float32 costs; the check below would fail on an integer buffer.
""")

code(r"""
buf = NStepReplayBuffer(capacity=10, obs_dim=2, n=1, gamma=0.99, seed=0)
for c in (0.1, 0.2, 0.5):
    buf.add(np.zeros(2), 1, 0.1, c, np.zeros(2), False, False)
stored = buf.state_dict()["costs"][:3]
print("stored costs:", stored, stored.dtype)
assert np.allclose(stored, [0.1, 0.2, 0.5]) and stored.dtype == np.float32
print("as the authors' uint8 buffer would have them:", np.array([0.1, 0.2, 0.5]).astype(np.uint8))
""")

md(r"""
## 3. n-step targets

With $n$-step transitions (paper §V-A, "n-step TD learning") the target sums $m \le n$ rewards
(and costs) and bootstraps with $\gamma^m$:

$$ R^{(m)} = \sum_{k=0}^{m-1} \gamma^k r_{t+k}, \qquad y = R^{(m)} + \gamma^{m}(1-d)\, V(s_{t+m}). $$

$m = n$ inside an episode; the last windows of an episode are shorter. $d = 1$ only if the
episode **terminated** (collision or goal) inside the window: then there is no future. A
**truncated** episode (the 30 s limit) bootstraps, because the state still has a future the time
limit only hides.

> **Paper note (n-step).** The paper's n-step target writes $\gamma^n\,\mathbb{E}_{s_{t+1}}[V(s_{t+n})]$;
> the subscript should read $s_{t+n}$, and the authors' code bootstrapped with $\gamma$ instead of
> $\gamma^n$. SACD-λ-TM uses $n = 3$ (the "T" of TM), SACD-λ and SACD-λ-M use $n=1$.

From scratch on a scripted 5-step episode, then through the buffer:
""")

code(r"""
gamma, n = 0.99, 3
rewards = [1.0, 0.0, 2.0, 0.5, 3.0]
costs = [0.0, 0.2, 0.0, 0.1, 1.0]

def my_nstep(rewards, costs, n, gamma, terminated):
    out = []
    T = len(rewards)
    for t in range(T):
        m = min(n, T - t)
        R = sum(gamma**k * rewards[t + k] for k in range(m))
        C = sum(gamma**k * costs[t + k] for k in range(m))
        done = terminated and t + m == T
        out.append((R, C, gamma**m, float(done)))
    return out

for terminated in (True, False):
    b = NStepReplayBuffer(capacity=20, obs_dim=1, n=n, gamma=gamma, seed=0)
    for t in range(5):
        last = t == 4
        b.add([t], 0, rewards[t], costs[t], [t + 1], terminated and last, (not terminated) and last)
    got = b.batch_at(np.arange(5))
    mine = np.array(my_nstep(rewards, costs, n, gamma, terminated))
    assert np.allclose(got.rewards.numpy(), mine[:, 0]) and np.allclose(got.costs.numpy(), mine[:, 1])
    assert np.allclose(got.discounts.numpy(), mine[:, 2]) and np.allclose(got.dones.numpy(), mine[:, 3])
    print("terminated" if terminated else "truncated ", "dones:", got.dones.numpy(), "discounts:", got.discounts.numpy().round(4))
""")

md(r"""
## 4. One update, by hand

We take a fixed batch, compute every target and loss from scratch with the agent's own networks,
and check them against `SACD.losses`.
""")

code(r"""
cfg = get_preset("sacd-lag-tm").sacd_config(hidden_sizes=(32, 32))
eta = 0.05  # the cost limit stored with every transition of this batch
agent = SACD(obs_dim=45, n_actions=5, config=cfg, seed=0)
g = torch.Generator().manual_seed(0)
B = 16
batch = Batch(obs=torch.rand(B, 45, generator=g) * 2 - 1, actions=torch.randint(0, 5, (B,), generator=g),
              rewards=torch.randn(B, generator=g), costs=torch.rand(B, generator=g) * 0.3,
              next_obs=torch.rand(B, 45, generator=g) * 2 - 1, discounts=torch.full((B,), 0.99**3),
              dones=(torch.rand(B, generator=g) < 0.2).float(), etas=torch.full((B,), eta))

with torch.no_grad():
    alpha, lam = agent.log_alpha.exp(), agent.lam
    p_next = torch.softmax(agent.policy(batch.next_obs), -1)
    logp_next = torch.log_softmax(agent.policy(batch.next_obs), -1)
    v_next = (p_next * (torch.min(agent.q1_target(batch.next_obs), agent.q2_target(batch.next_obs)) - alpha * logp_next)).sum(-1)
    y = batch.rewards + batch.discounts * (1 - batch.dones) * v_next
    y_c = batch.costs + batch.discounts * (1 - batch.dones) * (p_next * agent.qc_target(batch.next_obs)).sum(-1)
    a = batch.actions[:, None]
    q1_loss = 0.5 * ((agent.q1(batch.obs).gather(1, a).squeeze(1) - y) ** 2).mean()
    qc_all = agent.qc(batch.obs)
    cost_loss = 0.5 * ((qc_all.gather(1, a).squeeze(1) - y_c) ** 2).mean()
    p = torch.softmax(agent.policy(batch.obs), -1)
    logp = torch.log_softmax(agent.policy(batch.obs), -1)
    q_min = torch.min(agent.q1(batch.obs), agent.q2(batch.obs))
    policy_loss = (p * (alpha * logp - q_min + lam * qc_all)).sum(-1).mean()
    qc_est = (p * qc_all).sum(-1).mean()  # the policy's expected cost (SACDConfig.lambda_cost_estimate)
    lambda_loss = -lam * (qc_est - batch.etas.mean())  # each transition carries its own eta

lib = agent.losses(batch)
for name, mine in [("q1_loss", q1_loss), ("cost_loss", cost_loss), ("policy_loss", policy_loss), ("lambda_loss", lambda_loss)]:
    assert torch.allclose(lib[name].detach(), mine, atol=1e-6), name
    print(f"{name:12s} from scratch {mine.item():+.6f}   mergelab {lib[name].item():+.6f}")
ty, tyc = agent.targets(batch)
assert torch.allclose(ty, y, atol=1e-6) and torch.allclose(tyc, y_c, atol=1e-6)
""")

md(r"""
The multiplier's update direction, on that batch: $\partial J(\lambda)/\partial\lambda = -(\hat Q_c - \eta)$.
""")

code(r"""
lam_before = agent.lambda_
stats = agent.update(batch)
print(f"Q_c estimate {stats['qc_mean']:.4f} vs eta {eta}: lambda {lam_before:.5f} -> {stats['lambda']:.5f}")
assert (stats["lambda"] > lam_before) == (stats["qc_mean"] > eta)
""")

md(r"""
## 5. Training in the loop (Algorithm 2)

`mergelab.run.train` runs Algorithm 2: act, let the shield replace an unsafe decision (the MPC predicts
it, lesson 04), execute, **store the executed action**, update. SACD-λ-TM is the preset with the
constraint, the MPC shield and $n = 3$. A short live run (small networks under `MERGELAB_FAST`):
""")

code(r"""
steps = 600 if FAST else 5000
live = train(TrainConfig(algo="sacd-lag-tm", density="medium", risk=50, steps=steps, seed=1,
                         epoch_steps=200 if FAST else 1000, checkpoint_every=steps,
                         sacd={"hidden_sizes": (64, 64), "learning_starts": 200, "batch_size": 64} if FAST else {}),
             out=None, quiet=True)
for row in live.log:
    print({k: (round(row[k], 3) if isinstance(row[k], float) else row[k]) for k in ("env_steps", "episodes", "success", "crash", "cost", "lambda")})
""")

md(r"""
## 6. The committed run

The full run in `data/results/sacd-lag-tm/seed0/` (a neutral user, risk 50 %) was made with `mergelab train` (the command, commit,
date, wall time and core count are in `data/README.md` and its `config.json`). Its curves:
""")

code(r"""
config = json.loads((DATA / "config.json").read_text())
with open(DATA / "log.csv") as f:
    log = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
x = np.array([r["env_steps"] for r in log])
fig, axes = plt.subplots(2, 3, figsize=(13, 6), layout="constrained")
for ax, (key, label) in zip(axes.flat, [("return", "episode return"), ("cost", "episode cost"),
                                        ("success", "success rate"), ("crash", "crash rate"),
                                        ("lambda", "λ"), ("interventions", "shield interventions / episode")]):
    ax.plot(x, [r[key] for r in log])
    ax.set_title(label)
    ax.set_xlabel("environment steps")
twin = axes[1, 1].twinx()
twin.plot(x, [r["qc"] for r in log], ls="--", color="C1", label="Q_c estimate (right)")
twin.plot(x, [r["eta"] for r in log], ls=":", color="C2", label="η, mean over buffer (right)")
twin.legend(fontsize=8, loc="center right")
plt.show()
print("method:", config["method"], " steps:", int(x[-1]), " eta rule:", config["eta_rule"]["rule"], "risk", config["eta_rule"]["risk"])
""")

code(r"""
evals = {d: json.loads((DATA / f"eval_{d}.json").read_text()) for d in ("high", "medium", "low")}
print(f"{'density':8s} {'success %':>9s} {'collision':>9s} {'cost':>6s} {'time [s]':>8s} {'interv.':>7s}   (400 episodes, greedy)")
for d, e in evals.items():
    m = e["metrics"]
    print(f"{d:8s} {m['success_rate']:9.1f} {m['collision_rate']:9.3f} {m['average_cost']:6.3f} {m['average_time']:8.2f} {m['interventions_per_episode']:7.2f}")
print("paper, SACD-λ-TM medium: 99.5 % success, collision 0.005, cost 0.02, 11.46 s")
""")

md(r"""
The trained policy merging at each density (greedy, with its MPC shield):
""")

code(r"""
policy = load_policy_fn(DATA / "policy.pt")
for density in ["low", "medium", "high"]:
    env = ShieldWrapper(gym.make("mergelab/OnRampMerge-v0", render_mode="rgb_array", config={"density": density}), predictor="mpc")
    frames, summary = plots.record_episode(env, policy, seed=100_000)
    print(f"{density}: success={summary['success']}, time={summary['time']} s, cost={summary['cost']:.2f}")
    step = 3 if FAST else 1
    display(HTML(plots.episode_html(frames[::step], fps=10 // step, captions=plots.frame_captions(summary)[::step])))
""")

md(r"""
## 7. The multiplier against Lemma 1 and Theorem 2

The paper analyses *imperfect* dual ascent: $\lambda_{k+1} = \max(0, \lambda_k + \alpha_\lambda \hat g_k)$
where $\hat g_k$ is the gradient of the dual function computed with an imperfect (not fully
optimised) policy, with error $\epsilon$. Lemma 1 says the dual function still increases while
$\|\hat g\|$ is large compared with $\sqrt{2\epsilon/\mu}$; Theorem 2 that the iterates end in a
neighbourhood of the dual optimum of radius $\chi\sqrt{\epsilon/\mu}$. Lesson 01 showed this on a
tabular CMDP where $\lambda^*$ is known.

Read against the recorded run:
* the "gradient" here is $\hat Q_c - \eta$, the cost critic's estimate (averaged over replay states)
  minus the limit; it is an *estimate* of a quantity of a policy that itself changes every step,
  exactly the imperfect setting;
* Adam normalises that gradient, so $\lambda$ moves by about its learning rate ($10^{-4}$) per update
  whatever the size of the violation: the dual step is small and the trajectory is smooth, far from
  the oscillating regime of lesson 01;
* $\lambda^*$ is unknown here, so the theorem's neighbourhood cannot be drawn; what can be checked is
  its premise: $\lambda$ rises while $\hat Q_c > \eta$ and falls otherwise.
""")

code(r"""
lam = np.array([r["lambda"] for r in log])
gap = np.array([r["qc"] - r["eta"] for r in log])
dlam = np.diff(lam)
agree = np.mean(np.sign(dlam[1:]) == np.sign(gap[2:]))
fig, ax = plt.subplots(1, 2, figsize=(11, 3.2), layout="constrained")
ax[0].plot(x, lam); ax[0].set_title("λ"); ax[0].set_xlabel("environment steps")
ax[1].plot(x, gap); ax[1].axhline(0, color="k", lw=0.8); ax[1].set_title("Q_c estimate − η"); ax[1].set_xlabel("environment steps")
plt.show()
print(f"epochs where λ moved in the direction of sign(Q_c − η): {100 * agree:.0f} %")
print(f"λ: start {lam[0]:.3f}, end {lam[-1]:.3f}; largest change per epoch {np.abs(dlam).max():.3f}")
""")

md(r"""
What the record shows, read plainly:

* $\hat Q_c$ is the critic's discounted cost-to-go averaged over **replay** states, not the episode's
  expected cost $J_C$ from the start state that the CMDP constrains; comparing it with $\eta$ is the
  paper's approximation ($J^C_\pi = Q_c(s_t, a_t)$). Early on the buffer is full of the exploring
  policy's risky states, so $\hat Q_c - \eta$ is large (about 0.4) although the episodes' costs fall
  quickly; it shrinks only as low-cost transitions replace them.
* While $\hat Q_c > \eta$ the multiplier climbs at the pace Adam allows (about $10^{-4}$ per update,
  0.1 per 1000 steps), whatever the size of the violation. When $\hat Q_c$ crosses $\eta$ (late in the
  run) it turns and falls: the projected dual ascent of Lemma 1 reaching the region where the
  constraint binds. The run stops before $\lambda$ could settle, so the neighbourhood of Theorem 2 is
  not visible here; lesson 01 shows it where $\lambda^*$ is known.
* The evaluated average episode cost (0.009 at medium density) is far below $\eta \approx 0.05$ long
  before $\lambda$ turns: with the shield and the reward for merging, the constraint on episode cost
  is met with a wide margin, and the multiplier's trajectory reflects the critic's estimate more than
  the policy's real cost.

## Exercises
""")

md(r"""
### Exercise 1: the cost target

Given a batch with `costs = [0.2, 0.0]`, `discounts = [0.99, 0.99**3]`, `dones = [0, 1]` and
next-state expected cost values `vc_next = [0.5, 0.7]`, compute the cost-critic targets `y_c`.
""")

code(r"""
# your answer
costs_ = np.array([0.2, 0.0]); discounts_ = np.array([0.99, 0.99**3]); dones_ = np.array([0.0, 1.0]); vc_next = np.array([0.5, 0.7])
y_c_answer = costs_ + discounts_ * (1 - dones_) * vc_next
""")

code(r"""
# check
assert np.allclose(y_c_answer, [0.2 + 0.99 * 0.5, 0.0]), "the terminated window does not bootstrap"
print("Exercise 1: correct")
""")

md(r"""
### Exercise 2: which way does λ move?

For each pair (cost estimate, limit) say whether one step of the multiplier loss raises (`+1`) or
lowers (`-1`) λ, by running one update on an agent whose cost critic you set to a constant.
""")

code(r"""
def direction(qc_value, eta):
    cfg2 = get_preset("sacd-lag").sacd_config(hidden_sizes=(8, 8), lr_lambda=0.01)
    ag = SACD(45, 5, cfg2, seed=0)
    with torch.no_grad():
        for p_ in ag.qc.parameters():
            p_.zero_()
        ag.qc.body[-1].bias.fill_(qc_value)
    before = ag.lambda_
    ag.update(dataclasses.replace(batch, etas=torch.full_like(batch.etas, eta)))
    return int(np.sign(ag.lambda_ - before))

answers = {(0.10, 0.05): direction(0.10, 0.05), (0.02, 0.05): direction(0.02, 0.05)}
print(answers)
""")

code(r"""
# check
assert answers == {(0.10, 0.05): 1, (0.02, 0.05): -1}
print("Exercise 2: correct: λ rises while the cost estimate exceeds η")
""")

md(r"""
## Summary

* Discrete SAC needs no sampled actions: every expectation over actions is a sum over the categorical policy.
* The constraint enters through a cost critic trained on float costs and a multiplier driven by
  $\hat Q_c - \eta$, kept non-negative by projection.
* n-step targets sum $m \le n$ steps and bootstrap with $\gamma^m$, only when the episode did not terminate.
* SACD-λ-TM trains with the MPC shield in the loop and stores the executed action; the committed
  run's curves and 400-episode evaluations are in `data/`.

**Next:** lesson 06 puts the paper's baselines and ablations on the same harness.
""")


def solutions() -> str:
    return '''"""Solutions of lesson 05 (Lagrangian SACD). Run: python lessons/solutions/05_lagrangian_sacd.py"""

import numpy as np

# Exercise 1: y_c = c + gamma^m (1 - done) * sum_a pi(a|s') Q_c,targ(s', a)
costs = np.array([0.2, 0.0])
discounts = np.array([0.99, 0.99 ** 3])
dones = np.array([0.0, 1.0])
vc_next = np.array([0.5, 0.7])
y_c = costs + discounts * (1 - dones) * vc_next
assert np.allclose(y_c, [0.695, 0.0])

# Exercise 2: J(lambda) = -lambda (Q_c - eta); dJ/dlambda = -(Q_c - eta), so gradient descent
# raises lambda when Q_c > eta (+1) and lowers it when Q_c < eta (-1).
answers = {(0.10, 0.05): 1, (0.02, 0.05): -1}
print(y_c, answers)
'''


if __name__ == "__main__":
    write(OUT, (SOLUTIONS, solutions()))
