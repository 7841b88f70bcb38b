"""The horizon shield: every decision checked over the whole predicted horizon, with real footprints.

The paper's shield (:mod:`mergelab.sim.shield`) reads one predicted ego state,
``sigma`` steps ahead, and tests it against point-like vehicles: a LEFT whose
lateral motion is still above ``d_y`` at that one instant is kept even when the
ego's path crosses a vehicle a few tenths of a second later. The horizon shield
tests the whole prediction instead:

1. **Prediction.** The decision is pre-executed with the MPC's ``predict``
   (:mod:`mergelab.sim.mpc`, the ego's own controller when it drives the ego), which
   gives the ego's states ``[x, y, v, phi]`` at ``dt, 2 dt, ..., N dt``. Every other
   vehicle is predicted at **constant velocity** (its current speed along its
   current heading); the obstacle closing the acceleration lane stands still.
2. **Footprints.** The ego and every other object are **rotated rectangles** of
   their own length and width (highway-env's ``LENGTH`` and ``WIDTH``: 5 m x 2 m
   for a car, 2 m x 2 m for the obstacle). At each step ``k = 1..N`` the
   clearance of the ego to each object is the separating-axis distance of the two
   rectangles (the largest gap between their projections on the four edge
   normals): positive exactly when they do not overlap, and never larger than
   their true distance, so ``clearance < margin`` flags every pair closer than
   ``margin``.
3. **Beyond the horizon.** At the last predicted state, an object ahead in the
   ego's lateral corridor must leave room to brake down to its speed after a
   reaction time ``t_r`` (the next decision): ``gap - w t_r - w^2 / (2 brake) >=
   margin`` with ``w = v_e - v_j`` the closing speed (for the obstacle ``v_j = 0``:
   the ego can still stop before the end of the acceleration lane). Without this a
   one-second horizon sees the obstacle too late to stop for it.
4. **Decision.** An action is *safe* when no step comes within ``margin`` and the
   braking room is left. A safe action is never replaced. Otherwise the
   replacement is the best of :attr:`HorizonOptions.replacements` by this order:
   safe before unsafe; among safe ones the largest predicted minimum gap (metres
   of slack: the smallest of ``clearance - margin`` over steps and objects and of
   the braking room); among unsafe ones the latest first contact (a violation only
   beyond the horizon counts as later than any contact within it), then the
   largest gap (to the centimetre); ties go to the earlier entry of ``replacements``. When no action
   is safe the least unsafe one is executed and the decision is counted as
   ``no_safe_action``.

Situations name why the agent's action was unsafe (the object and the kind of
its first contact): ``"merge"`` (into a vehicle of another lane: the ego's
lateral move), ``"rear"`` (a vehicle behind in the ego's lane runs into it, e.g.
after SLOWER), ``"front"`` (into the vehicle ahead, or no room left to brake
behind it) and ``"obstacle"`` (the end of the acceleration lane). One rule of
the paper's is kept, because it is not about geometry: RIGHT while merged is an
unexpected decision (the paper's situation 2), ``"unexpected"``. As in the
paper's shield it becomes IDLE when IDLE is safe (the safest action otherwise),
and, beyond the paper, so does RIGHT on the ramp, where there is no lane to the
right and the decision only costs ``c_u`` (``HorizonOptions.unexpected_right``,
``right_on_ramp``, ``unexpected_replacement``).

Paper note on that rule: with RIGHT replaced by the *safest* action (the largest
predicted gap, usually SLOWER) and RIGHT on the ramp let through, a SACD-λ-TM
trained behind this shield learned to answer RIGHT after merging (the shield
always fixed it, and the buffer stores the executed action, so the critics never
saw RIGHT's cost there): 14-23 replacements per episode, an ego slowed by them, and
the RIGHT that slipped through on the ramp cost 0.5, enough to fail the episode.
Its success was 80.75 % at medium density, without a collision.

Paper note: this shield is mergelab's addition beside the paper's Algorithm 3;
the paper's rules stay available unchanged (``mpc`` and ``simple``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from mergelab.core import actions as A
from mergelab.core.checks import check_integer, check_number, is_integer
from mergelab.core.dynamics import G
from mergelab.sim.shield import ActionShield, ShieldParams, ShieldWrapper
from mergelab.sim.shield_names import PREDICTORS, SHIELDS

HORIZON_SITUATIONS = ("merge", "rear", "front", "obstacle", "unexpected")
"""Why an action is unsafe: the kind of its first predicted contact (the paper's shield numbers its
situations, :data:`mergelab.sim.shield.SITUATIONS`)."""


@dataclass(frozen=True)
class HorizonOptions:
    """Options of the horizon shield.

    Attributes
    ----------
    margin : float
        Clearance [m] every footprint pair must keep at every predicted step (and the
        braking room left at the last one). Default 0.5 m.
    brake : float
        Deceleration [m/s^2] the ego is assumed able to brake with after the horizon
        (the MPC's bound, 0.5 g).
    reaction_time : float
        Seconds [s] of the closing speed counted before that braking begins: one decision
        period (0.5 s), which also covers the MPC braking more gently than ``brake`` at
        low speed.
    terminal_braking : bool
        Check the braking room at the last predicted state (step 3 of the module
        docstring). ``False`` checks contacts within the horizon only.
    braking_step : int or None
        The predicted step whose state must leave the braking room (None: the last, ``N``).
        ``5`` (the end of this decision) checks as late as possible; paired with the MPC's
        own SLOWER braking (``brake=3.9``, ``reaction_time=0.8``, measured) it intervenes later.
    dt : float
        Step [s] of the other vehicles' constant-velocity prediction; the ego's
        predictor uses the same (the simulation step).
    lane_half_width : float
        A vehicle whose lateral distance to the ego exceeds this [m] when the decision is
        taken is in another lane: a contact with it is a ``"merge"``.
    replacements : tuple of int
        The actions a replacement is chosen from, in tie-break order. RIGHT is not
        among them by default: on this road it only ever leads back to the
        acceleration lane, an unexpected decision (cost ``c_u``).
    unexpected_right : bool
        Replace RIGHT while merged (the paper's situation 2), as ``"unexpected"``.
    right_on_ramp : bool
        Treat RIGHT on the ramp as unexpected too (ours: there is no lane to the right, so
        it only costs ``c_u``). ``False``: only RIGHT while merged, as the paper.
    unexpected_replacement : int or None
        The action an unexpected RIGHT becomes when it is safe: IDLE, as the paper's
        situation 2 (default). ``None``: the safest action by the order above.
    predictor : str
        ``"mpc"`` (the MPC's prediction; the ego's own controller when it drives) or
        ``"simple"`` (constant velocity toward the decision's lane and speed).
    """

    margin: float = 0.5
    brake: float = 0.5 * G
    reaction_time: float = 0.5
    terminal_braking: bool = True
    braking_step: int | None = None
    dt: float = 0.1
    lane_half_width: float = 2.5
    replacements: tuple = (A.SLOWER, A.IDLE, A.FASTER, A.LEFT)
    unexpected_right: bool = True
    right_on_ramp: bool = True
    unexpected_replacement: int | None = A.IDLE
    predictor: str = "mpc"

    def __post_init__(self) -> None:
        for name in ("brake", "dt", "lane_half_width"):
            check_number(f"HorizonOptions.{name}", getattr(self, name), 0, open_low=True)
        for name in ("margin", "reaction_time"):
            check_number(f"HorizonOptions.{name}", getattr(self, name), 0)
        if self.braking_step is not None:
            check_integer("HorizonOptions.braking_step", self.braking_step, 1, expected="None or an integer >= 1")
        u = self.unexpected_replacement
        if u is not None and (not is_integer(u) or u not in A.ACTION_NAMES
                              or u == A.RIGHT):
            raise ValueError(f"HorizonOptions.unexpected_replacement={u!r}: expected None or an action index in "
                             "0..4 other than RIGHT")
        for name in ("terminal_braking", "unexpected_right", "right_on_ramp"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"HorizonOptions.{name}={getattr(self, name)!r}: expected True or False")
        reps = tuple(self.replacements) if isinstance(self.replacements, (tuple, list)) else ()
        if not reps or len(set(reps)) != len(reps) or any(
                not is_integer(a) or a not in A.ACTION_NAMES for a in reps):
            raise ValueError(f"HorizonOptions.replacements={self.replacements!r}: expected distinct action "
                             "indices in 0..4")
        object.__setattr__(self, "replacements", tuple(int(a) for a in reps))
        if self.predictor not in PREDICTORS:
            raise ValueError(f"HorizonOptions.predictor={self.predictor!r}: expected one of {list(PREDICTORS)}")


# ---------------------------------------------------------------- geometry (pure)

def rectangle_clearance(ego: np.ndarray, ego_size, others: np.ndarray, other_sizes: np.ndarray) -> np.ndarray:
    """Separating-axis clearance [m] of rotated rectangles, ego against each object, at each step.

    Parameters
    ----------
    ego : (N, 3) ego poses ``[x, y, phi]``.
    ego_size : ``(length, width)`` of the ego.
    others : (M, N, 3) poses of the other objects at the same steps.
    other_sizes : (M, 2) their ``(length, width)``.

    Returns
    -------
    (N, M) array: the largest gap between the projections of the two rectangles on
    their four edge normals. Positive iff they are disjoint; never above their
    Euclidean distance; negative values are a penetration depth.
    """
    ego = np.asarray(ego, dtype=float)
    others = np.asarray(others, dtype=float).reshape(-1, len(ego), 3)
    sizes = np.asarray(other_sizes, dtype=float).reshape(-1, 2)
    if others.shape[0] == 0:
        return np.zeros((len(ego), 0))
    e_u = np.stack([np.cos(ego[:, 2]), np.sin(ego[:, 2])], axis=-1)[None]  # (1, N, 2)
    e_v = np.stack([-e_u[..., 1], e_u[..., 0]], axis=-1)
    o_u = np.stack([np.cos(others[..., 2]), np.sin(others[..., 2])], axis=-1)  # (M, N, 2)
    o_v = np.stack([-o_u[..., 1], o_u[..., 0]], axis=-1)
    d = others[..., :2] - ego[None, :, :2]
    el, ew = 0.5 * float(ego_size[0]), 0.5 * float(ego_size[1])
    ol, ow = 0.5 * sizes[:, 0, None], 0.5 * sizes[:, 1, None]
    def dot(a, b):
        return np.sum(a * b, axis=-1)

    seps = [np.abs(dot(d, ax)) - el * np.abs(dot(e_u, ax)) - ew * np.abs(dot(e_v, ax))
            - ol * np.abs(dot(o_u, ax)) - ow * np.abs(dot(o_v, ax)) for ax in (e_u, e_v, o_u, o_v)]
    return np.max(np.stack(seps), axis=0).T  # (N, M)


def braking_room(ego_last: np.ndarray, ego_size, others_last: np.ndarray, other_sizes: np.ndarray,
                 other_vx: np.ndarray, brake: float, margin: float, reaction_time: float = 0.0) -> np.ndarray:
    """Room [m] left to brake behind each object ahead in the ego's lateral corridor (``inf`` elsewhere).

    ``gap - w t_r - w^2 / (2 brake) - margin`` with ``w`` the closing speed ``v_e - v_j`` when the ego
    is faster (``t_r``: ``reaction_time``), ``gap - margin`` otherwise,
    with ``gap`` the bumper-to-bumper distance along x at the last predicted state. Negative: the
    ego cannot brake in time at ``brake`` (the object keeps its speed; the obstacle stands).
    """
    ego_last = np.asarray(ego_last, dtype=float)
    others_last = np.asarray(others_last, dtype=float).reshape(-1, 3)
    sizes = np.asarray(other_sizes, dtype=float).reshape(-1, 2)
    dx = others_last[:, 0] - ego_last[0]
    gap = dx - 0.5 * (float(ego_size[0]) + sizes[:, 0])
    corridor = np.abs(others_last[:, 1] - ego_last[1]) < 0.5 * (float(ego_size[1]) + sizes[:, 1]) + margin
    closing = np.maximum(ego_last[2] * math.cos(ego_last[3]) - np.asarray(other_vx, dtype=float), 0.0)
    room = gap - closing * reaction_time - closing**2 / (2.0 * brake) - margin
    return np.where(corridor & (dx > 0), room, np.inf)


# ---------------------------------------------------------------- one action, assessed

@dataclass
class Assessment:
    """How one candidate action fares over the horizon.

    Attributes
    ----------
    action : the candidate.
    safe : no step within ``margin`` of an object and braking room left.
    contact_step : first step ``k`` (1..N) within ``margin`` of an object, ``N + 1`` when the
        only violation is the braking room, None when safe.
    gap : predicted minimum gap [m]: the smallest of ``clearance - margin`` over steps and
        objects and of the braking room (>= 0 iff safe).
    culprit : index into the shield's object list (vehicles, then obstacles) of the first
        contact, or None.
    situation : one of :data:`HORIZON_SITUATIONS` when unsafe, else None.
    """

    action: int
    safe: bool
    contact_step: int | None
    gap: float
    culprit: int | None = None
    situation: str | None = None

    def order_key(self, horizon: int) -> tuple:
        """Larger is better: safe first, then the latest contact, then the largest gap (to the
        centimetre, so that equal gaps go to the tie-break order, not to rounding noise)."""
        step = horizon + 2 if self.contact_step is None else self.contact_step
        return (self.safe, step, round(self.gap, 2))


@dataclass
class Scene:
    """The other objects as the shield sees them, predicted at constant velocity over ``N`` steps.

    ``poses`` (M, N, 3) at ``dt .. N dt``, ``sizes`` (M, 2), ``vx`` (M,), ``y0`` (M,),
    ``obstacle`` (M,) bool: a standing road object (the end of the acceleration lane).
    """

    poses: np.ndarray
    sizes: np.ndarray
    vx: np.ndarray
    y0: np.ndarray
    obstacle: np.ndarray

    @classmethod
    def from_env(cls, base, horizon: int, dt: float) -> Scene:
        vehicles, objects = list(base.traffic()), list(base.road.objects)
        items = vehicles + objects
        t = dt * np.arange(1, horizon + 1)
        if not items:
            z = np.zeros(0)
            return cls(np.zeros((0, horizon, 3)), np.zeros((0, 2)), z, z, np.zeros(0, bool))
        pos = np.array([o.position for o in items], dtype=float)
        head = np.array([float(o.heading) for o in items])
        speed = np.array([float(o.speed) if i < len(vehicles) else 0.0 for i, o in enumerate(items)])
        vel = speed[:, None] * np.stack([np.cos(head), np.sin(head)], axis=1)
        poses = np.empty((len(items), horizon, 3))
        poses[..., :2] = pos[:, None, :] + vel[:, None, :] * t[None, :, None]
        poses[..., 2] = head[:, None]
        sizes = np.array([(float(o.LENGTH), float(o.WIDTH)) for o in items])
        obstacle = np.arange(len(items)) >= len(vehicles)
        return cls(poses, sizes, vel[:, 0], pos[:, 1], obstacle)


def assess(action: int, predicted: np.ndarray, ego_now: np.ndarray, ego_size, scene: Scene,
           options: HorizonOptions = HorizonOptions()) -> Assessment:
    """Assess one action from its predicted ego states ``(N, 4)`` against ``scene`` (pure).

    ``ego_now``: the ego's current ``[x, y, v, phi]`` (classifies a contact as a merge when the
    object is in another lane now, as rear or front otherwise).
    """
    predicted = np.asarray(predicted, dtype=float)
    n = len(predicted)
    poses = predicted[:, [0, 1, 3]]
    clearance = rectangle_clearance(poses, ego_size, scene.poses[:, :n], scene.sizes) - options.margin
    gap = float(clearance.min()) if clearance.size else math.inf
    close = np.argwhere(clearance < 0)
    kb = n if options.braking_step is None else min(options.braking_step, n)
    room = (braking_room(predicted[kb - 1], ego_size, scene.poses[:, kb - 1], scene.sizes, scene.vx, options.brake,
                         options.margin, options.reaction_time)
            if options.terminal_braking and len(scene.sizes) else np.zeros(0))
    if room.size:
        gap = min(gap, float(room.min()))
    if len(close):
        k = int(close[:, 0].min())
        at_k = close[close[:, 0] == k, 1]
        j = int(at_k[np.argmin(clearance[k, at_k])])
        return Assessment(action, False, k + 1, gap, j, _kind(j, k, poses, ego_now, scene, options))
    if room.size and room.min() < 0:
        j = int(np.argmin(room))
        return Assessment(action, False, n + 1, gap, j, "obstacle" if scene.obstacle[j] else "front")
    return Assessment(action, True, None, gap)


def _kind(j: int, k: int, poses: np.ndarray, ego_now: np.ndarray, scene: Scene, options: HorizonOptions) -> str:
    if scene.obstacle[j]:
        return "obstacle"
    if abs(scene.y0[j] - float(ego_now[1])) > options.lane_half_width:
        return "merge"
    return "rear" if scene.poses[j, k, 0] < poses[k, 0] else "front"


def choose(raw: Assessment, candidates: list[Assessment], options: HorizonOptions, horizon: int) -> Assessment:
    """The assessment to execute: ``raw`` when safe, else the best candidate by the stated order."""
    if raw.safe:
        return raw
    best = None
    for c in candidates:  # max with ties to the earlier candidate (the order of ``replacements``)
        if best is None or c.order_key(horizon) > best.order_key(horizon):
            best = c
    return best if best is not None and best.order_key(horizon) > raw.order_key(horizon) else raw


# ---------------------------------------------------------------- the shield on an environment

@dataclass
class HorizonDecision:
    """What the horizon shield did with one decision.

    Attributes
    ----------
    raw, executed : the agent's action and the one executed.
    situation : why ``raw`` was replaced (one of :data:`HORIZON_SITUATIONS`), None when it is executed.
    chain : ``(situation,)`` when replaced, ``()`` otherwise (the paper's shield's field).
    unavoidable : no candidate was safe (the least unsafe one is executed).
    assessments : action -> :class:`Assessment`, for every action looked at.
    predicted : action -> (N, 4) predicted ego states.
    culprit : index into ``env.traffic() + env.road.objects`` of the raw action's first contact.
    reason : one line in words.
    """

    raw: int
    executed: int
    situation: str | None
    chain: tuple
    unavoidable: bool
    assessments: dict = field(default_factory=dict)
    predicted: dict = field(default_factory=dict)
    culprit: int | None = None
    reason: str = ""

    @property
    def replaced(self) -> bool:
        return self.executed != self.raw


class HorizonShield:
    """The horizon check with a predictor, applied to an environment's current state.

    Parameters
    ----------
    options : HorizonOptions, optional
    """

    def __init__(self, options: HorizonOptions | None = None) -> None:
        self.options = options if options is not None else HorizonOptions()
        if not isinstance(self.options, HorizonOptions):
            raise ValueError(f"options={options!r}: expected a HorizonOptions or None")
        # The paper's shield object only lends its choice of predictor object (the ego's own MPC).
        self._predictors = ActionShield(self.options.predictor, ShieldParams(dt=self.options.dt))

    def predictor_for(self, env):
        """The predictor object used on ``env`` (as the paper's shield chooses it)."""
        return self._predictors.predictor_for(env)

    def decide(self, env, action) -> HorizonDecision:
        """Check ``action`` in ``env``'s current state; the environment is not changed."""
        base = env.unwrapped
        opts = self.options
        raw = A.as_index(action)
        predictor = self.predictor_for(base)
        ego = base.vehicle
        ego_now = np.array([*ego.position, ego.speed, ego.heading], dtype=float)
        size = (float(ego.LENGTH), float(ego.WIDTH))
        predicted: dict[int, np.ndarray] = {}
        scene = None
        assessments: dict[int, Assessment] = {}

        def look(a: int) -> Assessment:
            nonlocal scene
            if a not in assessments:
                predicted[a] = np.asarray(base.predict_ego(a, predictor=predictor), dtype=float)
                if scene is None:
                    scene = Scene.from_env(base, len(predicted[a]), opts.dt)
                assessments[a] = assess(a, predicted[a], ego_now, size, scene, opts)
            return assessments[a]

        first = look(raw)
        if opts.unexpected_right and raw == A.RIGHT and (base.is_merged() or opts.right_on_ramp):
            n = len(predicted[raw])
            first = Assessment(raw, False, first.contact_step or n + 1, first.gap, first.culprit, "unexpected")
            assessments[raw] = first
            u = opts.unexpected_replacement
            if u is not None and look(u).safe:
                return HorizonDecision(raw, u, "unexpected", ("unexpected",), False, assessments, predicted,
                                       reason=f"unexpected: RIGHT {'while merged' if base.is_merged() else 'on the ramp'}"
                                              f" -> {A.ACTION_NAMES[u]} (minimum gap {assessments[u].gap:.1f} m)")
        if first.safe:
            return HorizonDecision(raw, raw, None, (), False, assessments, predicted,
                                   reason=f"{A.ACTION_NAMES[raw]} kept: no contact over the horizon "
                                          f"(minimum gap {first.gap:.1f} m)")
        candidates = [first if a == raw else look(a) for a in opts.replacements]
        best = choose(first, candidates, opts, len(predicted[raw]))
        unavoidable = not any(c.safe for c in candidates)
        replaced = best.action != raw
        return HorizonDecision(raw, best.action, first.situation if replaced else None,
                               (first.situation,) if replaced else (), unavoidable, assessments, predicted,
                               culprit=first.culprit, reason=_reason(first, best, unavoidable, len(predicted[raw])))

    def check(self, env, action) -> tuple[int, str | None]:
        """``(action to execute, situation or None)`` for ``action`` in ``env``'s current state."""
        d = self.decide(env, action)
        return d.executed, d.situation


def _reason(first: Assessment, best: Assessment, unavoidable: bool, horizon: int) -> str:
    name = A.ACTION_NAMES[first.action]
    when = ("beyond the horizon (no room to brake)" if first.contact_step > horizon
            else f"at step {first.contact_step}")
    head = (f"{first.situation}: {name} comes within the margin of object {first.culprit} {when}"
            if first.situation != "unexpected" else "unexpected: RIGHT while merged (the paper's situation 2)")
    if best.action == first.action:
        return head + f"; no safer action ({name} kept, minimum gap {first.gap:.1f} m)"
    tail = "no action is safe, the least unsafe" if unavoidable else "safest action"
    return head + f" -> {A.ACTION_NAMES[best.action]} ({tail}, minimum gap {best.gap:.1f} m)"


# ---------------------------------------------------------------- any agent, shielded

class HorizonShieldWrapper(ShieldWrapper):
    """A gymnasium wrapper: the agent's action goes in, the horizon shield's choice is executed.

    :class:`mergelab.sim.shield.ShieldWrapper`'s loop with another shield: ``info["shield"] =
    {"raw", "executed", "situation", "chain", "unavoidable", "gap"}`` at every step
    (``None`` after reset; ``situation`` is one of :data:`HORIZON_SITUATIONS` or None, ``gap`` the
    executed action's predicted minimum gap [m]); at the end of an episode
    ``info["shield_counts"] = {"situation_merge", "situation_rear", "situation_front",
    "situation_obstacle", "interventions", "no_safe_action", "decisions"}``.

    Parameters
    ----------
    env : an ``OnRampMergeEnv`` (possibly wrapped).
    options : HorizonOptions, optional; further keyword arguments override its fields,
        ``HorizonShieldWrapper(env, margin=1.0)``.
    shield : HorizonShield, optional (then no options may be given).
    """

    def __init__(self, env: gym.Env, options: HorizonOptions | None = None, shield: HorizonShield | None = None,
                 **overrides) -> None:
        from dataclasses import replace

        from mergelab.sim.env import OnRampMergeEnv

        if not isinstance(getattr(env, "unwrapped", None), OnRampMergeEnv):
            raise ValueError(f"env={env!r}; the horizon shield needs the merge scenario (mergelab/OnRampMerge-v0)")
        if shield is not None and (options is not None or overrides):
            raise ValueError("give either shield or options (and option overrides), not both")
        unknown = sorted(set(overrides) - set(HorizonOptions.__dataclass_fields__))
        if unknown:
            raise ValueError(f"unknown horizon shield option(s) {unknown}; allowed: "
                             f"{sorted(HorizonOptions.__dataclass_fields__)}")
        gym.utils.RecordConstructorArgs.__init__(self, options=options, shield=shield, **overrides)
        gym.Wrapper.__init__(self, env)
        if shield is None:
            shield = HorizonShield(replace(options or HorizonOptions(), **overrides))
        self.shield = shield
        self.last_decision: HorizonDecision | None = None
        self.episode_counts = self._zero_counts()

    @staticmethod
    def _zero_counts() -> dict[str, int]:
        return {**{f"situation_{s}": 0 for s in HORIZON_SITUATIONS}, "interventions": 0, "no_safe_action": 0,
                "decisions": 0}

    def _count(self, decision: HorizonDecision) -> None:
        super()._count(decision)
        self.episode_counts["no_safe_action"] += int(decision.unavoidable)

    def _report(self, decision: HorizonDecision) -> dict:
        return {**super()._report(decision), "unavoidable": decision.unavoidable,
                "gap": float(decision.assessments[decision.executed].gap)}


def wrap_shield(env: gym.Env, shield: str, params: ShieldParams | None = None,
                options: HorizonOptions | None = None) -> gym.Wrapper:
    """``env`` in the shield named ``shield`` (:data:`~mergelab.sim.shield_names.SHIELDS`).

    ``"mpc"`` / ``"simple"``: the paper's rules (:class:`~mergelab.sim.shield.ShieldWrapper`
    with that predictor and ``params``); ``"horizon"``: :class:`HorizonShieldWrapper` with ``options``.
    """
    if shield not in SHIELDS:
        raise ValueError(f"shield={shield!r}: expected one of {list(SHIELDS)}")
    if shield == "horizon":
        return HorizonShieldWrapper(env, options=options)
    return ShieldWrapper(env, predictor=shield, params=params)


__all__ = ["HORIZON_SITUATIONS", "Assessment", "HorizonDecision", "HorizonOptions", "HorizonShield",
           "HorizonShieldWrapper", "Scene", "assess", "braking_room", "choose", "rectangle_clearance",
           "wrap_shield"]
