"""Faster traffic simulation for the merge road, by subclassing highway-env.

highway-env's ``Road`` finds each vehicle's neighbours and checks collisions
with Python loops over every vehicle (O(n^2) per simulation step), and every
vehicle looks up its lane among all lanes after each step. With 12 vehicles
that dominates the cost of a decision. Here:

* :class:`MergeRoad` treats the main line (three collinear straight edges at
  y = 0) as one lane when looking for the vehicles in front of and behind a
  main-lane vehicle, vectorised in numpy. This equals highway-env's
  connected-lanes neighbour search on this road, and lets IDM vehicles see
  across edge boundaries (the plain search does not, which makes them rear-end
  a merging ego at x = merge start). Other lanes use highway-env's own search.
* Collisions: a numpy broad phase keeps only pairs that can touch, with the
  same sphere test highway-env's ``_is_colliding`` starts with, so the result
  is unchanged; the exact polygon test is highway-env's.
* While the vehicles decide (``Road.act``; nobody moves then) the main line's
  occupants are sorted by x once, and each vehicle finds the ones in front of
  and behind it by bisection: the same vehicles as masks over all entities
  (ties in x go to the earlier entity, as ``argmin`` / ``argmax`` do).
* :class:`MainLaneIDMVehicle` is highway-env's ``IDMVehicle`` that never
  changes lane and finds its lane index from its x position while it is well
  inside the main lane (the lane the network search would return). While it is
  there its IDM acceleration and lane-keeping steering are computed with
  scalar math instead of small numpy arrays: the same formulas as
  highway-env's ``IDMVehicle.act`` on a straight lane of heading 0 (a test
  checks both give the same command). It tests the end of a main-line lane
  from its x alone (the lane runs along x), and its ``step`` is highway-env's
  ``Vehicle.step``, the same scalar operations without the small arrays.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from highway_env.road.road import Road
from highway_env.vehicle.behavior import IDMVehicle


class MergeRoad(Road):
    """A ``Road`` whose main line is the straight line y = 0 split into ``main_edges`` at ``main_breaks``."""

    def __init__(self, *args, main_edges=(), main_breaks=(), main_width: float = 5.0, **kwargs):
        super().__init__(*args, **kwargs)
        self.main_edges = tuple(main_edges)
        self.main_breaks = list(main_breaks)  # x where edge k ends and edge k+1 starts
        self.main_half_width = main_width / 2.0
        self._acting = None  # positions cached while vehicles decide (they do not move then)
        self._main_sorted = None  # (x, entity) of the main line's occupants, sorted, while they decide

    # ----------------------------------------------------------- lane lookup
    def main_lane_index(self, x: float):
        """The main-line edge containing x (ties at a break go to the earlier edge, like the network search)."""
        k = bisect.bisect_left(self.main_breaks, x)
        return (*self.main_edges[k], 0)

    def is_main(self, lane_index) -> bool:
        return bool(lane_index) and lane_index[2] == 0 and tuple(lane_index[:2]) in self.main_edges

    # ----------------------------------------------------------- neighbours
    def _positions(self):
        if self._acting is not None:
            return self._acting
        entities = self.vehicles + self.objects
        return entities, np.array([e.position for e in entities], dtype=float).reshape(-1, 2)

    def act(self) -> None:
        self._acting = self._main_sorted = None
        self._acting = self._positions()
        try:
            super().act()
        finally:
            self._acting = self._main_sorted = None

    def _main_line_sorted(self) -> tuple[list[float], list]:
        """The entities on the main line (within highway-env's 1 m on-lane margin), sorted by
        x and then by their order on the road; cached while the vehicles decide."""
        if self._main_sorted is not None:
            return self._main_sorted
        entities, pos = self._positions()
        on = np.flatnonzero(np.abs(pos[:, 1]) <= self.main_half_width + 1.0)
        order = on[np.lexsort((on, pos[on, 0]))]
        table = (pos[order, 0].tolist(), [entities[i] for i in order])
        if self._acting is not None:
            self._main_sorted = table
        return table

    def neighbour_vehicles(self, vehicle, lane_index=None):
        lane_index = lane_index or vehicle.lane_index
        if not self.is_main(lane_index):
            return super().neighbour_vehicles(vehicle, lane_index)
        xs, ents = self._main_line_sorted()
        s = float(vehicle.position[0])
        i = bisect.bisect_left(xs, s)  # xs[:i] < s <= xs[i:]
        # the nearest behind; among equal x the earliest entity, as argmax would pick
        v_rear = ents[bisect.bisect_left(xs, xs[i - 1])] if i > 0 else None
        return self._front_from(vehicle, ents, i), v_rear

    def front_on_main_line(self, vehicle, s: float):
        """The main-line neighbour in front of ``vehicle`` at x = ``s`` (its own x); see
        :meth:`neighbour_vehicles`."""
        xs, ents = self._main_line_sorted()
        return self._front_from(vehicle, ents, bisect.bisect_left(xs, s))

    @staticmethod
    def _front_from(vehicle, ents: list, i: int):
        for j in range(i, len(ents)):  # the nearest at or ahead of s that is not the vehicle itself
            if ents[j] is not vehicle:
                return ents[j]
        return None

    # ----------------------------------------------------------- collisions
    def step(self, dt: float) -> None:
        for vehicle in self.vehicles:
            vehicle.step(dt)
        vehicles, objects = self.vehicles, self.objects
        entities = vehicles + objects
        n_v = len(vehicles)
        if n_v == 0:
            return
        pos = np.array([e.position for e in entities], dtype=float)
        diag = np.array([e.diagonal for e in entities])
        speed = np.array([v.speed for v in vehicles])
        dist = np.hypot(*(pos[:n_v, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        reach = (diag[:n_v, None] + diag[None, :]) / 2 + speed[:, None] * dt
        close = dist <= reach
        rows, cols = np.nonzero(close)  # row by row, as the loops over i, then j > i, visit them
        for i, j in zip(rows.tolist(), cols.tolist()):
            if j > i:
                vehicles[i].handle_collisions(entities[j], dt)


class MainLaneIDMVehicle(IDMVehicle):
    """highway-env's IDM vehicle on the main line: no lane changes, fast lane lookup."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.enable_lane_change = False

    def _on_main_line(self) -> bool:
        road = self.road
        return (isinstance(road, MergeRoad) and abs(self.position[1]) < 0.8 * road.main_half_width
                and abs(self.heading) < 0.3 and road.is_main(self.target_lane_index))

    def act(self, action=None) -> None:
        if self.crashed:
            return
        road = self.road
        merge_road = isinstance(road, MergeRoad)
        if merge_road and road.is_main(self.target_lane_index):
            # ControlledVehicle.follow_road's test lane.after_end(position), on a lane along x
            lane = road.network.get_lane(self.target_lane_index)
            if float(self.position[0] - lane.start[0]) > lane.length - lane.VEHICLE_LENGTH / 2:
                self.follow_road()
        else:
            self.follow_road()
        x, y = float(self.position[0]), float(self.position[1])
        v, phi = float(self.speed), float(self.heading)
        # _on_main_line(), from the floats above
        if not (merge_road and abs(y) < 0.8 * road.main_half_width and abs(phi) < 0.3
                and road.is_main(self.target_lane_index)):
            return super().act(action)
        # lane keeping: ControlledVehicle.steering_control on a straight lane of heading 0
        lateral_speed_command = -self.KP_LATERAL * y
        heading_command = math.asin(min(max(lateral_speed_command / _not_zero(v), -1.0), 1.0))
        heading_ref = min(max(heading_command, -math.pi / 4), math.pi / 4)
        heading_rate = self.KP_HEADING * (((heading_ref - phi) + math.pi) % (2 * math.pi) - math.pi)
        slip = math.asin(min(max(self.LENGTH / 2 / _not_zero(v) * heading_rate, -1.0), 1.0))
        steering = math.atan(2 * math.tan(slip))
        steering = min(max(steering, -self.MAX_STEERING_ANGLE), self.MAX_STEERING_ANGLE)
        # longitudinal: IDMVehicle.acceleration
        front = road.front_on_main_line(self, x) if road.is_main(self.lane_index) \
            else road.neighbour_vehicles(self, self.lane_index)[0]
        target = float(self.target_speed)
        if self.lane is not None and self.lane.speed_limit is not None:
            target = min(max(target, 0.0), self.lane.speed_limit)
        acc = self.COMFORT_ACC_MAX * (1 - (max(v, 0.0) / abs(_not_zero(target))) ** self.DELTA)
        if front is not None:
            d = float(front.position[0]) - x
            cos_phi, sin_phi = math.cos(phi), math.sin(phi)
            f_v, f_phi = float(front.speed), float(front.heading)
            dv = (v * cos_phi - f_v * math.cos(f_phi)) * cos_phi + (v * sin_phi - f_v * math.sin(f_phi)) * sin_phi
            ab = -self.COMFORT_ACC_MAX * self.COMFORT_ACC_MIN
            d_star = self.DISTANCE_WANTED + v * self.TIME_WANTED + v * dv / (2 * math.sqrt(ab))
            acc -= self.COMFORT_ACC_MAX * (d_star / _not_zero(d)) ** 2
        acc = min(max(acc, -self.ACC_MAX), self.ACC_MAX)
        self.action = {"steering": steering, "acceleration": acc}

    def step(self, dt: float) -> None:
        """highway-env's ``IDMVehicle.step`` (timer, then ``Vehicle.step``), operation for operation."""
        self.timer += dt
        self.clip_actions()
        beta = np.arctan(1 / 2 * np.tan(self.action["steering"]))
        heading, speed = self.heading, self.speed
        position = self.position
        position[0] += speed * np.cos(heading + beta) * dt
        position[1] += speed * np.sin(heading + beta) * dt
        if self.impact is not None:
            self.position += self.impact
            self.crashed = True
            self.impact = None
        self.heading += speed * np.sin(beta) / (self.LENGTH / 2) * dt
        self.speed += self.action["acceleration"] * dt
        self.on_state_update()

    def on_state_update(self) -> None:
        road = self.road
        if isinstance(road, MergeRoad) and abs(self.position[1]) < 0.8 * road.main_half_width \
                and abs(self.heading) < 0.3 and not road.record_history:
            self.lane_index = road.main_lane_index(self.position[0])
            self.lane = road.network.get_lane(self.lane_index)
            return
        super().on_state_update()


def _not_zero(x: float, eps: float = 1e-2) -> float:
    if abs(x) > eps:
        return x
    return eps if x >= 0 else -eps
