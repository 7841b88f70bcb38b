"""Write lessons/06_baselines_and_ablations.ipynb (without outputs).

Run from the repository root:  .venv/bin/python lessons/_build/build_06.py
The notebook is generated so that it can be regenerated after edits; change
this script, not the notebook.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

OUT = Path(__file__).resolve().parents[1] / "06_baselines_and_ablations.ipynb"

cells: list = []


def md(text: str) -> None:
    cells.append(new_markdown_cell(text.strip("\n")))


def code(text: str) -> None:
    cells.append(new_code_cell(text.strip("\n")))


md(r"""
# Lesson 06: Baselines and ablations on one harness

**After this lesson you can**
- say what each of the paper's baselines is, why it is there, and what each ablation removes
  (the constraint, the shield, the $n$-step targets, the MPC prediction);
- run a seed sweep (`mergelab sweep`) on your machine or on a Ray cluster, resume it, and find
  the runs that failed;
- turn a sweep into the paper's table (`mergelab table`) and figures (`mergelab plot`), with a
  95 % interval over seeds that you can compute by hand;
- read the paper's Tables IV–VI critically: what five seeds and 400 episodes can and cannot resolve.

**Where this sits in the paper:** §VI "Implementation Details" (baselines, evaluation metrics),
§VII-A "Comparative Study" (Tables IV and V, the training-curve figure, the cost histogram) and
§VII-B "Ablation Study" (Table VI, the motion-prediction figure). It uses every earlier lesson:
the scenario (01), the fuzzy cost limit (02), the MPC (03), the shield (04) and the Lagrangian
SACD (05).
""")

code(r"""
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, Markdown, display
from scipy import stats

import mergelab
from mergelab.run import paper_results as paper
from mergelab.ui.plots import results as PR
from mergelab.run import sweep as S
from mergelab.sim.shield import wilson_interval
from mergelab.run.train import METHODS

FAST = bool(os.environ.get("MERGELAB_FAST"))
# the live sweep: 2 methods x 1 seed x 200 steps under MERGELAB_FAST (about 30 s on 2 busy cores);
# without it 2 methods x 3 seeds x 20 000 steps (about 10 minutes on 2 cores)
LIVE = dict(algos=["sacd", "sacd-lag-tm"], seeds=[0] if FAST else [0, 1, 2], steps=200 if FAST else 20_000)
EVAL_EPISODES = 5 if FAST else 100
DATA = Path(mergelab.__file__).resolve().parents[1] / "data"
""")

md(r"""
## 1. The methods and what each one tests

Every method below is trained by the same loop, on the same environment and wrappers, logged to
the same `log.csv` columns and evaluated by the same `mergelab.run.evaluate` over the same episode
seeds. Only then does a table compare like with like.
""")

code(r"""
rows = ["| name | label | shield | description |", "|---|---|---|---|"]
for m in METHODS.values():
    rows.append(f"| `{m.name}` | {m.label} | {m.shield or '—'} | {m.description} |")
rows.append("| `lattice` | Lattice | — | Frenet lattice planner (Werling et al. 2010) tracked by the MPC, no "
            "learning (`mergelab evaluate --agent lattice`) |")
display(Markdown("\n".join(rows)))
""")

md(r"""
**The baselines** (paper Table IV, V):

| method | what it is | why it is in the comparison |
|---|---|---|
| Dueling DQN | value-based: $Q(s,a) = V(s) + A(s,a) - \frac{1}{|\mathcal A|}\sum_{a'} A(s,a')$, $\epsilon$-greedy, target network; trained on $r - c$ | the standard discrete-action deep RL method; with five actions of similar value the separate $V$ stream is its selling point |
| PPO | on-policy actor-critic with the clipped surrogate $\min(\rho_t \hat A_t,\ \mathrm{clip}(\rho_t, 1\pm\epsilon)\hat A_t)$; Stable-Baselines3's implementation, trained on $r - c$ | the most used policy-gradient method; tests whether off-policy SAC matters |
| SACD | SAC-Discrete on $r - c$, no constraint, no shield | the parent of the paper's method: everything added later is measured against it |
| Lattice | sample end offsets, times and speeds; quintic lateral, quartic longitudinal polynomials; reject infeasible or colliding candidates; pick the cheapest | a classical planner: does learning beat search, and at what cost per decision? |

