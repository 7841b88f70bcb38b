"""The on-ramp merge scenario as a constrained MDP on highway-env (paper §III, docs/modelling.md#scenario).

``OnRampMergeEnv`` subclasses highway-env's ``AbstractEnv`` and is registered
with gymnasium as ``mergelab/OnRampMerge-v0``. The road: one main lane (y = 0)
and an entrance ramp that ends in a 70 m acceleration lane (y = 5) closed by an
``Obstacle``. The ego starts on the ramp 80 m before the merge zone; the goal is
30 m past its end. Eleven IDM vehicles drive on the main lane, spaced by
``d_s + v_rear / rho``.

Every step returns the reward ``r_s + r_g + r_v`` and, in ``info["cost"]``, the
cost ``c_a + c_r + c_u`` with its terms in ``info["cost_terms"]``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces
from highway_env import utils
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import action_factory
from highway_env.envs.common.observation import ObservationType
from highway_env.road.lane import LineType, SineLane, StraightLane
from highway_env.road.road import RoadNetwork
from highway_env.vehicle.objects import Obstacle

from mergelab.core import actions as A
from mergelab.core import costs
from mergelab.sim.density import sample_density
from mergelab.sim.traffic import MergeRoad
from mergelab.sim.predictors import SimplePredictor, others_constant_velocity, sigma_row
from mergelab.sim.vehicles import EgoVehicle


@dataclass(frozen=True)
class Geometry:
    """Road layout [m]. The merge zone is the acceleration lane beside the main lane."""

    lane_width: float = 5.0
    merge_start: float = 700.0
    merge_length: float = 70.0
    ramp_straight: float = 30.0
    """Straight part of the ramp; the rest of the 80 m run-up is the converging sine."""
    ramp_length: float = 80.0
    """Distance along the road from the ego's start to the merge zone."""
    goal_past_merge: float = 30.0
    main_after: float = 1500.0
    """Main lane beyond the merge zone (long enough for 30 s of traffic)."""
    ramp_amplitude: float = 3.25

    @property
    def merge_end(self) -> float:
        return self.merge_start + self.merge_length

    @property
    def goal_x(self) -> float:
        return self.merge_end + self.goal_past_merge

    @property
    def ramp_start(self) -> float:
        return self.merge_start - self.ramp_length


GEOMETRY = Geometry()

MAIN_EDGES = (("a", "b"), ("b", "c"), ("c", "d"))
ACCEL_LANE = ("b", "c", 1)
RAMP_EDGES = (("j", "k"), ("k", "b"))

class MergeObservation(ObservationType):
    """The paper's per-vehicle features ``(p, x, y, vx, vy)``, computed in numpy.

    Row 0 is the ego, absolute: position relative to the merge-zone end, lateral
    position, velocity. Rows 1..``vehicles_count`` are the nearest other vehicles
    within ``perception_distance`` (ahead and behind), relative to the ego, nearest
    first, zero rows when absent. Every feature is divided by its scale and
    clipped to [-1, 1]; the result is flattened to float32.
    """

    def __init__(self, env: "OnRampMergeEnv", vehicles_count: int = 8, perception_distance: float = 100.0,
                 ego_x_scale: float = 200.0, x_scale: float = 100.0, y_scale: float = 15.0,
                 v_scale: float = 30.0) -> None:
        super().__init__(env)
        self.vehicles_count = vehicles_count
        self.perception_distance = perception_distance
        self.scales = np.array([1.0, x_scale, y_scale, v_scale, v_scale])
        self.ego_scales = np.array([1.0, ego_x_scale, y_scale, v_scale, v_scale])

    def space(self) -> spaces.Space:
        n = (self.vehicles_count + 1) * 5
        return spaces.Box(low=-1.0, high=1.0, shape=(n,), dtype=np.float32)

    def observe(self) -> np.ndarray:
        env = self.env
        ego = env.vehicle
        out = np.zeros((self.vehicles_count + 1, 5))
        vel = ego.velocity
        out[0] = [1.0, ego.position[0] - env.geometry.merge_end, ego.position[1], vel[0], vel[1]]
        out[0] /= self.ego_scales
        pos, v = env.traffic_arrays()
        if len(pos):
            rel = pos - ego.position
            dist = np.hypot(rel[:, 0], rel[:, 1])
            near = np.flatnonzero(dist <= self.perception_distance)
            near = near[np.argsort(dist[near], kind="stable")][: self.vehicles_count]
            k = len(near)
            out[1 : k + 1, 0] = 1.0
            out[1 : k + 1, 1:3] = rel[near]
            out[1 : k + 1, 3:5] = v[near] - vel
            out[1 : k + 1] /= self.scales
        return np.clip(out, -1.0, 1.0).astype(np.float32).ravel()


