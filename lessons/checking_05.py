"""The checks of lesson 05 (the action shield), on the framework of :mod:`checking`.

The cases, references and known mistakes live here, not in the notebook, so that no answer or
reference value stands in a check cell.
"""

from __future__ import annotations

import numpy as np

from checking import Case, Mistake, answered, check, check_function, named_answers

__all__ = ["check_situation", "check_replacement", "check_disagree"]

LANE_HALF_WIDTH = 2.5
"""A vehicle with |y| <= this is in the target (main) lane, whose centre is y = 0 (the shield's default)."""


def _situation_variant(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1, *, strict1=False,
                       strict3=False, all_lanes=False, current=False, ignore_merged=False, all_actions3=False,
                       fixed=False, no_lateral=False, lane1=False, right_always=False):
    """Which situation fires first (1, 2, 3, or 0), with switches for the known mistakes."""
    from mergelab.core import actions as A

    if fixed:
        d_y, d_x, sigma, dt = 2.0, 5.0, 5, 0.1
    x0, xN, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "xN", "y0", "vx"))
    if action == A.LEFT:
        lo, hi = np.minimum(x0, xN), np.maximum(x0, xN)
        inside = (lo < x_s) & (x_s < hi) if strict1 else (lo <= x_s) & (x_s <= hi)
        near = np.abs(y_s - y0) < d_y if strict1 else np.abs(y_s - y0) <= d_y
        if no_lateral:
            near = np.ones_like(inside)
        if lane1:
            near = near & (np.abs(y0) <= LANE_HALF_WIDTH)
        if np.any(inside & near):
            return 1
    if action == A.RIGHT and (merged or right_always):
        return 2
    looks = action != A.RIGHT if all_actions3 else action in (A.FASTER, A.IDLE)
    if looks and (ignore_merged or not merged):
        in_lane = np.ones(len(x0), bool) if all_lanes else np.abs(y0) <= LANE_HALF_WIDTH
        tx = x0[in_lane] + (0.0 if current else sigma * vx[in_lane] * dt)
        if tx.size:
            dist = np.min(np.abs(tx - x_s))
            if (dist < d_x) if strict3 else (dist <= d_x):
                return 3
    return 0


def _others(cars, horizon=10, dt=0.1):
    """``{"x0", "vx", "y0", "xN"}`` of cars given as (x0, vx, y0), predicted at constant velocity."""
    cars = np.array(cars, dtype=float).reshape(-1, 3)
    return {"x0": cars[:, 0], "vx": cars[:, 1], "y0": cars[:, 2], "xN": cars[:, 0] + horizon * cars[:, 1] * dt}