"Trained on $r - c$" is the unconstrained way to care about cost: one fixed trade-off, $\lambda \equiv 1$.

**The ablations** (paper Table VI and the motion-prediction figure) each remove one part of
SACD-λ-TM:

| method | constraint $J_C \le \eta$ | shield | $n$ | compared with | isolates |
|---|---|---|---|---|---|
| SACD | no ($r-c$) | no | 1 | SACD-λ | the constraint |
| SACD-λ | yes | no | 1 | SACD-λ-M | the shield |
| SACD-λ-M | yes | MPC | 1 | SACD-λ-TM | the $n$-step targets |
| SACD-λ-TM | yes | MPC | 3 | | nothing: the paper's method |
| SACD-λ-Simple | yes | simple | 3 | SACD-λ-TM | the MPC prediction inside the shield |

The ablations form a chain: each differs from the method it is compared with in exactly one part.
(SACD-λ against SACD-λ-TM directly would change two things, the shield and $n$.)

> **Paper note (the table numbers).** The issue and SPEC speak of "Tables II–V"; counted in the
> order the paper's LaTeX places its captions (fuzzy rules, glossary, hyperparameters first), the
> results are Tables **IV** (RL baselines), **V** (Lattice) and **VI** (ablations). `mergelab.run.paper_results`
> keeps both the number and the LaTeX label.

> **Paper note (what the authors' code did).** Its PPO ignored the shield and it has no Lattice
> planner at all, so the paper's PPO and Lattice rows cannot be reproduced from it. SACD-λ-Simple
> appears only in a training-curve figure, never in a table: our table has no paper row for it.
> SACD-λ-Simple here uses $n = 3$, so that only the predictor differs from SACD-λ-TM.

> **Paper note (one seed or five?).** The paper trains five seeds but does not say whether a table
> cell is one policy or a mean. The numbers answer it: 0.003 × 400 = 1.2 collisions and
> 94.3 % × 400 = 377.2 successes are not counts of 400 episodes, and the text speaks of "the average
> number of collisions ... 1.2, 2, and 2". So a cell is a mean over the five seeds' 400-episode
> evaluations. The paper gives no spread; we give mean ± standard deviation over seeds.
""")

md(r"""
## 2. The 95 % interval over seeds, from scratch

The paper's curves show "the average value and ... the confidence interval of 95 % over five runs".
With $n$ seeds giving values $x_1..x_n$ at one point of training, the Student-$t$ interval of the mean is

$$\bar x \pm t_{0.975,\,n-1}\,\frac{s}{\sqrt n}, \qquad s^2 = \frac{1}{n-1}\sum_i (x_i - \bar x)^2 .$$

With five seeds $t_{0.975,4} = 2.78$: the band is almost three standard errors wide. (A bootstrap
interval from five values is narrower than it should be, which is why mergelab uses $t$.)
""")

code(r"""
def my_t_interval(x, confidence=0.95):
    x = np.asarray(x, dtype=float)
    n = len(x)
    half = stats.t.ppf((1 + confidence) / 2, n - 1) * x.std(ddof=1) / np.sqrt(n)
    return x.mean(), x.mean() - half, x.mean() + half


seeds_returns = np.array([12.1, 9.8, 14.0, 11.2, 10.5])  # five seeds' average reward at one log row
mine = my_t_interval(seeds_returns)
mean, lo, hi, n = S.t_interval(seeds_returns[:, None])  # seeds along axis 0, log rows along axis 1
assert np.allclose(mine, (mean[0], lo[0], hi[0]))
print(f"mean {mine[0]:.2f}, 95 % interval [{mine[1]:.2f}, {mine[2]:.2f}] (t = {stats.t.ppf(0.975, 4):.3f})")
""")

md(r"""
## 3. A sweep: one process per run

A sweep trains every (method, seed) pair. `mergelab sweep` runs each as **its own process**,
`mergelab train ... --threads 1`, in `OUT/<method>/seed<k>/`. Processes, not threads, because a
run that crashes, diverges or is killed then takes nothing else with it, and each run is exactly
the one you would start by hand. The core of a local sweep is a dozen lines of standard library:
""")

code(r"""
def my_sweep(commands, jobs=2):
    # run every command as its own process, `jobs` at once; return the exit codes in order
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(lambda cmd: subprocess.run(cmd, capture_output=True).returncode, commands))


