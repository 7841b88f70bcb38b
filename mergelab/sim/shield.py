"""The action shielding module (paper §V-B, Algorithm 3 and Theorem 1; docs/modelling.md#shield).

Before a decision is executed it is pre-executed by a predictor (the MPC's
``predict``, or a constant-velocity ``simple`` one) and checked against the other
vehicles' constant-velocity predictions. Three situations replace it:

1. **LEFT into a predicted collision** -> SLOWER: for some vehicle ``i``,
   ``x_i(0) <= x_e^sigma(LEFT) <= x_i(N)`` with ``x_i(N) = x_i(0) + N v_i dt``,
   and ``|y_e^sigma(LEFT) - y_i| <= d_y`` (:func:`mergelab.core.costs.predicted_collision`).
2. **RIGHT when merged** -> IDLE (an unexpected decision).
3. **FASTER or IDLE beside the vehicle occupying the target lane** -> SLOWER:
   not merged and ``|x_e^sigma(a) - x_obj| <= d_x``, ``x_obj`` the main-lane
   vehicle nearest to the ego's predicted position (both taken ``sigma`` steps ahead).

The module reads top to bottom: parameters, the three pure rules, how they
combine (priorities), :class:`ActionShield` (rules + predictor + an environment),
:class:`ShieldWrapper` (any agent, shielded). The Monte-Carlo check of Theorem 1
(``Q_c(s, a_safe) < Q_c(s, a_raw)``) is ``mergestudy.studies.theorem1.check_theorem1``, a study.

**Priorities.** Each rule looks at its own actions (LEFT; RIGHT; FASTER and
IDLE), so on one action at most one rule can fire. A replacement is checked
again by the same rules, in the order 1, 2, 3, until none fires; the reported
``situation`` is the first rule of that chain (the one that rejected the
agent's action) and ``chain`` lists them all. With mergelab's reading of the rules no
replacement is ever replaced (SLOWER is no rule's trigger, and IDLE from
situation 2 comes with ``merged``, which situation 3 excludes). With the
paper's literal situation 3 (``situation3_unmerged_only=False``: its set Omega_3
has no "not merged") RIGHT while merged becomes IDLE by situation 2 and then
SLOWER by situation 3 when a vehicle is within ``d_x`` ahead or behind, chain
``(2, 3)``. The paper's Algorithm 3 tests every rule on the raw action only and
would execute that IDLE.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np

from mergelab.core import actions as A
from mergelab.core import costs
from mergelab.core.checks import check_integer, check_number
from mergelab.sim.predictors import SimplePredictor, others_constant_velocity, sigma_row
from mergelab.sim.shield_names import PREDICTORS

SITUATIONS = (1, 2, 3)
"""The situations, in the order (priority) in which they are checked."""
TRIGGERS = {1: (A.LEFT,), 2: (A.RIGHT,), 3: (A.FASTER, A.IDLE)}
"""The actions each situation looks at."""
REPLACEMENT = {1: A.SLOWER, 2: A.IDLE, 3: A.SLOWER}
"""The safe action each situation puts in place of the agent's."""


@dataclass(frozen=True)
class ShieldParams:
    """Parameters of the shield (docs/modelling.md#shield defaults).

    Attributes
    ----------
    sigma : int
        Index of the predicted ego state the rules read: ``sigma`` steps ahead,
        0.5 s for 5 steps of 0.1 s.
    horizon : int
        ``N``, steps of prediction (ego and others).
    d_y : float
        Lateral distance [m] within which the ego's predicted position overlaps a vehicle (situation 1).
    d_x : float
        Longitudinal distance [m] within which the ego is beside the target-lane vehicle (situation 3).
    dt : float
        Step of the predictions [s] (the simulation step).
    target_lane_y : float
        Lateral position [m] of the target (main) lane's centre.
    lane_half_width : float
        A vehicle with ``|y - target_lane_y| <= lane_half_width`` is in the target lane [m].
    situation3_unmerged_only : bool
        mergelab's reading (docs/modelling.md#shield): situation 3 applies only while the ego is not merged. ``False`` is the
        paper's literal set Omega_3 (no such condition).
    """

    sigma: int = 5
    horizon: int = 10
    d_y: float = 2.0
    d_x: float = 5.0
    dt: float = 0.1
    target_lane_y: float = 0.0
    lane_half_width: float = 2.5
    situation3_unmerged_only: bool = True

    def __post_init__(self) -> None:
        for name in ("sigma", "horizon"):
            check_integer(f"ShieldParams.{name}", getattr(self, name), 1)
        if self.sigma > self.horizon:
            raise ValueError(f"ShieldParams.sigma={self.sigma} must be in 1..horizon={self.horizon}")
        for name in ("d_y", "d_x", "dt", "lane_half_width"):
            check_number(f"ShieldParams.{name}", getattr(self, name), 0, open_low=True)