@named_answers
def check_situation(label: str, fn) -> None:
    """Exercise 05-1: ``fn(action, merged, x_s, y_s, others, d_y, d_x, sigma, dt) -> 1, 2, 3 or 0``, the
    first situation of Algorithm 3 that fires, against mergelab.sim.shield.first_situation."""
    from mergelab.core import actions as A
    from mergelab.core import costs
    from mergelab.sim import shield

    L, I, R, F, S = A.LEFT, A.IDLE, A.RIGHT, A.FASTER, A.SLOWER
    staged = [
        ("IDLE on the ramp, a main-lane car standing exactly d_x ahead of the ego's predicted x",
         (I, False, 715.0, 4.0, _others([(720.0, 0.0, 0.0)]))),
        ("LEFT, the ego's predicted y exactly d_y from a car's", (L, False, 710.0, 2.0, _others([(700.0, 20.0, 0.0)]))),
        ("LEFT, the ego's predicted x exactly at the far end x_i(N) of a car's stretch",
         (L, False, 720.0, 1.0, _others([(700.0, 20.0, 0.0)]))),
        ("FASTER on the ramp, no car in the main lane, a car on the ramp just ahead",
         (F, False, 730.0, 4.0, _others([(720.0, 22.0, 4.0)]))),
        ("FASTER on the ramp, no other car at all", (F, False, 730.0, 4.0, _others([]))),
        ("FASTER 1 m before the end of the acceleration lane, no car near",
         (F, False, 769.0, 4.0, _others([(600.0, 20.0, 0.0)]))),
        ("IDLE on the ramp, a main-lane car 2 m from the ego now but 8 m at sigma",
         (I, False, 714.0, 4.0, _others([(712.0, 20.0, 0.0)]))),
        ("IDLE on the ramp, a main-lane car 11 m away now but 1 m at sigma",
         (I, False, 716.0, 4.0, _others([(705.0, 20.0, 0.0)]))),
        ("IDLE after merging, level with a main-lane car", (I, True, 716.0, 0.0, _others([(706.0, 20.0, 0.0)]))),
        ("SLOWER on the ramp, level with a main-lane car", (S, False, 716.0, 4.0, _others([(706.0, 20.0, 0.0)]))),
        ("RIGHT after merging", (R, True, 716.0, 0.5, _others([(650.0, 20.0, 0.0)]))),
        ("RIGHT on the ramp", (R, False, 716.0, 4.0, _others([(650.0, 20.0, 0.0)]))),
        ("LEFT inside a car's stretch but 4.5 m to the side of it", (L, False, 710.0, 4.5,
         _others([(700.0, 20.0, 0.0)]))),
        ("LEFT into the stretch of a car on the ramp, within d_y of it", (L, False, 712.0, 3.5,
         _others([(705.0, 20.0, 4.5)]))),
        ("LEFT level with a main-lane car at sigma, outside its stretch and d_y", (L, False, 725.0, 4.0,
         _others([(730.0, 0.0, 0.0)]))),
    ]
    cases = [Case(name, args) for name, args in staged]
    cases.append(Case("IDLE on the ramp with d_x = 8 m, a main-lane car standing 7 m behind",
                      (I, False, 717.0, 4.0, _others([(710.0, 0.0, 0.0)])), {"d_x": 8.0}))
    cases.append(Case("IDLE on the ramp with sigma = 2, the car 3 m away at sigma",
                      (I, False, 707.0, 4.0, _others([(700.0, 20.0, 0.0)])), {"sigma": 2}))
    cases.append(Case("LEFT with d_y = 3 m, the ego 2.5 m to the side of a car",
                      (L, False, 710.0, 2.5, _others([(700.0, 20.0, 0.0)])), {"d_y": 3.0}))
    rng = np.random.default_rng(5)
    for k in range(30):
        n = int(rng.integers(0, 5))
        cars = np.column_stack([rng.uniform(60, 140, n), rng.uniform(15, 30, n), rng.choice([0.0, 4.0], n)])
        a, merged = int(rng.integers(A.N_ACTIONS)), bool(rng.integers(2))
        cases.append(Case(f"random scene {k + 1}: {A.ACTION_NAMES[a]}, {'merged' if merged else 'on the ramp'}, "
                          f"{n} other car(s)", (a, merged, float(rng.uniform(80, 120)), float(rng.uniform(-1, 6)),
                                               _others(cars))))

    def reference(action, merged, x_s, y_s, others, d_y=2.0, d_x=5.0, sigma=5, dt=0.1):
        params = shield.ShieldParams(d_y=d_y, d_x=d_x, sigma=sigma, dt=dt)
        s = shield.first_situation(action, merged=merged, position_at_sigma=lambda a: (x_s, y_s), others=others,
                                   params=params)
        return 0 if s is None else s

    def v(**switch):
        return lambda *a, **kw: _situation_variant(*a, **kw, **switch)

    mistakes = [
        Mistake("use the d_y, d_x, sigma and dt you are given: some cases change them", variant=v(fixed=True)),
        Mistake("situation 3 fires at |x − x_obj| ≤ d_x, boundary included (≤, not <)", variant=v(strict3=True)),
        Mistake("situation 1's conditions are non-strict: a position exactly at d_y, or exactly at an end of the "
                "stretch, fires", variant=v(strict1=True)),
        Mistake("x_obj is a vehicle of the target (main) lane, |y_i| ≤ 2.5 m: a car on the ramp is not the one "
                "the ego merges beside", variant=v(all_lanes=True)),
        Mistake("compare with the vehicles' predicted positions σ steps ahead, x_i(0) + σ v_i Δt, not where they "
                "are now: the ego's position is a prediction too", variant=v(current=True)),
        Mistake("RIGHT is unexpected only once merged (Ω₂ needs I_merge = 1)", variant=v(right_always=True)),
        Mistake("situation 3 is about merging: it applies only while the ego is not merged", variant=v(ignore_merged=True)),
        Mistake("situation 3 looks at FASTER and IDLE only (SLOWER is its replacement; LEFT is situation 1's)",
                variant=v(all_actions3=True)),
        Mistake("situation 1 also needs |y_e^σ − y_i| ≤ d_y: a car in the stretch but a lane away is no collision",
                variant=v(no_lateral=True)),
        Mistake("situation 1 looks at every vehicle within d_y laterally, in any lane, not only the main lane",
                variant=v(lane1=True)),
        Mistake("with no vehicle in the target lane there is no x_obj, and situation 3 cannot fire: return 0 "
                "instead of taking the minimum of nothing",
                spot=lambda got, case: isinstance(got, (ValueError, IndexError))),
    ]
    check_function(label, fn, cases, reference, mistakes=mistakes,
                   replaces=[(shield, "situation_1"), (shield, "situation_2"), (shield, "situation_3"),
                             (shield, "first_situation"), (shield, "shield_action"), (shield, "target_lane_x"),
                             (shield, "adjacent_vehicle"), (costs, "predicted_collision")],
                   hint="check the situations in the order 1, 2, 3, each on its own actions, and return the first "
                        "that fires (0 if none)",
                   note=f"your rules agree with mergelab.sim.shield on all {len(cases)} scenes (edge cases included)")


