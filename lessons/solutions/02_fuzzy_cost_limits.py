"""Solutions to the exercises of lesson 02 (fuzzy cost limits).

Run: .venv/bin/python lessons/solutions/02_fuzzy_cost_limits.py  (it checks itself).
"""

from __future__ import annotations

import numpy as np

from mergelab.core import fuzzy
from mergelab.core.fuzzy import FuzzyCostLimit

# Exercise 1: firing strengths by hand for risk 60 %, density 0.75.
# risk 60 -> conservative 0, neutral (75-60)/25 = 0.6, aggressive (60-50)/20 = 0.5
# density 0.75 -> low 0, medium 1, high 0
# large  = max(min(neutral, low), min(aggressive, medium), min(aggressive, low)) = max(0, 0.5, 0) = 0.5
# medium = max(min(conservative, low), min(neutral, medium), min(aggressive, high)) = max(0, 0.6, 0) = 0.6
strength_large = 0.5
strength_medium = 0.6

# Exercise 2: eta <= 0.03 for a neutral user (50 %) at density 0.95, changing one set only.
# At 0.95 "high" fires at 0.75 (neutral+high -> small) and "medium" at 0.25 (neutral+medium -> medium);
# the medium output set pulls the centroid up. Ending the medium-density set at 0.9 leaves only "small".
tighter = fuzzy.DEFAULT.with_set("density", "medium", "trap", (0.5, 0.7, 0.8, 0.9))

# Exercise 3: densities where eta rises with density for an aggressive user (90 %).
grid_rho = np.linspace(0.5, 1.0, 501)
eta_line = fuzzy.cost_limit(grid_rho, 90.0)
rising = grid_rho[1:][np.diff(eta_line) > 1e-12]
wiggle = (float(rising.min()), float(rising.max()))


if __name__ == "__main__":
    s = fuzzy.firing_strengths(0.75, 60)
    assert abs(strength_large - s["large"]) < 1e-9 and abs(strength_medium - s["medium"]) < 1e-9
    assert isinstance(tighter, FuzzyCostLimit) and dict(tighter.rules) == dict(fuzzy.TABLE_I)
    assert tighter.cost_limit(0.95, 50) <= 0.03 and abs(tighter.cost_limit(0.57, 45) - 0.0595) <= 2e-4
    assert 0.59 <= wiggle[0] < wiggle[1] <= 0.71
    print(f"exercise 1: large {strength_large}, medium {strength_medium}")
    print(f"exercise 2: eta(0.95, 50 %) = {tighter.cost_limit(0.95, 50):.4f}")
    print(f"exercise 3: eta rises with density on {wiggle}")