# ---------------------------------------------------------------- the three rules

def situation_1(action: int, ego_x_sigma: float, ego_y_sigma: float, others: dict,
                params: ShieldParams = ShieldParams()) -> bool:
    """LEFT whose predicted position ``sigma`` steps ahead lies in a vehicle's swept stretch.

    Parameters
    ----------
    action : the agent's decision.
    ego_x_sigma, ego_y_sigma : the ego's predicted position ``sigma`` steps ahead *under LEFT*.
    others : constant-velocity predictions ``{"x0", "xN", "y0"}`` of the other vehicles.
    """
    return action == A.LEFT and costs.predicted_collision(
        ego_x_sigma, ego_y_sigma, others["x0"], others["xN"], others["y0"], params.d_y)


def situation_2(action: int, merged: bool) -> bool:
    """RIGHT while merged: back toward the acceleration lane, an unexpected decision."""
    return action == A.RIGHT and bool(merged)


def target_lane_x(others: dict, params: ShieldParams = ShieldParams()) -> np.ndarray:
    """Predicted x, ``sigma`` steps ahead at constant velocity, of the vehicles in the target lane."""
    x0, y0, vx = (np.asarray(others[k], dtype=float) for k in ("x0", "y0", "vx"))
    in_lane = np.abs(y0 - params.target_lane_y) <= params.lane_half_width
    return x0[in_lane] + params.sigma * vx[in_lane] * params.dt


def adjacent_vehicle(ego_x_sigma: float, target_x: np.ndarray) -> int | None:
    """Index (into ``target_x``) of the target-lane vehicle nearest to the ego's predicted x, or None."""
    target_x = np.asarray(target_x, dtype=float)
    if target_x.size == 0:
        return None
    return int(np.argmin(np.abs(target_x - ego_x_sigma)))


def situation_3(action: int, merged: bool, ego_x_sigma: float, target_x: np.ndarray,
                params: ShieldParams = ShieldParams()) -> bool:
    """FASTER or IDLE, not merged, and ``|x_e^sigma(a) - x_obj| <= d_x``.

    Parameters
    ----------
    action : the agent's decision.
    merged : whether the ego is on the main lane.
    ego_x_sigma : the ego's predicted x ``sigma`` steps ahead *under this action*.
    target_x : predicted x (same instant) of the target-lane vehicles, :func:`target_lane_x`.
    """
    if action not in TRIGGERS[3] or (merged and params.situation3_unmerged_only):
        return False
    i = adjacent_vehicle(ego_x_sigma, target_x)
    return i is not None and abs(ego_x_sigma - float(np.asarray(target_x)[i])) <= params.d_x


# ---------------------------------------------------------------- combining them

def first_situation(action: int, *, merged: bool, position_at_sigma: Callable[[int], tuple[float, float]],
                    others: dict, params: ShieldParams = ShieldParams()) -> int | None:
    """The first situation (order 1, 2, 3) that fires on ``action``, or None.

    ``position_at_sigma(a) -> (x, y)`` predicts the ego ``sigma`` steps ahead under
    ``a``; it is called only when a rule needs it.
    """
    if action == A.LEFT:
        x, y = position_at_sigma(A.LEFT)
        if situation_1(action, x, y, others, params):
            return 1
    if situation_2(action, merged):
        return 2
    if action in TRIGGERS[3] and not (merged and params.situation3_unmerged_only):
        x, _ = position_at_sigma(action)
        if situation_3(action, merged, x, target_lane_x(others, params), params):
            return 3
    return None


def shield_action(action: int, *, merged: bool, position_at_sigma: Callable[[int], tuple[float, float]],
                  others: dict, params: ShieldParams = ShieldParams()) -> tuple[int, tuple[int, ...]]:
    """Apply the rules until none fires: returns ``(safe_action, chain of situations)``.

    Pure given ``position_at_sigma``. The chain is empty when the action is kept.
    """
    a, chain = A.as_index(action), []
    while (s := first_situation(a, merged=merged, position_at_sigma=position_at_sigma,
                                others=others, params=params)) is not None:
        if s in chain:  # cannot happen with these rules; guards against an edited table
            raise RuntimeError(f"shield rules cycle on chain {chain + [s]}")
        chain.append(s)
        a = REPLACEMENT[s]
    return a, tuple(chain)


# ---------------------------------------------------------------- the shield on an environment

