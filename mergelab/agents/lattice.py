"""A Frenet-frame lattice planner in the manner of Werling et al. (2010), tracked by the MPC.

The paper's non-learning baseline (docs/modelling.md#methods). Every decision (2 Hz) it plans in
the Frenet frame of the main line, which is straight along x: ``s = x``,
``d = y`` (the main lane is ``d = 0``, the acceleration lane ``d = 5``):

1. **Sample** end times ``T``, end speeds ``v_T`` and lateral manoeuvres: *stay*
   in the current lane, or *merge* (``d_T = 0``) starting at one of the next
   decision times ``t_lc`` and lasting ``T_lat``.
2. **Longitudinal**: a quartic ``s(t)`` from ``(s0, v0, a0)`` to ``(v_T, 0)`` at ``T``
   (Werling's velocity keeping), then constant speed up to the horizon.
   **Lateral** (merges): a quintic ``d(t)`` from ``(d0, d0', d0'')`` (the lane
   centre with zero rates when ``t_lc > 0``) to ``(0, 0, 0)``; before ``t_lc``
   and for *stay* the ego follows its lane's centre line.
3. **Check** every candidate at 0.1 s steps over the horizon (numpy, candidates
   x vehicles x time): ``|s''| <= a_max``, ``|d''| <= a_lat_max``, curvature
   ``<= kappa_max``, no reversing; no overlap of the ego's rectangle (plus
   margins) with the other vehicles' constant-velocity rectangles; on the road:
   a merge starts inside the merge zone, and the ego has left the
   acceleration lane before its end (``merge_end - road_margin``).
4. **Cost** ``J = k_j (int s'''^2 + int d'''^2) + k_t (T + t_lc + T_lat)
   + k_d d_T^2 + k_v (v_T - v_des)^2`` (Werling's jerk, time and offset terms;
   ``d_T`` is the end offset from the main lane, so merging is preferred); the
   least-cost feasible candidate wins.
5. **Track** it with the MPC. The environment takes high-level action indices
   and its MPC tracks a lane centre at a reference speed, so the plan is
   turned into the decision whose MPC prediction follows it: ``LEFT`` when the
   chosen candidate starts its lane change now, otherwise whichever of
   ``FASTER`` / ``IDLE`` / ``SLOWER`` the MPC predicts (``env.predict_ego``)
   to follow the plan's speeds most closely over the MPC's 1 s horizon.
   ``LEFT`` holds the current speed (``v_r = v``), so the candidates that
   change lane *now* are sampled with the speed held for one decision before
   their quartic starts: what is checked is what will be executed.
   No feasible candidate: ``SLOWER`` (brake, keep the lane), counted in
   ``fallbacks``; except that once the ego is in (or entering) the main lane
   the planner first tries again ignoring the followers, because braking in
   front of a closing follower is the worst choice there.

Two deliberate departures from a textbook Werling planner, because the tracker
is the MPC of docs/modelling.md#mpc and not a trajectory follower:

* the MPC changes lane in about 1 s (faster than any quintic within the
  lateral bound), so for the collision test a merging ego **claims the target
  lane from the start of its lane change**: its lateral extent spans from the
  main lane's centre to its planned ``d(t)``;
* a follower (a vehicle behind the ego when it enters the main lane) is an
  IDM vehicle that brakes for the ego once the ego is in its lane, so it is
  checked at constant velocity only up to ``follower_reaction`` seconds after
  the lane entry; vehicles ahead are checked over the whole horizon.

The planner reads the scene only through the environment's public accessors
(``vehicle`` and its position, speed, heading, acceleration and target lane,
``traffic_arrays``, ``is_merged``, ``in_merge_zone``, ``average_speed``,
``predict_ego``, ``geometry``). It uses no torch.

Reference: M. Werling, J. Ziegler, S. Kammel, S. Thrun, "Optimal trajectory
generation for dynamic street scenarios in a Frenet frame", ICRA 2010.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from mergelab.agents.frenet import quartic_longitudinal, quintic_lateral, ramp_centre
from mergelab.core import actions as A
from mergelab.core.checks import check_number
from mergelab.core.dynamics import G
from mergelab.sim.env import MAIN_EDGES


@dataclass
class LatticeConfig:
    """Sample grids, bounds and cost weights of the lattice planner.

    Attributes
    ----------
    end_times : tuple of float
        Longitudinal end times ``T`` [s] of the quartic (Werling samples
        1.5..4 s on highways).
    end_speeds : tuple of float
        End speeds ``v_T`` [m/s]: 0..30 m/s every 2 m/s, so the grid covers
        stopping, the traffic's U[17, 27] and the speed limit 30.
    lateral_times : tuple of float
        Durations ``T_lat`` [s] of the merge quintic. A 5 m lane change within
        ``a_lat_max = 0.5 g`` needs ``T_lat >= 2.5 s`` (peak ``5.77 * 5 / T^2``).
    merge_delays : tuple of float
        Start times ``t_lc`` [s] of the lane change, on the decision grid
        (0 = now, the decision is ``LEFT``); later starts let the planner
        line up with a gap from the ramp and wait for it in the merge zone.
    committed_time : float
        Once the lane change has started (target lane = main lane), the rest of
        it is the MPC's; the planner models it as a quintic to ``d = 0`` over
        this time [s] (the MPC settles a 5 m lane change in about 1 s).
    horizon : float
        Length of every checked trajectory [s]; after ``T`` the speed is held.
    dt : float
        Time step of the checks and of the returned trajectory [s].
    decision_period : float
        Time between decisions [s] (the environment's 2 Hz).
    a_max : float
        Bound on ``|s''|`` [m/s^2] (docs/modelling.md#mpc: 0.5 g, the MPC's bound).
    a_lat_max : float
        Bound on ``|d''|`` during a planned lane change [m/s^2] (0.5 g).
    kappa_max : float
        Bound on the path curvature [1/m]: the kinematic bicycle's
        ``sin(beta_max) / l_r`` with ``delta_max = pi/8``, ``l_f = l_r = 2.5 m``.
    length, width : float
        Vehicle rectangle [m] (highway-env's 5 x 2), for the ego and the others.
    margin_x : float
        Extra bumper distance required to every other vehicle [m].
    time_gap : float
        Extra distance per m/s of the rear vehicle's speed [s]: the longitudinal
        margin is ``margin_x + time_gap * v_rear``.
    margin_y : float
        Extra lateral clearance [m] (the lanes are 5 m apart, cars 2 m wide).
    follower_reaction : float
        How long after the ego's lane entry a follower is checked at constant
        velocity [s]; afterwards its IDM brakes for the ego.
    road_margin : float
        The ego must be off the acceleration lane (``d <= lane_width / 2``)
        before ``merge_end - road_margin`` [m]; a *stay* candidate on the
        acceleration lane must not pass that point.
    entry_margin : float
        A delayed lane change must start at least this far inside the merge
        zone [m] (LEFT only exists on the acceleration lane).
    k_j, k_t, k_d, k_v : float
        Cost weights: jerk integrals [s^5/m^2], time [1/s], squared end
        offset from the main lane [1/m^2], squared end-speed error [s^2/m^2].
    desired_speed : float or None
        ``v_des`` [m/s] (default 25, inside the traffic's U[17, 27] and below the
        limit 30). ``None`` takes the traffic's ``env.average_speed()`` (what the
        reward ``r_v`` compares with), but that feeds back: followers braking for
        the merged ego lower the average, the ego slows further, and episodes
        stall on the main lane; a fixed target does not.
    """

    end_times: tuple = (1.5, 2.0, 2.5, 3.0, 4.0)
    end_speeds: tuple = tuple(float(v) for v in range(0, 31, 2))
    lateral_times: tuple = (2.5, 3.0, 4.0)
    merge_delays: tuple = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
    committed_time: float = 1.0
    horizon: float = 6.0
    dt: float = 0.1
    decision_period: float = 0.5
    a_max: float = 0.5 * G
    a_lat_max: float = 0.5 * G
    kappa_max: float = 0.081
    length: float = 5.0
    width: float = 2.0
    margin_x: float = 2.0
    time_gap: float = 0.3
    margin_y: float = 0.5
    follower_reaction: float = 1.5
    road_margin: float = 8.0
    entry_margin: float = 1.0
    k_j: float = 0.1
    k_t: float = 1.0
    k_d: float = 1.0
    k_v: float = 0.5
    desired_speed: float | None = 25.0

    def __post_init__(self) -> None:
        for name in ("end_times", "end_speeds", "lateral_times", "merge_delays"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or not all(math.isfinite(v) for v in values):
                raise ValueError(f"{name}={getattr(self, name)!r}: expected a non-empty tuple of finite numbers")
            setattr(self, name, values)
        for name in ("horizon", "dt", "decision_period", "a_max", "a_lat_max", "kappa_max", "length",
                     "width", "committed_time"):
            check_number(name, getattr(self, name), 0, open_low=True)
        for name in ("margin_x", "time_gap", "margin_y", "follower_reaction", "road_margin", "entry_margin",
                     "k_j", "k_t", "k_d", "k_v"):
            check_number(name, getattr(self, name), 0)
        if min(self.end_times) <= 0 or max(self.end_times) > self.horizon:
            raise ValueError(f"end_times={self.end_times!r}: expected times in (0, horizon={self.horizon}]")
        if min(self.lateral_times) <= 0:
            raise ValueError(f"lateral_times={self.lateral_times!r}: expected times > 0")
        if min(self.end_speeds) < 0:
            raise ValueError(f"end_speeds={self.end_speeds!r}: expected speeds >= 0 (no reversing)")
        if min(self.merge_delays) < 0 or max(self.merge_delays) >= self.horizon:
            raise ValueError(f"merge_delays={self.merge_delays!r}: expected times in [0, horizon={self.horizon})")
        if self.desired_speed is not None and not (math.isfinite(self.desired_speed) and self.desired_speed >= 0):
            raise ValueError(f"desired_speed={self.desired_speed!r}: expected None or a finite speed >= 0")


@dataclass
class Plan:
    """The outcome of one planning step.

    Attributes
    ----------
    t, s, d, v, a : (n_t,) arrays
        The chosen trajectory: time [s], Frenet ``s = x`` [m], ``d = y`` [m],
        speed ``s'`` [m/s], acceleration ``s''`` [m/s^2]. Empty when no
        candidate is feasible.
    cost : float
        Its cost ``J`` (``inf`` when none is feasible).
    n_candidates, n_feasible : int
        Candidates sampled and candidates that passed every check.
    planning_time_s : float
        Wall time of the whole decision (lattice and the action mapping) [s].
    reason : str
        ``"merge now"``, ``"merge later"``, ``"stay"``, ``"committed"`` (the lane
        change is under way), ``"on main lane"`` or ``"no feasible candidate"``.
    action : int
        The decision handed to the environment (:mod:`mergelab.core.actions`).
    merges : bool
        The chosen candidate changes lane onto the main lane.
    merge_time : float or None
        Its lane-change start ``t_lc`` [s] (``None`` when it does not merge).
    end_time, end_speed : float
        Its ``T`` [s] and ``v_T`` [m/s] (``nan`` when none is feasible).
    rejected : dict
        How many candidates each check rejected (a candidate may fail several).
    """

    t: np.ndarray
    s: np.ndarray
    d: np.ndarray
    v: np.ndarray
    a: np.ndarray
    cost: float
    n_candidates: int
    n_feasible: int
    planning_time_s: float
    reason: str
    action: int
    merges: bool = False
    merge_time: float | None = None
    end_time: float = float("nan")
    end_speed: float = float("nan")
    rejected: dict = field(default_factory=dict)


# --- the planner -------------------------------------------------------------------

class LatticePlanner:
    """Werling-style Frenet lattice planner; a policy ``planner(env) -> action``.

    Parameters
    ----------
    config : LatticeConfig, optional
        Sample grids, bounds and weights (defaults documented there).

    Attributes
    ----------
    planning_times : list of float
        Wall time of every decision [s] (see :meth:`timing`).
    fallbacks : int
        Decisions with no feasible candidate (answered with ``SLOWER``).
    decisions : int
        Decisions taken.
    last_plan : Plan or None
        The most recent plan.
    """

    def __init__(self, config: LatticeConfig | None = None) -> None:
        if config is not None and not isinstance(config, LatticeConfig):
            raise ValueError(f"config={config!r}: expected a LatticeConfig or None")
        self.config = config or LatticeConfig()
        c = self.config
        self.t = np.round(np.arange(0.0, c.horizon + c.dt / 2, c.dt), 10)
        T, V = np.meshgrid(np.array(c.end_times), np.array(c.end_speeds), indexing="ij")
        self._lon_T, self._lon_v = T.ravel(), V.ravel()
        self.planning_times: list[float] = []
        self.fallbacks = 0
        self.decisions = 0
        self.last_plan: Plan | None = None

    # ------------------------------------------------------------- interface
    def __call__(self, env) -> int:
        """Plan and return the decision (a :mod:`mergelab.core.actions` index); ``env`` is the unwrapped env."""
        return self.plan(env).action

    def reset_stats(self) -> None:
        """Forget the timing and fallback statistics."""
        self.planning_times.clear()
        self.fallbacks = 0
        self.decisions = 0

    def timing(self) -> dict[str, float]:
        """Planning time per decision: ``mean``, ``median``, ``p95``, ``max`` [s] and ``n``."""
        x = np.asarray(self.planning_times, dtype=float)
        if not len(x):
            return {"n": 0, "mean": float("nan"), "median": float("nan"), "p95": float("nan"), "max": float("nan")}
        return {"n": int(len(x)), "mean": float(x.mean()), "median": float(np.median(x)),
                "p95": float(np.percentile(x, 95)), "max": float(x.max())}

    # -------------------------------------------------------------- planning
    def plan(self, env) -> Plan:
        """Sample, check and rank the candidates in the current scene; choose the decision.

        Parameters
        ----------
        env : OnRampMergeEnv
            The *unwrapped* environment (read through its public accessors).

        Returns
        -------
        Plan
        """
        start = time.perf_counter()
        c, t = self.config, self.t
        g = env.geometry
        ego = env.vehicle
        state = dict(s0=float(ego.position[0]), d0=float(ego.position[1]),
                     v0=float(ego.speed * math.cos(ego.heading)), d1=float(ego.speed * math.sin(ego.heading)),
                     a0=float(np.clip(getattr(ego, "action", {}).get("acceleration", 0.0), -c.a_max, c.a_max)))
        v_des = c.desired_speed if c.desired_speed is not None else env.average_speed()
        target = tuple(ego.target_lane_index)
        if target[2] == 0 and tuple(target[:2]) in MAIN_EDGES:
            mode = "on main lane" if env.is_merged() else "committed"
        else:
            mode = "ramp"
        traffic = env.traffic_arrays()

        # families of candidates: (longitudinal set, lateral set)
        lon = quartic_longitudinal(state["s0"], state["v0"], state["a0"], self._lon_T, self._lon_v, t)
        families = [(lon, self._lateral(mode, state, g, now=False))]
        if mode == "ramp" and env.in_merge_zone():  # LEFT now: the speed is held for one decision
            held = quartic_longitudinal(state["s0"], state["v0"], state["a0"], self._lon_T, self._lon_v, t,
                                        hold=c.decision_period)
            families.append((held, self._lateral(mode, state, g, now=True)))
        results = [self._evaluate(lon_set, lat, mode, g, v_des, traffic, check_followers=True)
                   for lon_set, lat in families]
        n_candidates = sum(r["feasible"].size for r in results)
        n_feasible = sum(int(r["feasible"].sum()) for r in results)
        note = ""
        if n_feasible == 0 and mode != "ramp":
            # in the main lane the followers' IDM already brakes for the ego: ignore them rather than brake
            results = [self._evaluate(lon_set, lat, mode, g, v_des, traffic, check_followers=False)
                       for lon_set, lat in families]
            n_feasible = sum(int(r["feasible"].sum()) for r in results)
            note = " (followers ignored)"
        rejected = {k: sum(r["rejected"][k] for r in results) for k in results[0]["rejected"]}

        if n_feasible == 0:
            self.fallbacks += 1
            empty = np.zeros(0)
            plan = Plan(empty, empty, empty, empty, empty, float("inf"), n_candidates, 0, 0.0,
                        "no feasible candidate", A.SLOWER, rejected=rejected)
        else:
            k = int(np.argmin([r["cost"].min() for r in results]))
            best, ((lon_s, lon_v, lon_a, _), lat) = results[k], families[k]
            i, j = np.unravel_index(int(np.argmin(best["cost"])), best["cost"].shape)
            merges = bool(lat["merge"][j]) and mode != "on main lane"
            lc = float(lat["t_lc"][j]) if merges else None
            if mode != "ramp":
                reason = mode + note
            else:
                reason = "stay" if not merges else ("merge now" if lc == 0 else "merge later")
            plan = Plan(t.copy(), lon_s[i].copy(), best["d"][i, j].copy(), lon_v[i].copy(), lon_a[i].copy(),
                        float(best["cost"][i, j]), n_candidates, n_feasible, 0.0, reason, A.IDLE,
                        merges=merges, merge_time=lc, end_time=float(self._lon_T[i]),
                        end_speed=float(self._lon_v[i]), rejected=rejected)
            plan.action = self._decision(env, plan)
        plan.planning_time_s = time.perf_counter() - start
        self.planning_times.append(plan.planning_time_s)
        self.decisions += 1
        self.last_plan = plan
        return plan

    def _lateral(self, mode: str, state: dict, g, now: bool) -> dict:
        """Lateral candidates as a dict: ``t_lc``, ``T_lat`` (n_lat,), ``q`` = the quintic's
        ``d, d', d'', d'''`` (n_lat, n_t), ``merge`` and ``check`` (its bounds are checked).

        ``mode == "ramp"``: ``now`` gives the lane changes that start at once
        (from the measured lateral state); otherwise *stay* (``t_lc = inf``) and
        the lane changes at later decision times (from the lane centre). Other
        modes: the one lane change under way (or lane keeping) toward ``d = 0``,
        which the MPC executes, so its bounds are not checked.
        """
        c, t = self.config, self.t
        if mode != "ramp":
            T_lat = np.array([c.committed_time])
            q = quintic_lateral(np.array([state["d0"]]), np.array([state["d1"]]), np.zeros(1), 0.0, T_lat,
                                t[None, :])
            return dict(t_lc=np.zeros(1), T_lat=T_lat, q=q, merge=np.ones(1, bool), check=np.zeros(1, bool))
        delays, durations = np.meshgrid(np.array(c.merge_delays), np.array(c.lateral_times), indexing="ij")
        delays, durations = delays.ravel(), durations.ravel()
        keep = delays == 0 if now else delays > 0
        delays, durations = delays[keep], durations[keep]
        m = len(delays)
        d0 = np.full(m, state["d0"] if now else g.lane_width)
        d1 = np.full(m, state["d1"] if now else 0.0)
        q = quintic_lateral(d0, d1, np.zeros(m), 0.0, durations, t[None, :] - delays[:, None])
        if now:
            return dict(t_lc=delays, T_lat=durations, q=q, merge=np.ones(m, bool), check=np.ones(m, bool))
        pad = np.zeros((1, len(t)))
        q = tuple(np.concatenate([pad, x]) for x in q)  # the "stay" row
        flags = np.concatenate([[False], np.ones(m, bool)])
        return dict(t_lc=np.concatenate([[np.inf], delays]), T_lat=np.concatenate([[0.0], durations]), q=q,
                    merge=flags, check=flags.copy())

    def _evaluate(self, lon, lat: dict, mode: str, g, v_des: float, traffic, check_followers: bool) -> dict:
        """Check and cost every (longitudinal, lateral) pair: ``feasible``, ``cost``, ``d``, ``rejected``."""
        c, t = self.config, self.t
        s, v, a, jerk_s = lon
        dq, dq1, dq2, jq = lat["q"]
        t_lc, T_lat, merge, check_lateral = lat["t_lc"], lat["T_lat"], lat["merge"], lat["check"]
        n_lon, n_lat = len(s), len(t_lc)

        # combined d(t): the lane centre before t_lc, the quintic after (n_lon, n_lat, n_t)
        started = t[None, None, :] >= t_lc[None, :, None]
        lane_d = ramp_centre(s, g) if mode == "ramp" else np.zeros_like(s)  # d = w from merge_start on
        d = np.where(started, dq[None], lane_d[:, None, :])
        d1 = np.where(started, dq1[None], 0.0)
        d2 = np.where(started, dq2[None], 0.0)

        rejected = {}
        # longitudinal bounds (n_lon,)
        lon_ok = (np.abs(a) <= c.a_max + 1e-9).all(1) & (v >= -0.1).all(1)
        rejected["acceleration"] = int((~lon_ok).sum() * n_lat)
        # lateral bounds and curvature of planned lane changes
        lat_acc_ok = (np.abs(dq2) <= c.a_lat_max + 1e-9).all(1) | ~check_lateral
        speed = np.maximum(np.hypot(v[:, None, :], d1), 0.1)
        kappa = (v[:, None, :] * d2 - d1 * a[:, None, :]) / speed**3
        kappa_ok = ~(started & (np.abs(kappa) > c.kappa_max)).any(2) | ~check_lateral[None, :]
        rejected["lateral acceleration"] = int((~lat_acc_ok).sum() * n_lon)
        rejected["curvature"] = int((~kappa_ok).sum())
        # road: a delayed lane change starts inside the merge zone; leave the
        # acceleration lane before its end; a stay on it must not reach the end
        s_at_lc = np.full((n_lon, n_lat), np.inf)
        finite = np.isfinite(t_lc)
        idx = np.clip(np.round(t_lc[finite] / c.dt).astype(int), 0, len(t) - 1)
        s_at_lc[:, finite] = s[:, idx]
        entry_ok = ~merge[None, :] | (t_lc[None, :] == 0) | (s_at_lc >= g.merge_start + c.entry_margin)
        if mode == "on main lane":
            road_ok = np.ones((n_lon, n_lat), bool)
        else:
            beyond = s[:, None, :] >= g.merge_end - c.road_margin
            road_ok = ~(beyond & (d > g.lane_width / 2)).any(2)
        rejected["road"] = int((~(entry_ok & road_ok)).sum())

        # collisions with the other vehicles at constant velocity
        collide = self._collisions(traffic, s, d, started, t_lc, s_at_lc, check_followers)
        rejected["collision"] = int(collide.sum())
        feasible = lon_ok[:, None] & lat_acc_ok[None, :] & kappa_ok & entry_ok & road_ok & ~collide

        # cost J (n_lon, n_lat)
        J_s = (jerk_s**2).sum(1) * c.dt
        J_d = np.where(check_lateral, (jq**2).sum(1) * c.dt, 0.0)
        d_end = np.where(merge[None, :], 0.0, d[:, :, -1])
        lat_time = np.where(merge, np.where(np.isfinite(t_lc), t_lc, 0.0) + T_lat, 0.0)
        cost = (c.k_j * (J_s[:, None] + J_d[None, :]) + c.k_t * (self._lon_T[:, None] + lat_time[None, :])
                + c.k_d * d_end**2 + c.k_v * (self._lon_v[:, None] - v_des) ** 2)
        return {"feasible": feasible, "cost": np.where(feasible, cost, np.inf), "d": d, "rejected": rejected}

    def _collisions(self, traffic, s, d, started, t_lc, s_at_lc, check_followers: bool = True) -> np.ndarray:
        """``(n_lon, n_lat)``: the candidate's rectangle overlaps another vehicle's at some check time."""
        c, t = self.config, self.t
        n_lon, n_lat = s.shape[0], len(t_lc)
        pos, vel = traffic
        if not len(pos):
            return np.zeros((n_lon, n_lat), bool)
        # only vehicles that can come within reach over the horizon
        reach = c.horizon * 60.0 + 2 * c.length
        near = np.abs(pos[:, 0] - s[0, 0]) <= reach
        pos, vel = pos[near], vel[near]
        if not len(pos):
            return np.zeros((n_lon, n_lat), bool)
        x_o = pos[:, 0, None] + vel[:, 0, None] * t[None, :]  # (n_veh, n_t)
        y_o = pos[:, 1, None] + vel[:, 1, None] * t[None, :]
        v_o = np.abs(vel[:, 0])
        # longitudinal overlap with margins (n_lon, n_veh, n_t): the rear car keeps a time gap
        dx = s[:, None, :] - x_o[None, :, :]
        ego_ahead = dx >= 0
        v_rear = np.where(ego_ahead, v_o[None, :, None], np.abs(np.gradient(s, c.dt, axis=1))[:, None, :])
        lon_overlap = np.abs(dx) < c.length + c.margin_x + c.time_gap * v_rear
        # lateral extent of the ego: its lane before t_lc, from the main lane's centre to d(t) after
        half = c.width / 2
        hi = d + half  # (n_lon, n_lat, n_t)
        lo = np.where(started, np.minimum(d, 0.0) - half, d - half)
        reach_y = half + c.margin_y
        lat_overlap = (lo[:, :, None, :] < y_o[None, None] + reach_y) & (hi[:, :, None, :] > y_o[None, None] - reach_y)
        # followers (behind the ego when it enters the main lane) only until they react
        t_entry = np.where(np.isfinite(t_lc), t_lc, 0.0)  # (n_lat,)
        k = np.clip(np.round(t_entry / c.dt).astype(int), 0, len(t) - 1)
        x_o_entry = x_o[:, k]  # (n_veh, n_lat)
        s_entry = np.where(np.isfinite(s_at_lc), s_at_lc, s[:, :1])  # (n_lon, n_lat)
        follower = x_o_entry.T[None, :, :] < s_entry[:, :, None]  # (n_lon, n_lat, n_veh)
        reaction = c.follower_reaction if check_followers else -1.0  # -1: never checked
        window = t[None, :] <= (t_entry + reaction)[:, None]  # (n_lat, n_t)
        checked = ~follower[..., None] | window[None, :, None, :]
        hit = lon_overlap[:, None] & lat_overlap & checked
        return hit.any(axis=(2, 3))

    def _decision(self, env, plan: Plan) -> int:
        """The action index whose MPC prediction best follows the plan.

        ``LEFT`` when the plan starts its lane change now; otherwise the one of
        ``IDLE``, ``FASTER``, ``SLOWER`` whose MPC-predicted speeds over the
        MPC's horizon (``env.predict_ego``, rows at ``dt .. N dt``) are closest,
        in squares, to the plan's speeds at the same times. Comparing over the
        whole MPC horizon rather than at the next decision alone matters: a
        gentle plan changes speed by less than the 5 m/s step of FASTER/SLOWER
        would within 0.5 s, and IDLE would then always win and the plan never
        be followed.
        """
        if plan.merges and plan.merge_time == 0.0 and plan.reason == "merge now":
            return A.LEFT
        best, best_err = A.IDLE, float("inf")
        for action in (A.IDLE, A.FASTER, A.SLOWER):
            predicted = env.predict_ego(action)
            n = min(len(predicted), len(plan.v) - 1)
            err = float(np.sum((predicted[:n, 2] - plan.v[1 : n + 1]) ** 2))
            if err < best_err - 1e-9:
                best, best_err = action, err
        return best


def lattice_policy(config: LatticeConfig | None = None) -> LatticePlanner:
    """A fresh :class:`LatticePlanner`, for harnesses that build agents by name (``--agent lattice``)."""
    return LatticePlanner(config)