codes = my_sweep([[sys.executable, "-c", "print('run 0')"],
                  [sys.executable, "-c", "raise SystemExit(3)"],  # a run that dies
                  [sys.executable, "-c", "print('run 2')"]])
print(codes)
assert codes == [0, 3, 0]  # the others finished anyway
""")

md(r"""
`mergelab.run.sweep.run_sweep` adds what a long sweep needs:

- **failures reported, not fatal:** each run's exit code and the last 20 lines of its stderr go to
  `OUT/sweep.json` (rewritten atomically as runs end) and to the screen; the full stderr stays in
  `OUT/<method>/seed<k>/train.err`;
- **resuming:** a run is finished when its `policy.pt` and the sweep's marker `done.json` exist and the
  marker's steps reach `--steps`. Running the same command again skips finished runs and continues the
  ones with a `checkpoint.pt` with `mergelab train --resume` (training resumes exactly, lesson 05).
  Raising `--steps` later extends every run;
- **a progress bar over runs**, and `--jobs` (default: the number of cores, one torch thread each);
- arguments after `--` go to every run; `--for METHOD 'ARGS'` adds some for one method only, since the
  methods take different `--config` keys (PPO has `n_steps`, SACD has `learning_starts`); the `--config`
  lists are merged.

```bash
# the paper's comparison and ablation: 7 methods x 5 seeds x 0.5 M steps, trained at medium density
mergelab sweep --algos dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple \
    --seeds 0-4 --steps 500000 --density medium --out runs/paper -- --epoch-steps 5000
# interrupted? the same command again resumes it
mergelab table runs/paper --episodes 400 --agents lattice    # table.md / .csv / .json
mergelab plot runs/paper --smooth 5                           # training_curves.png, cost_histogram.png
```

**On a Ray cluster.** 35 runs of 0.5 M steps outgrow a laptop. `--backend ray` submits the same run
function, `mergelab.run.sweep.execute_run`, as Ray tasks of one CPU each (`pip install 'mergelab[ray]'`):

```bash
ray start --head --port 6379                              # on the head node
ray start --address HEAD_IP:6379                          # on every other node
mergelab sweep --backend ray --address HEAD_IP:6379 --algos ... --seeds 0-4 --steps 500000 --out /shared/runs/paper
```

Every node needs mergelab installed, and `--out` must be a directory every node sees at the same path
(NFS or similar): each task writes its run directory there, and the driver reads the markers from it.
Without `--address`, Ray starts a local instance, which is useful for trying the backend out.
The local backend needs nothing but the standard library.

Here is the exact command each run executes:
""")

code(r"""
spec = S.SweepConfig(algos=["sacd-lag-tm"], seeds=[3], steps=500_000, out="runs/paper",
                     extra=["--epoch-steps", "5000"]).runs()[0]
print(" ".join(S.train_command(spec, resume=False)[1:]))
print(" ".join(S.train_command(spec, resume=True)[1:]))
""")

md(r"""
## 4. A small sweep, live

