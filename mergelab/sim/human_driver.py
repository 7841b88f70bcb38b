"""Driving the ego decision by decision and recording what it did (a human at the wheel).

:class:`DriveSession` is the pure, testable core of the keyboard-style panel of
:mod:`mergelab.ui.widgets.drive_panel`: ``reset(seed)``, then ``step(action)`` once per
decision, exactly as ``env.step`` would, while the ego's state and low-level
controls are recorded at every 10 Hz simulation step. :func:`drive` runs a
whole episode of a policy the same way, so a person's episode and a policy's
on the same seed can be compared (the paper's human-versus-policy figure).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from mergelab.core import actions as A


@dataclass
class Trajectory:
    """The ego's recorded motion: one row per simulation step."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    speed: np.ndarray
    yaw: np.ndarray
    acceleration: np.ndarray
    steering: np.ndarray
    actions: list[int] = field(default_factory=list)
    merge_time: float | None = None
    """Time [s] at which the ego first reached the main lane (None: never)."""
    success: bool = False
    crashed: bool = False
    duration: float = 0.0

    def as_dict(self) -> dict:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}


class DriveSession:
    """Step the merge environment one decision at a time and record the ego's trajectory.

    Parameters
    ----------
    env: a ``mergelab/OnRampMerge-v0`` environment (wrapped or not); a new one when None.
    density: the density for a new environment.
    """

    def __init__(self, env: gym.Env | None = None, density="medium", render_mode: str | None = None):
        self.env = env if env is not None else gym.make("mergelab/OnRampMerge-v0", render_mode=render_mode,
                                                         config={"density": density})
        self.base = self.env.unwrapped
        self.done = True
        self.info: dict = {}
        self.actions: list[int] = []
        self.merge_time: float | None = None

    def reset(self, seed: int | None = None):
        obs, self.info = self.env.reset(seed=seed)
        self.base.vehicle.trace = []
        self.actions, self.merge_time, self.done = [], None, False
        self.obs = obs
        return obs, self.info

    def step(self, action):
        """One decision; raises ``RuntimeError`` after the episode ended (call ``reset``)."""
        if self.done:
            raise RuntimeError("the episode is over (or not started): call reset(seed) first")
        action = A.as_index(action)
        self.obs, reward, terminated, truncated, self.info = self.env.step(action)
        self.actions.append(action)
        if self.merge_time is None and self.info["merged"]:
            self.merge_time = float(self.info["time"])
        self.done = bool(terminated or truncated)
        return self.obs, reward, terminated, truncated, self.info

    def trajectory(self) -> Trajectory:
        trace = np.array(self.base.vehicle.trace or [], dtype=float).reshape(-1, 6)
        dt = 1.0 / self.base.config["simulation_frequency"]
        return Trajectory(t=np.arange(len(trace)) * dt, x=trace[:, 0], y=trace[:, 1], speed=trace[:, 2],
                          yaw=trace[:, 3], acceleration=trace[:, 4], steering=trace[:, 5],
                          actions=list(self.actions), merge_time=self.merge_time,
                          success=bool(self.info.get("success", False)),
                          crashed=bool(self.info.get("crashed", False)), duration=float(self.info.get("time", 0.0)))


def drive(policy, seed: int, env: gym.Env | None = None, density="medium", max_steps: int = 1000) -> Trajectory:
    """Run one episode of ``policy(unwrapped_env) -> action`` through a :class:`DriveSession`."""
    session = DriveSession(env, density)
    session.reset(seed)
    while not session.done and len(session.actions) < max_steps:
        session.step(policy(session.base))
    return session.trajectory()
