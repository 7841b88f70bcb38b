"""Solutions to the exercises of lesson 06 (baselines and ablations).

Run: .venv/bin/python lessons/solutions/06_baselines_and_ablations.py  (it checks itself).
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from mergelab.run import paper_results as paper
from mergelab.run import sweep as S
from mergelab.agents import get_preset
from mergelab.sim.shield import wilson_interval

# Exercise 1: each ablation differs from the method the paper compares it with in one part.
removes = {"sacd": "constraint", "sacd-lag": "shield", "sacd-lag-m": "n-step", "sacd-lag-simple": "mpc-prediction"}

# Exercise 2: half-width of the 95 % t-interval of five seeds' mean, t_{0.975,4} s / sqrt(5).
costs_5 = np.array([0.021, 0.034, 0.018, 0.027, 0.040])
half_width = stats.t.ppf(0.975, len(costs_5) - 1) * costs_5.std(ddof=1) / np.sqrt(len(costs_5))


# Exercise 3: Table IV, medium density, five seeds x 400 episodes pooled; Wilson intervals.
def interval(method):
    k = round(paper.paper_value(method, "collision_rate", "medium") * 2000)
    return wilson_interval(k, 2000)


ours_lo, ours_hi = interval("sacd-lag-tm")
distinguishable = {m for m in ("dueling-dqn", "sacd", "ppo") if interval(m)[0] > ours_hi or interval(m)[1] < ours_lo}
# = {"ppo"}: 36 / 2000 collisions, interval [0.013, 0.025], against SACD-λ-TM's 10 / 2000, [0.0027, 0.0092].

# Exercise 4: the paper's sweep, 7 methods x 5 seeds = 35 runs.
paper_sweep = ["sweep", "--algos", "dueling-dqn,sacd,ppo,sacd-lag,sacd-lag-m,sacd-lag-tm,sacd-lag-simple",
               "--seeds", "0-4", "--steps", "500000", "--density", "medium", "--out", "runs/paper", "--jobs", "4"]


if __name__ == "__main__":
    partner = {"sacd": "sacd-lag", "sacd-lag": "sacd-lag-m", "sacd-lag-m": "sacd-lag-tm",
               "sacd-lag-simple": "sacd-lag-tm"}
    for name, part in removes.items():
        p, q = get_preset(name), get_preset(partner[name])
        differs = {"constraint": p.constrained != q.constrained, "shield": (p.shield is None) != (q.shield is None),
                   "n-step": p.n_step != q.n_step,
                   "mpc-prediction": None not in (p.shield, q.shield) and p.shield != q.shield}
        assert [k for k, v in differs.items() if v] == [part]
    m, lo, hi, _ = S.t_interval(costs_5[:, None])
    assert abs(half_width - (hi[0] - m[0])) < 1e-9
    assert distinguishable == {"ppo"}
    from mergelab.ui.cli import build_parser

    args = build_parser().parse_args(paper_sweep)
    cfg = S.SweepConfig(algos=args.algos, seeds=args.seeds, steps=args.steps, out=args.out, density=args.density,
                        jobs=args.jobs)
    assert len(cfg.runs()) == 35
    print("lesson 06 solutions: all correct")