Two methods, SACD (no constraint, no shield) and SACD-λ-TM (the paper's), trained for a few hundred
steps with small networks. That is far too little to learn to merge (the paper trains 0.5 M steps):
the point is the machinery, and what the numbers look like before learning.
""")

code(r"""
live_dir = Path(tempfile.mkdtemp(prefix="mergelab_lesson06_"))
small = ["--config", "hidden_sizes=16,16", "batch_size=16", "learning_starts=50"] if FAST else []
live = S.SweepConfig(**LIVE, out=live_dir, extra=["--epoch-steps", "50" if FAST else "1000", *small])
result = S.run_sweep(live, progress=True)
for name, rec in result.records.items():
    print(f"{name:22s} {rec['status']:9s} exit code {rec['returncode']}  {rec['wall_time_s']:5.1f} s  ({rec['action']})")
assert not result.failed
""")

md(r"""
Run it again: nothing is trained twice.
""")

code(r"""
again = S.run_sweep(live, progress=False)
assert all(r["action"] == "skipped" and r["launches"] == 1 for r in again.records.values())
print({name: r["action"] for name, r in again.records.items()})
""")

md(r"""
Now the table: every run evaluated at high, medium and low density (the same episode seeds for every
run; the paper uses 400 episodes, we use a handful here), the four metrics averaged over seeds, with
the paper's numbers beside them.
""")

code(r"""
live_runs = S.discover_runs(live_dir)
live_reports = S.evaluate_runs(live_runs, paper.DENSITIES, episodes=EVAL_EPISODES, jobs=1, progress=False)
live_table = S.results_table(live_runs, live_reports)
S.write_table(live_dir, live_table)
display(Markdown(S.table_markdown(live_table)))
""")

code(r"""
curves = S.training_curves(live_runs)
fig, axes = plt.subplots(1, 4, figsize=(17, 3.4))
PR.plot_training_curves(curves, axes=axes[:3])
PR.plot_cost_histogram(S.episode_costs(live_runs, live_reports, "medium"),
                       {r.method: r.label for r in live_runs}, ax=axes[3], density_name="medium")
display(fig)
plt.close(fig)
""")

md(r"""
## 5. Full runs from `data/`, beside the paper

Lessons train only small budgets live; full results are made by `mergelab sweep` / `table` / `plot`
and committed to `data/` with their command, commit, date, wall time and core count (SPEC §8).
The cell below shows every sweep it finds there.
""")

code(r"""
full_dirs = sorted({p.parent for p in DATA.rglob("sweep.json")} | {p.parent for p in DATA.rglob("table.json")})
full_dirs = [d for d in full_dirs if S.discover_runs(d)]
if not full_dirs:
    print(f"No full sweep in {DATA} yet (no sweep.json / table.json with runs under it).\n"
          "The table and curves above are the live mini-sweep's; the paper's numbers stand beside them.")
for d in full_dirs:
    runs = S.discover_runs(d)
    reports = S.load_evaluations(runs)  # cached evaluations only: 400 episodes per density are not re-run here
    print(f"{d.relative_to(DATA.parent)}: {len(runs)} runs, {len(reports)} evaluations")
    if reports:
        display(Markdown(S.table_markdown(S.results_table(runs, reports))))
    if (d / "training_curves.png").exists():
        display(Image(filename=str(d / "training_curves.png")))
    else:
        fig = PR.plot_training_curves(S.training_curves(runs, smooth=5))
        display(fig)
        plt.close(fig)
""")

md(r"""
**Reading our numbers beside the paper's, honestly.**

- *Budget.* The live runs have seen a few hundred decisions, a few dozen episodes, mostly random
  warm-up actions: their success rate is near zero and their cost high. Nothing here says anything
  about the methods; it shows the pipeline. Only full sweeps in `data/` (0.5 M steps, five seeds,
  400 episodes) can be set against the paper.
- *Not the same environment.* mergelab follows SPEC, which departs from the authors' code where that
  code was wrong: the observation has an ego row (theirs could not see its own speed), costs are stored as
  floats (their buffer cast them to integers, so every shaping cost was 0), $n$-step targets use
  $\gamma^n$, the shield uses the predictor the paper describes, the spacing is $d_s + v/\rho$. Numbers that
  differ from the paper's can be right.
- *What 400 episodes resolve.* The paper's collision rates are 0.003–0.018, i.e. 1 to 7 collisions per
  400 episodes. A Wilson 95 % interval for 2 / 400 is [0.0014, 0.018] — as wide as the whole range of the
  paper's Table IV. Differences such as 0.003 vs 0.005 are 1.2 vs 2 collisions and tell the methods
  apart by nothing. Success rates of 99.0 vs 99.5 % are the same story.
- *What five seeds resolve.* Mean ± std over seeds is what we print; the paper prints means only. With
  five seeds the 95 % band is $\pm 2.78\, s / \sqrt 5 \approx \pm 1.24\, s$: two methods whose seeds
  spread as much as their difference are not distinguished.
""")

code(r"""
lo, hi = wilson_interval(2, 400)
print(f"2 collisions in 400 episodes: rate 0.005, 95 % Wilson interval [{lo:.4f}, {hi:.4f}]")
for method in ("dueling-dqn", "sacd", "ppo", "sacd-lag-tm"):
    rate = paper.paper_value(method, "collision_rate", "medium")
    print(f"{paper.paper_row(method).label:18s} medium collision rate {rate:.3f} = {rate * 400:4.1f} of 400 episodes")
""")

md(r"""
## 6. Exercises

### Exercise 1: what does each ablation isolate?
For each ablation, name the one component in which it differs from the method the paper compares it with
(the table of §1), as one of `"constraint"`, `"shield"`, `"n-step"`, `"mpc-prediction"`. The check reads
the presets themselves (`mergelab.agents.get_preset`), not the table.
""")

code(r"""
removes = {"sacd": "constraint", "sacd-lag": "shield", "sacd-lag-m": "n-step", "sacd-lag-simple": "mpc-prediction"}
""")

code(r"""
from mergelab.agents import get_preset

partner = {"sacd": "sacd-lag", "sacd-lag": "sacd-lag-m", "sacd-lag-m": "sacd-lag-tm", "sacd-lag-simple": "sacd-lag-tm"}
assert set(removes) == set(partner), f"give an answer for each of {sorted(partner)}"
for name, part in removes.items():
    p, q = get_preset(name), get_preset(partner[name])
    differs = {"constraint": p.constrained != q.constrained, "shield": (p.shield is None) != (q.shield is None),
               "n-step": p.n_step != q.n_step,
               "mpc-prediction": None not in (p.shield, q.shield) and p.shield != q.shield}
    assert [k for k, v in differs.items() if v] == [part], \
        f"{name} vs {partner[name]} differ in {[k for k, v in differs.items() if v]}, not {part!r}"
print("Exercise 1: correct")
""")

md(r"""
### Exercise 2: an interval by hand
Five seeds of SACD-λ-TM reach these average costs at the end of training:
`[0.021, 0.034, 0.018, 0.027, 0.040]`. Compute the half-width of the 95 % $t$-interval of their mean,
without `mergelab` (numpy and `scipy.stats.t.ppf` are fine).
""")

code(r"""
costs_5 = np.array([0.021, 0.034, 0.018, 0.027, 0.040])
half_width = stats.t.ppf(0.975, len(costs_5) - 1) * costs_5.std(ddof=1) / np.sqrt(len(costs_5))
""")

code(r"""
m_, lo_, hi_, _ = S.t_interval(costs_5[:, None])
assert abs(half_width - (hi_[0] - m_[0])) < 1e-9, f"half_width={half_width}, expected {hi_[0] - m_[0]}"
print(f"Exercise 2: correct, {m_[0]:.4f} ± {half_width:.4f}")
""")

md(r"""
### Exercise 3: which collision rates differ?
Pool each method's five seeds of Table IV at **medium** density into $5 \times 400 = 2000$ episodes
(a cell is a mean over seeds, so rate × 2000 is a count). Using `wilson_interval(k, n)`, find the set of
baselines (`"dueling-dqn"`, `"sacd"`, `"ppo"`) whose 95 % interval does **not** overlap SACD-λ-TM's.
(Pooling ignores the spread between seeds, so this is generous to the paper; non-overlap of two
intervals is in turn a strict test.)
""")

code(r"""
def interval(method):
    k = round(paper.paper_value(method, "collision_rate", "medium") * 2000)
    return wilson_interval(k, 2000)


ours_lo, ours_hi = interval("sacd-lag-tm")
distinguishable = {m for m in ("dueling-dqn", "sacd", "ppo") if interval(m)[0] > ours_hi or interval(m)[1] < ours_lo}
print({m: tuple(round(v, 4) for v in interval(m)) for m in ("dueling-dqn", "sacd", "ppo", "sacd-lag-tm")})
""")

code(r"""
def _disjoint(a, b):
    return a[1] < b[0] or b[1] < a[0]


expected = {m for m in ("dueling-dqn", "sacd", "ppo")
            if _disjoint(wilson_interval(round(paper.paper_value(m, "collision_rate", "medium") * 2000), 2000),
                         wilson_interval(10, 2000))}
assert distinguishable == expected, f"got {distinguishable}, expected {expected}"
print(f"Exercise 3: correct. Only {sorted(expected)} differ(s) from SACD-λ-TM at medium density; "
      "the others' collision rates are within noise of it.")
""")

md(r"""
### Exercise 4: the paper's sweep as a command
Write the `mergelab` argument list (without the leading `mergelab`) that trains the paper's whole
comparison and ablation: the seven trainable methods of Tables IV and VI and the motion-prediction
figure, five seeds, 0.5 M steps, at medium density, into `runs/paper`, with 4 runs at once.
""")

code(r"""
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]
""")

code(r"""
from mergelab.ui.cli import build_parser