@dataclass
class ShieldDecision:
    """What the shield did with one decision (for the wrapper, the lesson and the widget).

    Attributes
    ----------
    raw, executed : the agent's action and the one to execute.
    situation : the first situation that fired, or None.
    chain : every situation that fired, in order.
    predicted : the predicted ego states (N, 4) for every action the rules looked at.
    others : the other vehicles' constant-velocity predictions ``{"x0", "y0", "vx", "xN"}``.
    merged : whether the ego was on the main lane.
    culprit : index (into ``env.traffic()``) of the vehicle that made the first situation fire, or None.
    reason : one line in words.
    """

    raw: int
    executed: int
    situation: int | None
    chain: tuple[int, ...]
    predicted: dict[int, np.ndarray]
    others: dict[str, np.ndarray]
    merged: bool
    culprit: int | None = None
    reason: str = ""

    @property
    def replaced(self) -> bool:
        return self.situation is not None


class ActionShield:
    """The three rules with a predictor, applied to an environment's current state.

    Parameters
    ----------
    predictor : "mpc" or "simple"
        ``mpc``: the MPC's ``predict``. The MPC object is the ego's own controller
        when the environment drives the ego with an MPC (docs/modelling.md#mpc: one object for
        both), else the environment's MPC predictor when it has one, else one the
        shield builds from the environment's ``config["mpc"]``.
        ``simple``: :class:`mergelab.sim.predictors.SimplePredictor` (constant velocity
        toward the action's target lane and reference speed).
    params : ShieldParams, optional
    """

    def __init__(self, predictor: str = "mpc", params: ShieldParams | None = None) -> None:
        if predictor not in PREDICTORS:
            raise ValueError(f"predictor={predictor!r}: expected one of {list(PREDICTORS)}")
        self.params = params if params is not None else ShieldParams()
        if not isinstance(self.params, ShieldParams):
            raise ValueError(f"params={params!r}: expected a ShieldParams or None")
        self.predictor_name = predictor
        self._simple = SimplePredictor(horizon=self.params.horizon, dt=self.params.dt)
        self._own_mpc = None

    def predictor_for(self, env):
        """The predictor object used on ``env`` (see the class docstring)."""
        if self.predictor_name == "simple":
            return self._simple
        from mergelab.sim.mpc import MPC, MPCConfig

        base = env.unwrapped
        for candidate in (getattr(base.vehicle, "controller", None), getattr(base, "predictor", None)):
            if isinstance(candidate, MPC):
                return candidate
        if self._own_mpc is None:
            self._own_mpc = MPC(MPCConfig(**base.config.get("mpc", {})))
        return self._own_mpc

    def decide(self, env, action) -> ShieldDecision:
        """Check ``action`` in ``env``'s current state; the environment is not changed."""
        base = env.unwrapped
        p = self.params
        raw = A.as_index(action)
        predictor = self.predictor_for(base)
        predicted: dict[int, np.ndarray] = {}

        def position_at_sigma(a: int) -> tuple[float, float]:
            if a not in predicted:
                states = np.asarray(base.predict_ego(a, predictor=predictor), dtype=float)
                if states.shape[0] < p.sigma:
                    raise ValueError(f"predictor returned {states.shape[0]} states; sigma={p.sigma} needs more")
                predicted[a] = states
            x, y = sigma_row(predicted[a], p.sigma)[:2]
            return float(x), float(y)

        traffic = base.traffic()
        others = others_constant_velocity(traffic, p.horizon, p.dt)
        merged = bool(base.is_merged())
        executed, chain = shield_action(raw, merged=merged, position_at_sigma=position_at_sigma,
                                        others=others, params=p)
        situation = chain[0] if chain else None
        culprit, reason = _explain(raw, situation, merged, position_at_sigma, others, p)
        return ShieldDecision(raw=raw, executed=executed, situation=situation, chain=chain,
                              predicted=predicted, others=others, merged=merged, culprit=culprit,
                              reason=reason)

    def check(self, env, action) -> tuple[int, int | None]:
        """``(safe_action, situation or None)`` for ``action`` in ``env``'s current state."""
        d = self.decide(env, action)
        return d.executed, d.situation


