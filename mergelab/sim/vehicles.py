"""The ego vehicle: high-level decisions in, low-level control from a pluggable controller.

``EgoVehicle.act(action)`` with a highway-env action name (what
``DiscreteMetaAction`` passes) sets the target lane and the reference speed
``v_r`` (:mod:`mergelab.core.actions`); every simulation step the low-level control
``(acceleration, steering)`` comes from ``controller.execute(vehicle)`` when a
controller is set (the MPC of :mod:`mergelab.sim.mpc`), otherwise from
highway-env's own PID speed and steering controllers (for comparison only).
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from mergelab.core import actions as A


class EgoVehicle(ControlledVehicle):
    """The merging ego vehicle.

    Parameters
    ----------
    controller:
        Object with ``execute(vehicle) -> (acceleration, steering)``, called at
        every simulation step; ``None`` uses highway-env's PID controllers.
    """

    color = (50, 200, 0)
    """Drawn green by highway-env's renderer (it only knows its own ego class)."""

    def __init__(self, road, position, heading: float = 0.0, speed: float = 0.0,
                 target_lane_index=None, target_speed: float | None = None, route=None,
                 controller=None):
        super().__init__(road, position, heading, speed, target_lane_index, target_speed, route)
        self.controller = controller
        self.last_decision: int = A.IDLE
        self.trace: list[tuple[float, ...]] | None = None
        """When a list, every simulation step appends ``(x, y, v, phi, a, delta)``: the state and the
        control applied from it (see :mod:`mergelab.sim.human_driver`)."""

    def state(self) -> np.ndarray:
        """The bicycle-model state ``[x, y, v, phi]``."""
        return np.array([self.position[0], self.position[1], self.speed, self.heading], dtype=float)

    def decide(self, action: int) -> None:
        """Apply a high-level decision: target lane and reference speed (docs/modelling.md#scenario)."""
        self.last_decision = action
        self.target_lane_index = A.target_lane_index(self.road, self.target_lane_index, self.position, action)
        self.target_speed = A.reference_speed(self.speed, action)

    def follow_road(self) -> None:
        """At the end of the target lane, continue on the next lane only if it really continues it.

        highway-env's ``follow_road`` would turn the end of the acceleration lane
        into a free lane change onto the main lane; here the next lane must start
        where the current one ends (within half a lane width), so a ramp vehicle
        that never merges meets the obstacle.
        """
        lane = self.road.network.get_lane(self.target_lane_index)
        if not lane.after_end(self.position):
            return
        nxt_index = self.road.network.next_lane(self.target_lane_index, route=self.route,
                                                position=self.position, np_random=self.road.np_random)
        nxt = self.road.network.get_lane(nxt_index)
        gap = np.linalg.norm(nxt.position(0.0, 0.0) - lane.position(lane.length, 0.0))
        if gap <= lane.width_at(lane.length) / 2:
            self.target_lane_index = nxt_index

    def act(self, action=None) -> None:
        if action is not None:
            self.decide(A.as_index(action))
        self.follow_road()
        # highway-env calls act(decision) and then, in the same simulation step, act() again from
        # Road.act(): compute the control once per state and target
        key = (float(self.position[0]), float(self.position[1]), float(self.speed), float(self.heading),
               self.target_lane_index, float(self.target_speed))
        if key == getattr(self, "_control_key", None):
            return
        self._control_key = key
        if self.controller is None:
            steering = float(np.clip(self.steering_control(self.target_lane_index),
                                     -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))
            control = {"steering": steering, "acceleration": self.speed_control(self.target_speed)}
        else:
            acceleration, steering = self.controller.execute(self)
            control = {"steering": float(steering), "acceleration": float(acceleration)}
        Vehicle.act(self, control)
        if self.trace is not None:
            self.trace.append((float(self.position[0]), float(self.position[1]), float(self.speed),
                               float(self.heading), control["acceleration"], control["steering"]))