args = build_parser().parse_args(paper_sweep)
assert args.command == "sweep"
cfg = S.SweepConfig(algos=args.algos, seeds=args.seeds, steps=args.steps, out=args.out, density=args.density,
                    jobs=args.jobs, extra=args.extra)
want = set(paper.paper_methods()) - {"lattice"} | {"sacd-lag-simple"}
assert set(cfg.algos) == want, f"methods {sorted(cfg.algos)}, expected {sorted(want)}"
assert cfg.seeds == [0, 1, 2, 3, 4] and cfg.steps == 500_000 and cfg.density == "medium" and cfg.jobs == 4
assert len(cfg.runs()) == 35
print("Exercise 4: correct, 35 runs")
""")

md(r"""
## 7. Summary

- Every method, baseline or ablation, runs through one harness: same environment, wrappers, training
  loop, `log.csv`, `policy.pt` and evaluation. Dueling DQN, PPO and SACD learn from $r - c$; the SACD-λ
  family constrains $J_C \le \eta$; the ablations remove, one at a time, the constraint, the shield, the
  $n$-step targets and the MPC prediction; Lattice plans without learning.
- `mergelab sweep` runs each (method, seed) as its own `mergelab train --threads 1` process, locally with
  the standard library or as Ray tasks on a cluster; failures are reported in `sweep.json`, finished runs
  are skipped, interrupted ones resumed.
- `mergelab table` evaluates every run (cached as `eval_<density>.json`) and prints the paper's layout,
  mean ± std over seeds, the paper's numbers beside ours; `mergelab plot` draws the training curves with
  a Student-$t$ 95 % interval over seeds and the per-episode cost histogram.
- The paper's cells are means over five seeds without spread; at 400 episodes, collision rates of a few
  per mille are within noise of each other. Compare methods by their intervals, not by their means.
""")


def main() -> None:
    nb = new_notebook(cells=cells, metadata={
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    })
    nbformat.validate(nb)
    nbformat.write(nb, OUT)
    print(f"wrote {OUT} ({len(cells)} cells)")


if __name__ == "__main__":
    main()