class OnRampMergeEnv(AbstractEnv):
    """Highway on-ramp merging in dense traffic, a CMDP (see the module docstring).

    Configure it like any highway-env environment::

        gym.make("mergelab/OnRampMerge-v0", config={"density": "high"})

    Unknown configuration keys, unknown presets and densities outside [0.5, 1]
    raise ``ValueError``.
    """

    geometry: Geometry = GEOMETRY

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update({
            "observation": {"vehicles_count": 8, "perception_distance": 100.0},
            "action": {"type": "DiscreteMetaAction"},
            "simulation_frequency": 10,  # [Hz]
            "policy_frequency": 2,  # [Hz]
            "duration": 30.0,  # [s], truncation
            "other_vehicles_type": "mergelab.sim.traffic.MainLaneIDMVehicle",
            "density": "medium",  # preset name or a float rho in [0.5, 1]
            "vehicles_count": 11,  # IDM vehicles on the main lane (leader + 10 followers)
            "safe_distance": 12.0,  # d_s [m] of the spacing d = d_s + v_rear / rho
            "initial_speed": [17.0, 27.0],  # [m/s], every vehicle including the ego
            "leader_jitter": 1.0,  # leader placed within +- jitter/2 gaps of the merge-zone end
            "gap_jitter": 0.0,  # each gap's v_rear / rho scaled by U[1 - s, 1 + s]; 0: the paper's spacing
            "controller": "mpc",  # ego low-level control: "mpc" or "highway" (highway-env's PID)
            "predictor": "mpc",  # predictor of the cost term c_r: "mpc" or "simple"
            "mpc": {},  # overrides of mergelab.sim.mpc.MPCConfig
            "horizon": 10,  # N, steps of prediction
            "sigma": 5,  # index of the predicted state used by c_r and the shield
            "shield_sigma": None,  # the paper's shield's own sigma; None: "sigma" (docs/modelling.md#shield)
            "reward": {},  # overrides of mergelab.core.costs.RewardParams
            "cost": {},  # overrides of mergelab.core.costs.CostParams
            "screen_width": 800,
            "screen_height": 200,
            "centering_position": [0.4, 0.5],
            "scaling": 4.0,
        })
        return config

    # ------------------------------------------------------------------ config
    def configure(self, config: dict | None) -> None:
        """Update the configuration; every key is checked first (:mod:`mergelab.sim.env_config`).

        Raises
        ------
        ValueError
            If ``config`` is not a dict, has unknown keys, or a value of the wrong type or out of
            range (the message names the key, the value and what was expected); the configuration
            is then left as it was.
        """
        from mergelab.sim.env_config import check_config

        if config is not None and not isinstance(config, dict):
            raise ValueError(f"config={config!r}; expected a dict of settings (e.g. {{'density': 'high'}}) or None")
        if config:
            unknown = sorted(str(k) for k in set(config) - set(self.default_config()))
            if unknown:
                raise ValueError(f"unknown config key(s) {unknown}; allowed keys: {sorted(self.default_config())}")
        check_config({**self.config, **(config or {})})
        super().configure(config)
        cfg = self.config
        self.reward_params = costs.RewardParams(**cfg["reward"])
        self.cost_params = costs.CostParams(**cfg["cost"])

    def define_spaces(self) -> None:
        self.observation_type = MergeObservation(self, **self.config["observation"])
        self.action_type = action_factory(self, self.config["action"])
        self.observation_space = self.observation_type.space()
        self.action_space = self.action_type.space()

    # ------------------------------------------------------------------- scene
    def _reset(self) -> None:
        self.rho = sample_density(self.config["density"], self.np_random)
        self._make_road()
        self._make_vehicles()
        self.predictor = self._make_predictor()
        self.episode_cost = 0.0
        self.merged_once = False
        self.goal_reached = False
        self.merge_headway = None  # the time headway [s] of the completed merge, once it is made
        self._decision_terms = dict.fromkeys(("c_r_fail", "c_r_collision", "c_r_occupied", "c_u"), 0.0)
        self._last_reward_terms = {"r_s": 0.0, "r_g": 0.0, "r_v": 0.0, "r_t": 0.0}

    def _make_road(self) -> None:
        g = self.geometry
        net = RoadNetwork()
        c, s, n = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE
        w = g.lane_width
        ends = [0.0, g.merge_start, g.merge_end, g.merge_end + g.main_after]
        for (a, b), (x0, x1), lines in zip(MAIN_EDGES, zip(ends[:-1], ends[1:]), ([c, c], [c, s], [c, c])):
            net.add_lane(a, b, StraightLane([x0, 0.0], [x1, 0.0], width=w, line_types=lines, speed_limit=30))
        amp = g.ramp_amplitude
        y_ramp = w + 2 * amp
        converge = g.ramp_length - g.ramp_straight
        ljk = StraightLane([g.ramp_start, y_ramp], [g.ramp_start + g.ramp_straight, y_ramp], width=w,
                           line_types=[c, c], forbidden=True, speed_limit=30)
        lkb = SineLane([g.ramp_start + g.ramp_straight, w + amp], [g.merge_start, w + amp], amp,
                       np.pi / converge, np.pi / 2, width=w, line_types=[c, c], forbidden=True, speed_limit=30)
        lbc = StraightLane([g.merge_start, w], [g.merge_end, w], width=w, line_types=[n, c],
                           forbidden=True, speed_limit=30)
        net.add_lane("j", "k", ljk)
        net.add_lane("k", "b", lkb)
        net.add_lane("b", "c", lbc)
        road = MergeRoad(network=net, np_random=self.np_random, record_history=self.config["show_trajectories"],
                         main_edges=MAIN_EDGES, main_breaks=ends[1:3], main_width=w)
        road.objects.append(Obstacle(road, lbc.position(g.merge_length, 0.0)))
        self.road = road

    def _make_vehicles(self) -> None:
        g, cfg, rng = self.geometry, self.config, self.np_random
        road = self.road
        v_lo, v_hi = cfg["initial_speed"]
        ego_lane = road.network.get_lane(("j", "k", 0))
        ego_speed = float(rng.uniform(v_lo, v_hi))
        controller = self._make_mpc() if cfg["controller"] == "mpc" else None
        ego = EgoVehicle(road, ego_lane.position(0.0, 0.0), heading=ego_lane.heading_at(0.0), speed=ego_speed,
                         target_lane_index=("j", "k", 0), target_speed=ego_speed, controller=controller)
        road.vehicles.append(ego)
        self.vehicle = ego

        other_cls = utils.class_from_path(cfg["other_vehicles_type"])
        main = road.network.get_lane(("a", "b", 0))
        speeds = rng.uniform(v_lo, v_hi, size=cfg["vehicles_count"])
        gap0 = cfg["safe_distance"] + speeds[0] / self.rho
        x = g.merge_end + (rng.uniform() - 0.5) * cfg["leader_jitter"] * gap0
        jitter = float(cfg["gap_jitter"])  # drawn only when on, so the paper's scenes keep their draws
        scale = rng.uniform(1.0 - jitter, 1.0 + jitter, size=len(speeds)) if jitter > 0 else np.ones(len(speeds))
        self.initial_gaps = []
        for i, v in enumerate(speeds):
            if i > 0:
                gap = cfg["safe_distance"] + scale[i] * v / self.rho  # d = d_s + v_rear / rho (scale 1: paper)
                self.initial_gaps.append(gap)
                x -= gap
            vehicle = other_cls(road, main.position(x, 0.0), heading=0.0, speed=float(v))
            vehicle.target_speed = float(v)
            vehicle.enable_lane_change = False  # the paper's traffic keeps its lane
            road.vehicles.append(vehicle)

    def _make_mpc(self):
        from mergelab.sim.mpc import MPC, MPCConfig  # simulation layer; imported lazily

        if not hasattr(self, "_mpc") or self._mpc_config != self.config["mpc"]:
            self._mpc = MPC(MPCConfig(**self.config["mpc"]))
            self._mpc_config = copy.deepcopy(self.config["mpc"])
        return self._mpc

    def _make_predictor(self):
        if self.config["predictor"] == "mpc":
            return self._make_mpc()
        return SimplePredictor(horizon=int(self.config["horizon"]),
                               dt=1.0 / self.config["simulation_frequency"])

    # -------------------------------------------------------- public accessors
    def traffic(self) -> list:
        """The other vehicles (every road vehicle but the ego)."""
        return [v for v in self.road.vehicles if v is not self.vehicle]

    def traffic_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 2) and velocities (n, 2) of the other vehicles."""
        others = self.traffic()
        if not others:
            return np.zeros((0, 2)), np.zeros((0, 2))
        pos = np.array([v.position for v in others], dtype=float)
        speed = np.array([v.speed for v in others], dtype=float)
        heading = np.array([v.heading for v in others], dtype=float)
        return pos, np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)

    def is_merged(self, vehicle=None) -> bool:
        """The ego (or ``vehicle``) is on the main lane."""
        vehicle = vehicle or self.vehicle
        return vehicle.lane_index[:2] in MAIN_EDGES and vehicle.lane_index[2] == 0

    def in_merge_zone(self, vehicle=None) -> bool:
        """The ego is on the acceleration lane beside the main lane."""
        vehicle = vehicle or self.vehicle
        return tuple(vehicle.lane_index) == ACCEL_LANE

    def on_ramp(self, vehicle=None) -> bool:
        vehicle = vehicle or self.vehicle
        return vehicle.lane_index[:2] in RAMP_EDGES or tuple(vehicle.lane_index) == ACCEL_LANE

    def predict_ego(self, action: int, predictor=None) -> np.ndarray:
        """Predicted ego states (N, 4) for a decision, by the env's predictor or the one given."""
        return (predictor or self.predictor).predict(self.vehicle, action)

    def predict_others(self) -> dict[str, np.ndarray]:
        """Constant-velocity predictions ``{"x0", "y0", "vx", "xN"}`` of the other vehicles."""
        return others_constant_velocity(self.traffic(), int(self.config["horizon"]),
                                        1.0 / self.config["simulation_frequency"])

    def average_speed(self) -> float:
        """``v_ave``: mean speed of the other vehicles within 100 m (the ego's speed if none)."""
        pos, vel = self.traffic_arrays()
        if len(pos):
            near = np.hypot(*(pos - self.vehicle.position).T) <= self.observation_type.perception_distance
            if near.any():
                return float(np.mean(np.hypot(vel[near, 0], vel[near, 1])))
        return float(self.vehicle.speed)

    def decision_cost_terms(self, action: int, predicted: np.ndarray | None = None) -> dict[str, float]:
        """The cost terms ``c_r`` and ``c_u`` of taking ``action`` in the current state."""
        ego = self.vehicle
        if predicted is None:
            predicted = self.predict_ego(action)
        x_s, y_s = sigma_row(predicted, int(self.config["sigma"]))[:2]
        pos, vel = self.traffic_arrays()
        main = np.abs(pos[:, 1]) <= self.geometry.lane_width / 2 if len(pos) else np.zeros(0, bool)
        ego_vx = ego.velocity[0]
        return costs.decision_costs(
            action=action, merged=self.is_merged(), in_merge_zone=self.in_merge_zone(),
            ego_x_sigma=float(x_s), ego_y_sigma=float(y_s), merge_end=self.geometry.merge_end,
            others=self.predict_others(), target_rel_x=pos[main, 0] - ego.position[0],
            target_rel_vx=vel[main, 0] - ego_vx, p=self.cost_params)

    # -------------------------------------------------------------------- step
    def step(self, action):
        action = A.as_index(np.asarray(action).reshape(()).item() if np.size(action) == 1 else action)
        self._decision_terms = self.decision_cost_terms(action)
        return super().step(action)

    def _reward(self, action) -> float:
        terms = self._rewards(action)
        return float(sum(terms.values()))

    def _rewards(self, action) -> dict[str, float]:
        p = self.reward_params
        r = {"r_s": 0.0, "r_g": 0.0, "r_v": costs.speed_reward(self.vehicle.speed, self.average_speed(), p)}
        crashed = self.vehicle.crashed
        if not crashed and not self.merged_once and self.is_merged():
            self.merged_once = True
            r["r_s"] = p.merge_reward
        if not crashed and not self.goal_reached and self.is_merged() and self.vehicle.position[0] >= self.geometry.goal_x:
            self.goal_reached = True
            r["r_g"] = p.goal_reward
        r["r_t"] = 0.0 if self.merged_once else float(p.waiting)  # 0 unless switched on
        self._last_reward_terms = r
        return r

    def _is_terminated(self) -> bool:
        return bool(self.vehicle.crashed or self.goal_reached)

    def _is_truncated(self) -> bool:
        return bool(self.time >= self.config["duration"])

    def gaps_around_ego(self) -> tuple[float, float, float, float]:
        """``(gap_front, v_front, gap_rear, v_rear)``: bumper gaps [m] to the main-lane cars just ahead
        of and behind the ego, and their speeds (``inf`` gap and the ego's speed where there is none)."""
        ego = self.vehicle
        x, v = float(ego.position[0]), float(ego.speed)
        pos, vel = self.traffic_arrays()
        main = np.abs(pos[:, 1]) <= self.geometry.lane_width / 2 if len(pos) else np.zeros(0, bool)
        mx, mv = pos[main, 0], vel[main, 0]
        ahead, behind = mx > x, mx <= x
        front = (float(mx[ahead].min() - x - ego.LENGTH), float(mv[ahead][np.argmin(mx[ahead])])) \
            if ahead.any() else (np.inf, v)
        rear = (float(x - mx[behind].max() - ego.LENGTH), float(mv[behind][np.argmax(mx[behind])])) \
            if behind.any() else (np.inf, v)
        return front[0], front[1], rear[0], rear[1]

    def _tight_merge_term(self) -> float:
        """c_h of this step: graded by the headway on the step the merge completes, 0 otherwise."""
        if self.merge_headway is not None or not self.merged_once or self.vehicle.crashed:
            return 0.0
        gap_front, _, gap_rear, v_rear = self.gaps_around_ego()
        self.merge_headway = costs.merge_headway(gap_front, float(self.vehicle.speed), gap_rear, v_rear)
        return costs.tight_merge_cost(self.merge_headway, self.cost_params)

    def _info(self, obs, action=None) -> dict:
        terms = dict(self._decision_terms)
        terms["c_a"] = self.cost_params.collision if self.vehicle.crashed else 0.0
        if action is not None and self.steps > 0:
            c_h = self._tight_merge_term()  # records the merge's headway, whether or not c_h is on
            if self.cost_params.tight_merge > 0:  # only when switched on: the paper's terms stay as they are
                terms["c_h"] = c_h
        cost = float(sum(terms.values()))
        if action is None or self.steps == 0:  # reset: no decision taken yet
            terms = dict.fromkeys(terms, 0.0)
            cost = 0.0
        else:
            self.episode_cost += cost
        info = {
            "cost": cost,
            "cost_terms": terms,
            "rewards": dict(self._last_reward_terms),
            "crashed": bool(self.vehicle.crashed),
            "merged": bool(self.merged_once),  # completed a merge onto the main lane without collision
            "on_main_lane": self.is_merged(),
            "success": bool(self.goal_reached and not self.vehicle.crashed
                            and self.episode_cost < costs.SUCCESS_MAX_COST),
            "goal_reached": bool(self.goal_reached),
            "episode_cost": float(self.episode_cost),
            "rho": float(self.rho),
            "time": float(self.time),
            "speed": float(self.vehicle.speed),
            "merge_headway": self.merge_headway,
            "action": action,
        }
        mpc = getattr(self.vehicle, "controller", None)
        if mpc is not None:
            info["mpc_fallbacks"] = int(getattr(mpc, "fallback_count", 0))
        return info
