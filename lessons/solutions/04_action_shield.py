"""Solutions to the exercises of lesson 04 (the action shield).

Run: .venv/bin/python lessons/solutions/04_action_shield.py  (it checks itself).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import mergelab  # noqa: F401  (registers the env)
from mergelab.core import actions as A
from mergelab.agents.policies import random_policy
from mergelab.sim.shield import ActionShield, check_theorem1, situation_3, target_lane_x, wilson_interval
from mergelab.ui.widgets.shield import stage

# Exercise 1: situation 3 by hand. Sigma steps ahead (0.5 s) the main-lane vehicles are at
# 700 + 10 = 710, 726 + 9.5 = 735.5 and 760 + 12.5 = 772.5 m; the nearest to 731 m is 735.5 m,
# 4.5 m away, within d_x = 5 m: IDLE is replaced by SLOWER.
x_obj = 726 + 5 * 19 * 0.1
fires_3 = abs(731 - x_obj) <= 5.0

# Exercise 2: after 0.5 s the simple predictor has the ego at 720 + 25 * 0.5 = 732.5 m (it jumps to
# v + 5 m/s), the MPC at about 730.4 m (it accelerates within 0.5 g). The vehicle is at 720 + gap + 10 m,
# so simple fires for gap <= 7.5 m and the MPC for gap <= 5.4 m: any gap in between.
gap = 6.5


# Exercise 3: states where the proof's assumption holds but the claim fails, and the Wilson interval.
def assumption_not_claim_count(result) -> int:
    return sum(s.c_safe < s.c_raw and not s.q_safe_mean < s.q_raw_mean for s in result.states)


def my_wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    p_hat = k / n
    centre = (p_hat + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p_hat * (1 - p_hat) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return centre - half, centre + half


if __name__ == "__main__":
    o = {"x0": np.array([700.0, 726.0, 760.0]), "vx": np.array([20.0, 19.0, 25.0]), "y0": np.zeros(3)}
    tx = target_lane_x(o)
    assert abs(x_obj - tx[np.argmin(np.abs(tx - 731.0))]) < 1e-9
    assert fires_3 == situation_3(A.IDLE, False, 731.0, tx) is True

    env = gym.make("mergelab/OnRampMerge-v0")
    scene = dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(720.0 + gap, 20.0)])
    assert ActionShield("simple").check(stage(env, **scene), A.FASTER)[1] == 3
    assert ActionShield("mpc").check(stage(env, **scene), A.FASTER)[1] is None

    def make_env():
        return gym.make("mergelab/OnRampMerge-v0", config={"density": "medium"})

    result = check_theorem1(make_env, random_policy, n_states=6, n_rollouts=3, gamma=0.99, seed=0)
    expected = sum(r["c_raw"] > r["c_safe"] and not r["holds"] for r in result.rows())
    assert assumption_not_claim_count(result) == expected
    assert np.allclose(my_wilson(result.n_lower, result.n_states), wilson_interval(result.n_lower, result.n_states),
                       atol=1e-3)
    print(f"exercise 1: x_obj = {x_obj}, situation 3 fires: {fires_3}")
    print(f"exercise 2: gap = {gap} m")
    print(f"exercise 3: {assumption_not_claim_count(result)} state(s); interval "
          f"{np.round(my_wilson(result.n_lower, result.n_states), 3)}")