# --- 05-2: the replacement ------------------------------------------------------------------------

def _replacement_variant(action, situation_of, *, recheck=True, right_to=None, one_to=None, three_to=None,
                         actions_chain=False):
    """``(executed, chain)`` of the replacement rule, with switches for the known mistakes."""
    from mergelab.core import actions as A

    table = {1: one_to if one_to is not None else A.SLOWER, 2: right_to if right_to is not None else A.IDLE,
             3: three_to if three_to is not None else A.SLOWER}
    a, chain = action, []
    while (s := situation_of(a)) and len(chain) < 5:
        a = table[s]
        chain.append(a if actions_chain else s)
        if not recheck:
            break
    return a, tuple(chain)


@named_answers
def check_replacement(label: str, fn) -> None:
    """Exercise 05-2: ``fn(action, situation_of) -> (executed, chain)``, Algorithm 3's replacement with
    mergelab's re-check, against mergelab.sim.shield.shield_action on staged scenes (the paper's literal
    Omega_3 among them, where a replacement is replaced)."""
    from mergelab.core import actions as A
    from mergelab.sim import shield

    first = shield.first_situation  # held here, so that refusing the library leaves the scenes' rules working
    params_paper = shield.ShieldParams(situation3_unmerged_only=False)
    scenes = [
        ("on the ramp, level with a main-lane car", False, 716.0, 4.0, [(706.0, 20.0, 0.0)], None),
        ("on the ramp, a car's stretch at the ego's predicted spot", False, 710.0, 1.5, [(700.0, 20.0, 0.0)], None),
        ("merged, a car 2 m ahead at sigma", True, 108.0, 0.0, [(100.0, 20.0, 0.0)], None),
        ("merged, a car 2 m ahead at sigma, the paper's literal Omega_3", True, 108.0, 0.0, [(100.0, 20.0, 0.0)],
         params_paper),
        ("merged, the road clear", True, 300.0, 0.0, [(100.0, 20.0, 0.0)], None),
        ("on the ramp, the road clear", False, 300.0, 4.0, [], None),
    ]
    cases = []
    for name, merged, x_s, y_s, cars, params in scenes:
        others = _others(cars)
        p = params or shield.ShieldParams()

        def situation_of(a, merged=merged, x_s=x_s, y_s=y_s, others=others, p=p):
            s = first(int(a), merged=merged, position_at_sigma=lambda _: (x_s, y_s), others=others, params=p)
            return 0 if s is None else s

        want_of = {"merged": merged, "x_s": x_s, "y_s": y_s, "others": others, "p": p}
        for a in range(A.N_ACTIONS):
            cases.append(Case(f"{A.ACTION_NAMES[a]}, {name}", (a, situation_of), extra=want_of))

    def judge(got, case):
        x = case.extra
        want = shield.shield_action(case.args[0], merged=x["merged"], position_at_sigma=lambda _: (x["x_s"], x["y_s"]),
                                    others=x["others"], params=x["p"])
        try:
            executed, chain = got
            if int(executed) == want[0] and tuple(int(c) for c in chain) == want[1]:
                return None
        except Exception:  # noqa: BLE001 - a result of the wrong form is a failing case
            return "return a pair (executed action, tuple of the situations that fired)"
        return "not the action the shield executes, or not the chain of situations that fired"

    def matches(**switch):
        def spot(got, case):
            if isinstance(got, BaseException):
                return False
            want = shield.shield_action(case.args[0], merged=case.extra["merged"],
                                        position_at_sigma=lambda _: (case.extra["x_s"], case.extra["y_s"]),
                                        others=case.extra["others"], params=case.extra["p"])
            wrong = _replacement_variant(*case.args, **switch)
            try:
                mine = (int(got[0]), tuple(int(c) for c in got[1]))
            except Exception:  # noqa: BLE001
                return False
            return mine == wrong and wrong != want
        return spot

    mistakes = [
        Mistake("check the replacement again with the same rules, until none fires: with the paper's literal Ω₃ "
                "situation 2's IDLE can itself be unsafe (situation 3)", spot=matches(recheck=False)),
        Mistake("situation 2 replaces RIGHT by IDLE (A^⊘), not by SLOWER", spot=matches(right_to=A.SLOWER)),
        Mistake("situations 1 and 3 replace by SLOWER (A^↓)", spot=matches(one_to=A.IDLE)),
        Mistake("situations 1 and 3 replace by SLOWER (A^↓)", spot=matches(three_to=A.IDLE)),
        Mistake("the chain lists the situations that fired (1, 2, 3), not the actions put in place",
                spot=matches(actions_chain=True)),
    ]
    check_function(label, fn, cases, judge=judge, mistakes=mistakes,
                   replaces=[(shield, "shield_action"), (shield, "REPLACEMENT")],
                   hint="replace while a situation fires: 1 and 3 by SLOWER, 2 by IDLE, and list each situation",
                   note=f"your replacement agrees with mergelab's shield_action on all {len(cases)} decisions")