def _explain(raw, situation, merged, position_at_sigma, others, p) -> tuple[int | None, str]:
    name = A.ACTION_NAMES[raw]
    if situation is None:
        return None, f"{name} kept: no situation fires"
    if situation == 2:
        return None, "situation 2: RIGHT while merged is an unexpected decision -> IDLE"
    x, y = position_at_sigma(raw)
    if situation == 1:
        lo = np.minimum(others["x0"], others["xN"])
        hi = np.maximum(others["x0"], others["xN"])
        hit = np.flatnonzero((lo <= x) & (x <= hi) & (np.abs(y - others["y0"]) <= p.d_y))
        i = int(hit[np.argmin(np.abs(others["x0"][hit] - x))])
        return i, (f"situation 1: LEFT puts the ego at x={x:.1f}, y={y:.1f} in {p.sigma * p.dt:.1f} s, inside "
                   f"the stretch [{lo[i]:.1f}, {hi[i]:.1f}] vehicle {i} sweeps (|dy| = {abs(y - others['y0'][i]):.1f}"
                   f" <= {p.d_y}) -> SLOWER")
    in_lane = np.flatnonzero(np.abs(others["y0"] - p.target_lane_y) <= p.lane_half_width)
    tx = target_lane_x(others, p)
    j = adjacent_vehicle(x, tx)
    return int(in_lane[j]), (f"situation 3: {name} puts the ego at x={x:.1f}, {abs(x - tx[j]):.1f} m from "
                             f"target-lane vehicle {int(in_lane[j])} (<= d_x = {p.d_x}) -> SLOWER")


# ---------------------------------------------------------------- any agent, shielded

class ShieldWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A gymnasium wrapper: the agent's action goes in, the shield's safe action is executed.

    ``info["shield"] = {"raw", "executed", "situation", "chain"}`` at every step
    (``None`` after reset). At the end of an episode (terminated or truncated),
    ``info["shield_counts"] = {"situation_1", "situation_2", "situation_3",
    "interventions", "decisions"}`` counts that episode's interventions. Training
    code stores ``info["shield"]["executed"]`` (paper Algorithm 2, line 9).

    Parameters
    ----------
    env : an ``OnRampMergeEnv`` (possibly wrapped).
    predictor : "mpc" or "simple", used when ``shield`` is not given.
    params : ShieldParams, used when ``shield`` is not given; default: the defaults with the
        environment's own ``sigma`` and ``horizon``, so that the rules read the same predicted state
        as the cost ``c_r`` (paper §VIII-C varies sigma for both). Where the environment's config
        sets ``shield_sigma`` (beyond the paper, off by default), the rules read that many steps
        ahead instead, and ``c_r`` keeps ``sigma``: the shield's look-ahead then changes alone.
    shield : ActionShield, optional.
    """

    def __init__(self, env: gym.Env, predictor: str = "mpc", params: ShieldParams | None = None,
                 shield: ActionShield | None = None) -> None:
        from mergelab.sim.env import OnRampMergeEnv

        if not isinstance(getattr(env, "unwrapped", None), OnRampMergeEnv):
            raise ValueError(f"env={env!r}; the shield needs the merge scenario (mergelab/OnRampMerge-v0), "
                             "whose predictions and geometry it reads")
        gym.utils.RecordConstructorArgs.__init__(self, predictor=predictor, params=params, shield=shield)
        gym.Wrapper.__init__(self, env)
        if shield is None and params is None:
            cfg = env.unwrapped.config
            sigma = cfg.get("shield_sigma")
            params = ShieldParams(sigma=int(cfg["sigma"] if sigma is None else sigma), horizon=int(cfg["horizon"]))
        self.shield = shield if shield is not None else ActionShield(predictor, params)
        self.last_decision: ShieldDecision | None = None
        self.episode_counts = self._zero_counts()

    @staticmethod
    def _zero_counts() -> dict[str, int]:
        return {"situation_1": 0, "situation_2": 0, "situation_3": 0, "interventions": 0, "decisions": 0}

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.episode_counts = self._zero_counts()
        self.last_decision = None
        info["shield"] = None
        return obs, info

    def step(self, action):
        raw = A.as_index(np.asarray(action).reshape(()).item() if np.size(action) == 1 else action)
        decision = self.shield.decide(self.env.unwrapped, raw)
        self.last_decision = decision
        obs, reward, terminated, truncated, info = self.env.step(decision.executed)
        self._count(decision)
        info["shield"] = self._report(decision)
        if terminated or truncated:
            info["shield_counts"] = dict(self.episode_counts)
        return obs, reward, terminated, truncated, info

    def _count(self, decision) -> None:
        """Add one decision to the episode's counts."""
        counts = self.episode_counts
        counts["decisions"] += 1
        if decision.situation is not None:
            counts[f"situation_{decision.situation}"] += 1
            counts["interventions"] += 1

    def _report(self, decision) -> dict:
        """``info["shield"]`` of one decision."""
        return {"raw": decision.raw, "executed": decision.executed, "situation": decision.situation,
                "chain": list(decision.chain)}
