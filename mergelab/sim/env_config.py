"""Checks of an ``OnRampMerge-v0`` configuration: every key's type, range and finiteness.

:meth:`mergelab.sim.env.OnRampMergeEnv.configure` calls :func:`check_config` on
the configuration it is about to use (the defaults updated by the user's keys),
before anything is changed, so that a bad value fails at ``gym.make`` (or at
``env.configure``) with a ``ValueError`` that names the key, the value and what
was expected, instead of failing later inside the simulation, or not at all
(a negative safe distance, for instance, would place vehicles on top of each
other, and a NaN one would put every vehicle at NaN positions).
"""

from __future__ import annotations

from numbers import Real

import numpy as np

from mergelab.core.checks import check_integer, check_number
from mergelab.sim.density import DENSITY_PRESETS, validate_rho
from mergelab.sim.shield_names import PREDICTORS

MAX_VEHICLES = 100
"""Most IDM vehicles on the main lane (the scenario has 11)."""
MAX_FREQUENCY = 1000
"""Highest simulation frequency [Hz]."""
MAX_DURATION = 3600.0
"""Longest episode [s]."""
MAX_SPEED = 40.0
"""Highest initial speed [m/s] (the decisions' reference speeds stop at 30 m/s)."""
MAX_SCREEN = 10_000
"""Largest rendered picture side [px]."""
CONTROLLERS = ("mpc", "highway")
"""The ego's low-level control (``config["controller"]``): the MPC, or highway-env's own PID."""
OBSERVATION_KEYS = ("vehicles_count", "perception_distance", "ego_x_scale", "x_scale", "y_scale", "v_scale")
BOOL_KEYS = ("show_trajectories", "render_agent", "manual_control", "real_time_rendering",
             "neighbour_vehicles_connected_lanes")


def _fail(key: str, value, expected: str) -> None:
    raise ValueError(f"config {key}={value!r}; expected {expected}")


def _integer(key: str, value, lo: int, hi: int) -> int:
    """An integer in ``lo..hi``, or ``config key=value; expected an integer in lo..hi``."""
    return check_integer(f"config {key}", value, lo, hi)


def _number(key: str, value, lo: float, hi: float, lo_open: bool = False) -> float:
    """A finite real in [lo, hi] (or (lo, hi] with ``lo_open``); bools are not numbers here."""
    return check_number(f"config {key}", value, lo, hi, open_low=lo_open)


def _mapping(key: str, value, allowed) -> dict:
    if not isinstance(value, dict):
        _fail(key, value, f"a dict with keys among {sorted(allowed)}")
    unknown = sorted(str(k) for k in set(value) - set(allowed))
    if unknown:
        raise ValueError(f"config {key} has unknown key(s) {unknown}; expected keys among {sorted(allowed)}")
    return value


def check_config(cfg: dict) -> None:
    """Check a complete environment configuration (every key of ``default_config()``).

    Raises
    ------
    ValueError
        Naming the first key whose value has the wrong type or is out of range, its value and
        what was expected.
    """
    _check_scene(cfg)
    _check_timing(cfg)
    _check_models(cfg)
    _check_rendering(cfg)


def _check_scene(cfg: dict) -> None:
    density = cfg["density"]
    if isinstance(density, str):
        if density not in DENSITY_PRESETS:
            _fail("density", density, f"one of {sorted(DENSITY_PRESETS)} or a number in [0.5, 1]")
    elif isinstance(density, (bool, np.bool_)) or not isinstance(density, Real):
        _fail("density", density, f"one of {sorted(DENSITY_PRESETS)} or a number in [0.5, 1]")
    else:
        validate_rho(density)
    _integer("vehicles_count", cfg["vehicles_count"], 1, MAX_VEHICLES)
    _number("safe_distance", cfg["safe_distance"], 0.0, 1000.0)
    _number("leader_jitter", cfg["leader_jitter"], 0.0, 10.0)
    _number("gap_jitter", cfg["gap_jitter"], 0.0, 0.9)
    speed = cfg["initial_speed"]
    if not isinstance(speed, (list, tuple, np.ndarray)) or len(speed) != 2:
        _fail("initial_speed", speed, f"[low, high] with 0 <= low <= high <= {MAX_SPEED:g} m/s")
    lo = _number("initial_speed[0]", speed[0], 0.0, MAX_SPEED)
    hi = _number("initial_speed[1]", speed[1], 0.0, MAX_SPEED)
    if lo > hi:
        _fail("initial_speed", list(speed), "[low, high] with low <= high")
    other = cfg["other_vehicles_type"]
    if not isinstance(other, str) or "." not in other:
        _fail("other_vehicles_type", other, "a dotted class path such as 'mergelab.sim.traffic.MainLaneIDMVehicle'")
    from highway_env import utils
    from highway_env.vehicle.kinematics import Vehicle

    try:
        cls = utils.class_from_path(other)
    except (ImportError, AttributeError, ValueError):
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, Vehicle)):
        _fail("other_vehicles_type", other, "the path of an importable highway-env Vehicle class")