# --- 05-3: where the predictors disagree -------------------------------------------------------------

EGO_X, EGO_SPEED = 720.0, 20.0
"""The staged state of exercise 05-3: the ego on the acceleration lane, a main-lane car at its speed ahead."""


@named_answers
def check_disagree(label: str, env, gap) -> None:
    """Exercise 05-3: a ``gap`` at which the simple shield replaces FASTER (situation 3) and the MPC's does not."""
    from mergelab.core import actions as A
    from mergelab.sim.shield import ActionShield
    from mergelab.ui.widgets.shield_panel import stage

    def _test():
        answered(gap)
        assert isinstance(gap, (int, float, np.integer, np.floating)) and not isinstance(gap, bool), \
            f"gap = {gap!r}: a distance in metres"
        scene = dict(ego_x=EGO_X, ego_lane="merge", ego_speed=EGO_SPEED, others=[(EGO_X + float(gap), EGO_SPEED)])
        simple = ActionShield("simple").check(stage(env, **scene), A.FASTER)[1]
        mpc = ActionShield("mpc").check(stage(env, **scene), A.FASTER)[1]
        assert not (simple == 3 and mpc == 3), (
            f"at gap {gap} m both shields replace FASTER: the MPC too puts the ego within d_x of the car; "
            "move the car further ahead")
        assert not (simple is None and mpc is None), (
            f"at gap {gap} m neither shield replaces FASTER: the simple predictor's ego too stays more than d_x "
            "behind the car; move it closer")
        assert simple == 3 and mpc is None, f"at gap {gap} m the simple shield says {simple}, the MPC's {mpc}"
        return f"at gap {gap} m the simple shield replaces FASTER (situation 3) and the MPC's keeps it"

    check(label, _test)
