"""Solutions of lesson 07 (the risk dial). Run: python lessons/solutions/07_human_aligned_merging.py"""

from pathlib import Path

from mergelab.core import fuzzy
from mergelab.ui.widgets.risk import choose_policy

# Exercise 1
eta_30 = float(fuzzy.cost_limit(0.85, 30))
stricter = eta_30 < float(fuzzy.cost_limit(0.85, 50))
print("eta(0.85, 30 %) =", round(eta_30, 4), "stricter than neutral:", stricter)

# Exercise 2: the nearest per-level risk to 65 % is 50 %
per_level = {10: Path("data/risk/conservative/policy.pt"), 50: Path("data/results/sacd-lag-tm/seed0/policy.pt"),
             90: Path("data/risk/aggressive/policy.pt")}
chosen, how = choose_policy(65, conditioned=None, per_level=per_level)
assert chosen == per_level[50]
print(how)
