"""The horizon shield: footprint geometry, the decision on constructed states, the wrapper in a loop."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mergelab  # noqa: F401  (registers the env)
from mergelab.agents.policies import random_policy
from mergelab.core import actions as A
from mergelab.sim.horizon_shield import (HORIZON_SITUATIONS, Assessment, HorizonOptions, HorizonShield,
                                         HorizonShieldWrapper, braking_room, choose, rectangle_clearance, wrap_shield)
from mergelab.sim.shield import ShieldWrapper
from mergelab.ui.widgets.shield_panel import stage

CAR = (5.0, 2.0)


def make(**config):
    return gym.make("mergelab/OnRampMerge-v0", config={"density": "medium", **config})


@pytest.fixture(scope="module")
def env():
    return make()


# ------------------------------------------------------------------ geometry

def test_rectangle_clearance_known_values():
    ego = np.array([[0.0, 0.0, 0.0]])
    def at(x, y, phi=0.0, size=CAR):
        return rectangle_clearance(ego, CAR, np.array([[[x, y, phi]]]), np.array([size]))[0, 0]

    assert at(10.0, 0.0) == pytest.approx(5.0)  # bumper to bumper
    assert at(0.0, 5.0) == pytest.approx(3.0)  # side by side, one lane apart
    assert at(0.0, 1.0) == pytest.approx(-1.0)  # overlapping: penetration depth
    assert at(10.0, 0.0, math.pi / 2) == pytest.approx(10.0 - 2.5 - 1.0)  # turned across: its half width
    assert at(6.0, 0.0, size=(2.0, 2.0)) == pytest.approx(2.5)  # the 2 m x 2 m obstacle


def test_rectangle_clearance_is_positive_iff_disjoint_and_below_the_distance():
    rng = np.random.default_rng(0)
    s = np.linspace(-0.5, 0.5, 41)

    def outline(x, y, phi):
        u, v = np.array([math.cos(phi), math.sin(phi)]), np.array([-math.sin(phi), math.cos(phi)])
        edges = [(CAR[0] * a, CAR[1] * b) for a in s for b in (-0.5, 0.5)]
        edges += [(CAR[0] * a, CAR[1] * b) for a in (-0.5, 0.5) for b in s]
        return np.array([[x, y] + a * u + b * v for a, b in edges])

    for _ in range(200):
        pose = rng.uniform([-8, -5, -math.pi], [8, 5, math.pi])
        c = rectangle_clearance(np.zeros((1, 3)), CAR, pose.reshape(1, 1, 3), np.array([CAR]))[0, 0]
        a, b = outline(0.0, 0.0, 0.0), outline(*pose)
        dist = np.min(np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1)))
        if c > 0.05:
            assert c <= dist + 1e-9  # conservative: never more room than there is
        if dist > 0.2 and c < 0:  # a clear gap on the outlines is never reported as an overlap...
            inside = np.all(np.abs(b @ np.eye(2)) <= np.array(CAR) / 2 + 1e-9, axis=1)
            assert inside.any()  # ...unless one outline lies inside the other


def test_braking_room_for_the_obstacle_and_a_slower_car():
    ego = np.array([740.0, 5.0, 20.0, 0.0])
    others = np.array([[770.0, 5.0, 0.0], [760.0, 0.0, 0.0]])  # obstacle ahead; a car one lane over
    room = braking_room(ego, CAR, others, np.array([(2.0, 2.0), CAR]), np.array([0.0, 10.0]), brake=5.0,
                        margin=0.5, reaction_time=0.5)
    assert room[0] == pytest.approx(30.0 - 3.5 - 10.0 - 40.0 - 0.5)
    assert room[1] == math.inf  # not in the ego's corridor


def test_choose_keeps_a_safe_action_and_orders_the_rest():
    opts = HorizonOptions()
    safe_raw = Assessment(A.IDLE, True, None, 0.1)
    better = Assessment(A.SLOWER, True, None, 9.0)
    assert choose(safe_raw, [better], opts, 10) is safe_raw  # a safe action is never replaced
    raw = Assessment(A.LEFT, False, 3, -1.0, 0, "merge")
    late = Assessment(A.IDLE, False, 8, -2.0, 0, "front")
    assert choose(raw, [late, better], opts, 10) is better  # safe before unsafe
    assert choose(raw, [late], opts, 10) is late  # then the later contact
    tie = [Assessment(A.SLOWER, True, None, 2.504), Assessment(A.IDLE, True, None, 2.501)]
    assert choose(raw, tie, opts, 10).action == A.SLOWER  # equal to the centimetre: the tie-break order
    worse = Assessment(A.SLOWER, False, 2, -3.0, 0, "rear")
    assert choose(raw, [worse], opts, 10) is raw  # nothing better: the raw action stays


def test_options_are_validated():
    assert HorizonOptions().replacements == (A.SLOWER, A.IDLE, A.FASTER, A.LEFT)
    for bad in (dict(margin=-1.0), dict(brake=0.0), dict(replacements=()), dict(replacements=(7,)),
                dict(predictor="kalman"), dict(braking_step=0), dict(terminal_braking=1)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            HorizonOptions(**bad)
    with pytest.raises(ValueError, match="unknown horizon shield option"):
        HorizonShieldWrapper(make(), marginn=1.0)
    with pytest.raises(ValueError, match="merge scenario"):
        HorizonShieldWrapper(gym.make("CartPole-v1"))
    assert HorizonShieldWrapper(make(), margin=1.0).shield.options.margin == 1.0


# ------------------------------------------------------------------ decisions on constructed states

def test_obstacle_ahead_on_the_acceleration_lane_forces_the_merge(env):
    scene = dict(ego_x=750.0, ego_lane="merge", ego_speed=20.0, others=[(650.0, 20.0)])
    for a in (A.IDLE, A.FASTER, A.SLOWER):
        d = HorizonShield().decide(stage(env, **scene), a)
        assert (d.executed, d.situation, d.unavoidable) == (A.LEFT, "obstacle", False)
    d = HorizonShield().decide(stage(env, **scene), A.LEFT)
    assert d.executed == A.LEFT and d.situation is None and list(d.assessments) == [A.LEFT]  # one prediction


def test_slower_in_front_of_a_faster_follower_is_a_rear_end(env):
    scene = dict(ego_x=800.0, ego_lane="main", ego_speed=18.0, others=[(790.0, 24.0)])
    d = HorizonShield().decide(stage(env, **scene), A.SLOWER)
    assert d.situation == "rear" and d.culprit == 0 and d.executed == A.FASTER
    assert d.assessments[A.FASTER].contact_step > d.assessments[A.SLOWER].contact_step


def test_right_while_merged_is_unexpected_and_nothing_else_fires_on_an_empty_road(env):
    scene = dict(ego_x=800.0, ego_lane="main", ego_speed=20.0, others=[(700.0, 20.0)])
    for a in (A.LEFT, A.IDLE, A.FASTER, A.SLOWER):
        assert HorizonShield().check(stage(env, **scene), a) == (a, None)
    # the paper's situation 2: RIGHT while merged becomes IDLE (safe here); the geometric order
    # alone would take the largest gap, SLOWER, which costs the ego time at every such decision
    assert HorizonShield().check(stage(env, **scene), A.RIGHT) == (A.IDLE, "unexpected")
    geometric = HorizonShield(HorizonOptions(unexpected_replacement=None))
    assert geometric.check(stage(env, **scene), A.RIGHT) == (A.SLOWER, "unexpected")
    off = HorizonShield(HorizonOptions(unexpected_right=False))
    assert off.check(stage(env, **scene), A.RIGHT)[0] == A.RIGHT


def test_right_on_the_ramp_is_unexpected_and_idle_is_only_taken_when_safe(env):
    ramp = dict(ego_x=660.0, ego_lane="ramp", ego_speed=15.0, others=[])
    assert HorizonShield().check(stage(env, **ramp), A.RIGHT) == (A.IDLE, "unexpected")
    paper_scope = HorizonShield(HorizonOptions(right_on_ramp=False))
    assert paper_scope.check(stage(env, **ramp), A.RIGHT) == (A.RIGHT, None)
    # merged, closing fast on a slow car ahead: IDLE is not safe, so the safest action replaces RIGHT
    close = dict(ego_x=800.0, ego_lane="main", ego_speed=25.0, others=[(830.0, 15.0)])
    d = HorizonShield().decide(stage(env, **close), A.RIGHT)
    assert d.situation == "unexpected" and not d.assessments[A.IDLE].safe
    assert d.executed == A.SLOWER and d.assessments[A.SLOWER].safe
    for bad in (A.RIGHT, True, 7):
        with pytest.raises(ValueError, match="unexpected_replacement"):
            HorizonOptions(unexpected_replacement=bad)


# ------------------------------------------------------------------ the wrapper

def test_wrapper_passes_check_env():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium warns that a wrapped env is checked
        check_env(HorizonShieldWrapper(make()), skip_render_check=True)


def _episodes(env, n, seed=0):
    pol = random_policy(seed)
    out = []
    for k in range(n):
        env.reset(seed=seed + k)
        done, steps = False, []
        while not done:
            raw = pol(env.unwrapped)
            _, _, te, tr, info = env.step(raw)
            steps.append((raw, info, env.last_decision))
            done = te or tr
        out.append(steps)
    return out


def test_a_plain_gymnasium_loop_reports_and_counts():
    env = HorizonShieldWrapper(make())
    kept_safe = replaced = 0
    for steps in _episodes(env, 6, seed=3):
        seen = dict.fromkeys(HORIZON_SITUATIONS, 0)
        unavoidable = 0
        for raw, info, d in steps:
            s = info["shield"]
            assert s["raw"] == raw and info["action"] == s["executed"]
            unavoidable += int(s["unavoidable"])
            if d.assessments[raw].safe:  # never replaces a safe action
                assert s["executed"] == raw and s["situation"] is None
                kept_safe += 1
            if s["situation"] is None:
                assert s["executed"] == raw and s["chain"] == []
            else:
                replaced += 1
                seen[s["situation"]] += 1
                assert s["executed"] != raw and s["chain"] == [s["situation"]]
                assert s["executed"] in env.shield.options.replacements
                n = len(d.predicted[raw])
                assert d.assessments[s["executed"]].order_key(n) > d.assessments[raw].order_key(n)
        counts = steps[-1][1]["shield_counts"]
        assert counts == {**{f"situation_{k}": v for k, v in seen.items()}, "interventions": sum(seen.values()),
                          "no_safe_action": unavoidable, "decisions": len(steps)}
        assert all("shield_counts" not in info for _, info, _ in steps[:-1])
    assert kept_safe > 0 and replaced > 0


def test_deterministic_given_seed_and_actions():
    def run():
        return [(raw, tuple(sorted((k, str(v)) for k, v in info["shield"].items())), info["cost"])
                for steps in _episodes(HorizonShieldWrapper(make()), 2, seed=11) for raw, info, _ in steps]

    assert run() == run()


def test_fewer_collisions_than_the_papers_shield_for_a_random_policy():
    n = 30
    crashed = {}
    for name in ("mpc", "horizon"):
        env = wrap_shield(make(), name)
        crashed[name] = np.mean([steps[-1][1]["crashed"] for steps in _episodes(env, n, seed=100)])
    assert crashed["horizon"] <= 0.15 and crashed["horizon"] < crashed["mpc"], crashed


def test_wrap_shield_names():
    assert isinstance(wrap_shield(make(), "horizon"), HorizonShieldWrapper)
    paper = wrap_shield(make(), "simple")
    assert isinstance(paper, ShieldWrapper) and paper.shield.predictor_name == "simple"
    with pytest.raises(ValueError, match="shield='kalman'"):
        wrap_shield(make(), "kalman")


def test_stable_baselines3_trains_through_the_wrapper():
    sb3 = pytest.importorskip("stable_baselines3")
    env = HorizonShieldWrapper(make(), predictor="simple")
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps >= 128
    assert env.episode_counts["decisions"] > 0
