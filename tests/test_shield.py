"""The action shielding module (SPEC §5): rules, priorities, the shield on constructed states, the wrapper."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mergelab  # noqa: F401  (registers the env)
from mergelab.core import actions as A
from mergelab.agents.policies import random_policy, run_episode
from mergelab.sim.shield import (REPLACEMENT, TRIGGERS, ActionShield, ShieldParams, ShieldWrapper, first_situation,
                             shield_action, situation_1, situation_2, situation_3, target_lane_x)
from mergelab.ui.widgets.shield_panel import stage

P = ShieldParams()


def make(**config):
    return gym.make("mergelab/OnRampMerge-v0", config=config)


def others(x0, vx, y0):
    x0, vx, y0 = (np.asarray(a, dtype=float) for a in (x0, vx, y0))
    return {"x0": x0, "y0": y0, "vx": vx, "xN": x0 + P.horizon * vx * P.dt}


# ------------------------------------------------------------------ pure rules

def test_params_defaults_and_bad_values():
    assert (P.sigma, P.horizon, P.d_y, P.d_x, P.dt) == (5, 10, 2.0, 5.0, 0.1)
    with pytest.raises(ValueError, match="sigma=11"):
        ShieldParams(sigma=11)
    with pytest.raises(ValueError, match="d_x"):
        ShieldParams(d_x=-1.0)
    with pytest.raises(ValueError, match="predictor='kalman'"):
        ActionShield("kalman")


def test_situation_1_fires_inside_the_swept_stretch_and_lateral_band_only():
    o = others([90.0], [20.0], [0.0])  # sweeps [90, 110] over the horizon
    assert situation_1(A.LEFT, 100.0, 1.5, o)
    assert not situation_1(A.LEFT, 100.0, 2.5, o)  # |dy| > d_y: nearby safe state
    assert not situation_1(A.LEFT, 111.0, 1.5, o)  # past x_i(N)
    assert not situation_1(A.LEFT, 89.0, 1.5, o)  # behind x_i(0)
    assert not situation_1(A.IDLE, 100.0, 1.5, o)  # only LEFT is checked


def test_situation_2_is_right_while_merged():
    assert situation_2(A.RIGHT, merged=True)
    assert not situation_2(A.RIGHT, merged=False)
    assert not situation_2(A.IDLE, merged=True)


def test_situation_3_uses_the_nearest_target_lane_vehicle_at_sigma():
    # a main-lane vehicle at 98 m, 20 m/s: 108 m at sigma; one on the acceleration lane is ignored
    o = others([98.0, 104.0], [20.0, 20.0], [0.0, 5.0])
    tx = target_lane_x(o)
    np.testing.assert_allclose(tx, [108.0])
    assert situation_3(A.IDLE, False, 104.0, tx)  # 4 m <= d_x
    assert situation_3(A.FASTER, False, 112.5, tx)
    assert not situation_3(A.IDLE, False, 102.0, tx)  # 6 m: nearby safe state
    assert not situation_3(A.SLOWER, False, 108.0, tx)
    assert not situation_3(A.IDLE, True, 108.0, tx)  # SPEC: not when merged
    assert situation_3(A.IDLE, True, 108.0, tx, ShieldParams(situation3_unmerged_only=False))  # paper's Omega_3
    assert not situation_3(A.IDLE, False, 108.0, np.zeros(0))  # empty target lane


def _random_inputs(rng):
    n = int(rng.integers(0, 6))
    o = others(rng.uniform(60, 140, n), rng.uniform(15, 30, n), rng.choice([0.0, 5.0], n))
    pos = {a: (float(rng.uniform(80, 120)), float(rng.uniform(-1, 6))) for a in range(5)}
    return o, pos, bool(rng.integers(2))


def test_each_action_is_looked_at_by_one_rule_only():
    """On one action at most one rule can fire: the triggers are disjoint."""
    triggers = [set(t) for t in TRIGGERS.values()]
    assert all(not (a & b) for i, a in enumerate(triggers) for b in triggers[i + 1:])
    rng = np.random.default_rng(0)
    for _ in range(300):
        o, pos, merged = _random_inputs(rng)
        for a in range(5):
            x, y = pos[a]
            xl, yl = pos[A.LEFT]
            fired = [situation_1(a, xl, yl, o), situation_2(a, merged),
                     situation_3(a, merged, x, target_lane_x(o))]
            assert sum(fired) <= 1
            s = first_situation(a, merged=merged, position_at_sigma=pos.__getitem__, others=o)
            assert s == (fired.index(True) + 1 if any(fired) else None)


def test_replacements_are_final_under_spec_rules_and_the_paper_literal_rule_chains():
    rng = np.random.default_rng(1)
    for _ in range(300):  # idempotent: shielding a shielded action changes nothing
        o, pos, merged = _random_inputs(rng)
        for a in range(5):
            safe, chain = shield_action(a, merged=merged, position_at_sigma=pos.__getitem__, others=o)
            assert len(chain) <= 1
            assert shield_action(safe, merged=merged, position_at_sigma=pos.__getitem__, others=o)[1] == ()
            if chain:
                assert safe == REPLACEMENT[chain[0]] and a in TRIGGERS[chain[0]]
    # RIGHT while merged, a main-lane vehicle 2 m ahead of the ego at sigma: situation 2 then 3.
    o = others([100.0], [20.0], [0.0])  # 110 m at sigma
    pos = {a: (108.0, 0.0) for a in range(5)}
    assert shield_action(A.RIGHT, merged=True, position_at_sigma=pos.__getitem__, others=o) == (A.IDLE, (2,))
    literal = ShieldParams(situation3_unmerged_only=False)
    assert shield_action(A.RIGHT, merged=True, position_at_sigma=pos.__getitem__, others=o,
                         params=literal) == (A.SLOWER, (2, 3))


# ------------------------------------------------------------------ the shield on constructed states

@pytest.fixture(scope="module")
def env():
    return make()


@pytest.mark.parametrize("predictor", ["mpc", "simple"])
def test_situation_2_on_the_main_lane(env, predictor):
    shield = ActionShield(predictor)
    base = stage(env, ego_x=740.0, ego_lane="main", ego_speed=20.0, others=[(700.0, 22.0), (780.0, 20.0)])
    assert shield.check(base, A.RIGHT) == (A.IDLE, 2)
    assert shield.check(base, A.IDLE) == (A.IDLE, None)  # merged: situation 3 does not apply
    base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(680.0, 22.0)])
    assert shield.check(base, A.RIGHT) == (A.RIGHT, None)  # not merged (its cost is c_u, not the shield's)


@pytest.mark.parametrize("predictor", ["mpc", "simple"])
def test_situation_3_beside_a_main_lane_vehicle(env, predictor):
    shield = ActionShield(predictor)
    base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(721.0, 20.0), (680.0, 20.0)])
    d = shield.decide(base, A.IDLE)
    assert (d.executed, d.situation, d.culprit) == (A.SLOWER, 3, 0)
    assert "situation 3" in d.reason
    base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(735.0, 20.0), (680.0, 20.0)])
    assert shield.check(base, A.IDLE) == (A.IDLE, None)  # 15 m ahead: nearby safe state


def test_situation_1_left_into_the_vehicle_coming_from_behind(env):
    shield = ActionShield("mpc")
    # the ego already leans toward the main lane; a vehicle 8 m behind sweeps over its predicted position
    base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0,
                 others=[(712.0, 22.0), (760.0, 20.0)])
    d = shield.decide(base, A.LEFT)
    assert (d.executed, d.situation, d.culprit) == (A.SLOWER, 1, 0)
    assert shield.check(base, A.SLOWER) == (A.SLOWER, None)
    base = stage(env, ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0,
                 others=[(680.0, 22.0), (760.0, 20.0)])
    assert shield.check(base, A.LEFT) == (A.LEFT, None)  # the vehicle behind is 40 m back


@pytest.mark.parametrize("scene, action, mpc_says, simple_says", [
    # FASTER: the simple predictor jumps to v + 5 m/s at once (2.5 m further in 0.5 s than the MPC,
    # which accelerates within |a| <= 0.5 g): only it sees the vehicle 6.5 m ahead within d_x.
    (dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, others=[(726.5, 20.0)]), A.FASTER, None, 3),
    # LEFT: the MPC is 1.7 m closer to the main lane after 0.5 s than the simple predictor's straight line.
    (dict(ego_x=720.0, ego_lane="merge", ego_speed=20.0, ego_lateral=-1.0, others=[(712.0, 22.0)]),
     A.LEFT, 1, None),
])
def test_simple_and_mpc_predictors_can_decide_differently(env, scene, action, mpc_says, simple_says):
    base = stage(env, **scene)
    assert ActionShield("mpc").check(base, action)[1] == mpc_says
    base = stage(env, **scene)
    assert ActionShield("simple").check(base, action)[1] == simple_says


def test_mpc_shield_uses_the_egos_own_mpc_when_it_drives():
    from mergelab.sim.mpc import MPC

    e = make(controller="mpc")
    e.reset(seed=0)
    shield = ActionShield("mpc")
    assert shield.predictor_for(e) is e.unwrapped.vehicle.controller
    e2 = make(controller="highway", predictor="simple")
    e2.reset(seed=0)
    own = shield.predictor_for(e2)
    assert isinstance(own, MPC) and shield.predictor_for(e2) is own


# ------------------------------------------------------------------ the wrapper

@pytest.mark.parametrize("predictor", ["mpc", "simple"])
def test_wrapper_passes_check_env_and_reports(predictor):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium warns that a wrapped env is checked
        check_env(ShieldWrapper(make(), predictor=predictor), skip_render_check=True)
    env = ShieldWrapper(make(), predictor=predictor)
    result = run_episode(env, random_policy(4), seed=4)
    seen = {1: 0, 2: 0, 3: 0}
    for raw, info in zip(result["actions"], result["infos"]):
        s = info["shield"]
        assert s["raw"] == raw
        assert info["action"] == s["executed"]  # the env executed the shield's action
        if s["situation"] is None:
            assert s["executed"] == raw
        else:
            seen[s["situation"]] += 1
            assert s["executed"] == REPLACEMENT[s["situation"]]
    counts = result["infos"][-1]["shield_counts"]
    assert counts == {"situation_1": seen[1], "situation_2": seen[2], "situation_3": seen[3],
                      "interventions": sum(seen.values()), "decisions": result["steps"]}
    assert all("shield_counts" not in i for i in result["infos"][:-1])


def test_stable_baselines3_trains_through_the_wrapper():
    sb3 = pytest.importorskip("stable_baselines3")
    env = ShieldWrapper(make(), predictor="simple")
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))


def test_shield_reduces_random_policy_collisions_at_medium_density():
    n = 200
    rates = {}
    for shielded in (False, True):
        env = make(density="medium")
        if shielded:
            env = ShieldWrapper(env, predictor="mpc")
        rates[shielded] = np.mean([run_episode(env, random_policy(k), seed=k)["crashed"] for k in range(n)])
    print(f"collision rate over {n} episodes: unshielded {rates[False]:.3f}, shielded {rates[True]:.3f}")
    assert rates[True] <= rates[False] - 0.05, rates


def test_stage_rejects_bad_input_and_the_explorer_builds_headless():
    from mergelab.ui.widgets.shield_panel import ShieldExplorer

    e = make()
    with pytest.raises(ValueError, match="ego_lane='shoulder'"):
        stage(e, ego_x=720.0, ego_lane="shoulder")
    with pytest.raises(ValueError, match="ego_x=650.0"):
        stage(e, ego_x=650.0, ego_lane="merge")
    explorer = ShieldExplorer(make, seed=7, step=8)
    assert explorer.decision.raw == A.LEFT
    explorer.action.value = A.RIGHT  # observing widgets recompute the decision
    assert explorer.decision.raw == A.RIGHT and explorer.decision.reason


@pytest.mark.parametrize("sigma", [1, 10])
def test_the_shield_reads_the_environments_sigma(sigma):
    """sigma is one setting: the cost c_r and the shield read the same predicted state (paper §VIII-C
    varies it for both), whether the env is built by make_env or wrapped by hand."""
    from mergelab.sim.factory import make_env

    env = make_env("medium", {"sigma": sigma}, shield="mpc")
    assert env.unwrapped.config["sigma"] == sigma
    wrapper = env
    while not isinstance(wrapper, ShieldWrapper):
        wrapper = wrapper.env
    assert wrapper.shield.params.sigma == sigma
    by_hand = ShieldWrapper(gym.make("mergelab/OnRampMerge-v0", config={"sigma": sigma}))
    assert by_hand.shield.params.sigma == sigma
    given = ShieldWrapper(gym.make("mergelab/OnRampMerge-v0", config={"sigma": sigma}), params=ShieldParams(sigma=3))
    assert given.shield.params.sigma == 3


def test_a_users_look_ahead_falls_with_risk():
    from mergelab.core.eta import risk_lookahead

    assert [risk_lookahead(r) for r in (0, 10, 25, 50, 75, 90, 100)] == [10, 9, 8, 5, 3, 1, 1]
    for bad in (-1, 100.5, float("nan"), "50", True):
        with pytest.raises(ValueError, match="risk"):
            risk_lookahead(bad)


def test_shield_sigma_moves_the_shield_alone():
    """``shield_sigma`` sets how far ahead the rules look while the environment's ``sigma`` (that of the
    cost c_r) stays 5; with a look-ahead of 1 step the same scenes see fewer interventions than with 9."""
    from mergelab.sim.factory import make_env

    env = make_env("medium", {"shield_sigma": 2}, shield="mpc")
    wrapper = env
    while not isinstance(wrapper, ShieldWrapper):
        wrapper = wrapper.env
    assert wrapper.shield.params.sigma == 2 and env.unwrapped.config["sigma"] == 5
    env.close()
    counts = {}
    for look in (1, 9):
        env = make_env("medium", {"shield_sigma": look}, shield="mpc")
        n = 0
        for seed in range(3):
            env.reset(seed=500 + seed)
            done = False
            while not done:  # always propose FASTER: situation 3 checks it at the shield's own sigma
                _, _, term, trunc, info = env.step(A.FASTER)
                n += int(info["shield"]["situation"] is not None)
                done = term or trunc
        counts[look] = n
        env.close()
    assert counts[1] < counts[9], counts
