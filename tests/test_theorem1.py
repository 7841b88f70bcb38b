"""Theorem 1 checked by Monte Carlo (SPEC §5): interval, branching from a state, the estimates."""

import math

import gymnasium as gym
import numpy as np
import pytest

import mergelab  # noqa: F401  (registers the env)
from mergelab.core import actions as A
from mergelab.agents.policies import random_policy
from mergelab.core.intervals import wilson_interval
from mergelab.sim.shield import ShieldWrapper
from mergestudy.studies.theorem1 import check_theorem1


def make(**config):
    return gym.make("mergelab/OnRampMerge-v0", config=config)


def test_wilson_interval_known_values_and_bad_input():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(10, 10)[1] == 1.0
    with pytest.raises(ValueError, match="n=0"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="successes=11"):
        wilson_interval(11, 10)


@pytest.mark.parametrize("config", [{}, {"controller": "mpc", "predictor": "mpc"}])
def test_same_seed_and_raw_actions_reach_the_same_state(config):
    """What replaying relies on: a fresh shielded env is a deterministic function of seed and actions."""
    def trajectory():
        env = ShieldWrapper(make(**config), predictor="mpc")
        env.reset(seed=11)
        pol, out, done = random_policy(5), [], False
        while not done and len(out) < 12:
            _, _, te, tr, info = env.step(pol(env.unwrapped))
            out.append((*env.unwrapped.vehicle.position, env.unwrapped.vehicle.speed, info["shield"]["executed"],
                        info["cost"]))
            done = te or tr
        return np.array(out)

    a, b = trajectory(), trajectory()
    np.testing.assert_array_equal(a, b)


def test_copy_and_replay_branches_give_the_same_estimates():
    # Copying needs an env without any MPC: highway-env's PID drives the ego, simple predictors everywhere.
    def no_mpc():
        return make(controller="highway", predictor="simple")

    kw = dict(n_states=2, n_rollouts=2, gamma=0.99, seed=3, predictor="simple")
    copied = check_theorem1(no_mpc, random_policy, branch="copy", **kw)
    replayed = check_theorem1(no_mpc, random_policy, branch="replay", **kw)
    assert copied.rows() == replayed.rows()


def test_check_theorem1_estimates_and_fraction():
    res = check_theorem1(make, random_policy, n_states=4, n_rollouts=2, gamma=0.95, seed=0, predictor="mpc")
    assert res.n_states == 4
    assert res.n_lower + res.n_equal + res.n_higher == 4
    assert res.fraction == res.n_lower / 4
    assert res.ci[0] <= res.fraction <= res.ci[1]
    assert res.ci == wilson_interval(res.n_lower, 4)
    assert res.settings["gamma"] == 0.95 and res.settings["predictor"] == "mpc"
    for s in res.states:
        assert s.situation in (1, 2, 3) and s.raw != s.safe
        assert len(s.q_raw) == len(s.q_safe) == 2
        # costs are >= 0, so Q_c is at least the immediate cost, at most (1 + 0.5 + 0.5) / (1 - gamma)
        assert np.all(s.q_raw >= s.c_raw - 1e-12) and np.all(s.q_safe >= s.c_safe - 1e-12)
        assert np.all(s.q_raw <= 2.0 / (1 - 0.95))
        if s.situation == 2:  # RIGHT while merged pays c_u = 0.5 at once
            assert s.raw == A.RIGHT and s.safe == A.IDLE and s.c_raw >= 0.5
        row = s.as_row()
        assert row["holds"] == (row["Qc_safe"] < row["Qc_raw"])
        assert math.isfinite(row["diff_se"])
    assert res.immediate_fraction == np.mean([s.c_safe < s.c_raw for s in res.states])


def test_check_theorem1_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n_states=0"):
        check_theorem1(make, random_policy, n_states=0)
    with pytest.raises(ValueError, match="gamma=1.5"):
        check_theorem1(make, random_policy, gamma=1.5)
    with pytest.raises(ValueError, match="branch='fork'"):
        check_theorem1(make, random_policy, branch="fork")
    with pytest.raises(ValueError, match="never intervened"):
        check_theorem1(make, lambda seed: (lambda env: A.SLOWER), n_states=1, max_episodes=1)


def test_check_theorem1_of_the_horizon_shield():
    res = check_theorem1(make, random_policy, n_states=2, n_rollouts=2, gamma=0.95, seed=0, shield="horizon")
    assert res.n_states == 2 and res.settings["shield"] == "horizon" and "options" in res.settings
    for s in res.states:
        assert isinstance(s.situation, str) and s.raw != s.safe
    with pytest.raises(ValueError, match="shield='kalman'"):
        check_theorem1(make, random_policy, shield="kalman")