def _check_timing(cfg: dict) -> None:
    sim = _integer("simulation_frequency", cfg["simulation_frequency"], 1, MAX_FREQUENCY)
    pol = _integer("policy_frequency", cfg["policy_frequency"], 1, sim)
    if sim % pol:
        _fail("policy_frequency", pol, f"a divisor of simulation_frequency={sim}")
    _number("duration", cfg["duration"], 0.0, MAX_DURATION, lo_open=True)
    horizon = _integer("horizon", cfg["horizon"], 1, 100)
    _integer("sigma", cfg["sigma"], 1, horizon)
    if cfg["shield_sigma"] is not None:
        _integer("shield_sigma", cfg["shield_sigma"], 1, horizon)


def _check_models(cfg: dict) -> None:
    from mergelab.core import costs
    from mergelab.sim.mpc import MPCConfig

    for key, allowed in (("controller", CONTROLLERS), ("predictor", PREDICTORS)):
        if not isinstance(cfg[key], str) or cfg[key] not in allowed:
            _fail(key, cfg[key], f"one of {list(allowed)}")
    action = cfg["action"]
    if not isinstance(action, dict) or action.get("type") != "DiscreteMetaAction" or len(action) != 1:
        _fail("action", action, "{'type': 'DiscreteMetaAction'} (the five decisions of the paper)")
    obs = _mapping("observation", cfg["observation"], OBSERVATION_KEYS)
    for key, value in obs.items():
        if key == "vehicles_count":
            _integer("observation.vehicles_count", value, 0, MAX_VEHICLES)
        else:
            _number(f"observation.{key}", value, 0.0, 1e6, lo_open=True)
    for key, cls in (("reward", costs.RewardParams), ("cost", costs.CostParams)):
        params = _mapping(key, cfg[key], cls.__dataclass_fields__)
        for name, value in params.items():
            if key == "cost":  # costs and distances are magnitudes
                _number(f"cost.{name}", value, 0.0, 1e6)
            elif name == "kappa":
                _number("reward.kappa", value, 0.0, 10.0)
            else:
                _number(f"reward.{name}", value, -1e6, 1e6)
    mpc = _mapping("mpc", cfg["mpc"], MPCConfig.__dataclass_fields__)
    for name, value in mpc.items():
        if MPCConfig.__dataclass_fields__[name].type in (bool, "bool"):  # switches: polish, reuse_solutions
            if not isinstance(value, (bool, np.bool_)):
                _fail(f"mpc.{name}", value, "True or False")
        elif name in ("horizon", "max_iter", "check_termination", "adaptive_rho_interval"):
            _integer(f"mpc.{name}", value, 0 if name in ("check_termination", "adaptive_rho_interval") else 1,
                     10**6)
        else:
            _number(f"mpc.{name}", value, -1e9, 1e9)
    try:
        mpc_config = MPCConfig(**mpc)
    except ValueError as err:
        raise ValueError(f"config mpc: {err}") from None
    uses_mpc = cfg["predictor"] == "mpc"
    if uses_mpc and cfg["sigma"] > mpc_config.horizon:
        _fail("sigma", cfg["sigma"], f"an integer in 1..mpc.horizon={mpc_config.horizon} (the MPC predicts)")
    if cfg["shield_sigma"] is not None and cfg["shield_sigma"] > mpc_config.horizon:
        _fail("shield_sigma", cfg["shield_sigma"],
              f"None or an integer in 1..mpc.horizon={mpc_config.horizon} (the shield's MPC predicts)")


def _check_rendering(cfg: dict) -> None:
    _integer("screen_width", cfg["screen_width"], 1, MAX_SCREEN)
    _integer("screen_height", cfg["screen_height"], 1, MAX_SCREEN)
    _number("scaling", cfg["scaling"], 0.0, 1000.0, lo_open=True)
    centre = cfg["centering_position"]
    if not isinstance(centre, (list, tuple, np.ndarray)) or len(centre) != 2:
        _fail("centering_position", centre, "[x, y], fractions of the picture in [0, 1]")
    for i, v in enumerate(centre):
        _number(f"centering_position[{i}]", v, 0.0, 1.0)
    for key in BOOL_KEYS:
        if not isinstance(cfg[key], (bool, np.bool_)):
            _fail(key, cfg[key], "True or False")
    if cfg["offscreen_rendering"] is not None and not isinstance(cfg["offscreen_rendering"], (bool, np.bool_)):
        _fail("offscreen_rendering", cfg["offscreen_rendering"], "True, False or None")
