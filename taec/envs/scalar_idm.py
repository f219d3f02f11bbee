"""highway-env's IDM/MOBIL car with its scalar ``np.clip`` calls replaced by min/max.

On the highway (50 NPCs) the stock ``IDMVehicle.act``, ``IDMVehicle.acceleration`` and
``ControlledVehicle.steering_control`` call ``np.clip`` on Python floats about eight times
per car and step. Each such call costs several microseconds of NumPy dispatch for one
comparison; together they were about a fifth of a highway simulation step
(``benchmarks/env.py``, ``benchmarks/road.py``). The methods below are the stock code of
highway-env 1.12.1, line for line, with only those clips written as ``min(max(x, lo),
hi)``. For the finite floats involved that is the same number, so every trajectory is
bit for bit the stock one (``tests/test_scalar_idm.py`` compares whole highway episodes
against the stock methods). Every transcendental function stays NumPy's, because
``math``'s may round differently in the last bit.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env import utils
from highway_env.road.lane import StraightLane
from highway_env.road.road import LaneIndex
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

__all__ = ["ScalarIDMVehicle", "STOCK_METHODS"]

_QUARTER_PI = np.pi / 4

STOCK_METHODS = ("act", "acceleration", "steering_control")
"""The methods :class:`ScalarIDMVehicle` rewrites (the test swaps them for stock)."""


def _clip(x: Any, lo: float, hi: float) -> Any:
    """``np.clip`` for one finite number: the same value, without NumPy's dispatch."""
    return min(max(x, lo), hi)


def _farthest(lane: Any, vehicles: list[Any]) -> Any:
    """``np.max`` of every vehicle's longitudinal coordinate on ``lane`` [m], as stock
    ``create_random`` computes it (vectorised on a stock StraightLane)."""
    if type(lane) is not StraightLane:
        return np.max([lane.local_coordinates(v.position)[0] for v in vehicles])
    p = np.array([v.position for v in vehicles], dtype=np.float64).reshape(len(vehicles), 2)
    d = lane.direction
    return np.max((p[:, 0] - lane.start[0]) * d[0] + (p[:, 1] - lane.start[1]) * d[1])


class ScalarIDMVehicle(IDMVehicle):
    """Stock IDM/MOBIL (highway-env 1.12.1) with scalar clips; see the module docstring."""

    # highway-env sets these in __init__ without annotations; declared for type checkers
    speed: float
    target_lane_index: LaneIndex

    @classmethod
    def create_random(
        cls,
        road: Any,
        speed: float | None = None,
        lane_from: str | None = None,
        lane_to: str | None = None,
        lane_id: int | None = None,
        spacing: float = 1,
    ) -> Any:
        """Stock ``Vehicle.create_random`` (a car behind the last one on a random lane),
        with its search for the farthest car vectorised on a straight lane.

        Stock projects every car on the road one at a time, for each car it creates: on
        the highway, 1275 projections per reset, two thirds of its vehicle set-up. The
        vectorised projection is the same ``dx * ux + dy * uy`` that ``np.dot`` computes
        for a pair of 2-vectors, and the draws from the road's RNG are stock's, in order.
        Returns the new vehicle (not yet on the road).
        """
        graph = road.network.graph
        _from = lane_from or road.np_random.choice(list(graph.keys()))
        _to = lane_to or road.np_random.choice(list(graph[_from].keys()))
        _id = lane_id if lane_id is not None else road.np_random.choice(len(graph[_from][_to]))
        lane = road.network.get_lane((_from, _to, _id))
        if speed is None:
            if lane.speed_limit is not None:
                speed = road.np_random.uniform(0.7 * lane.speed_limit, 0.8 * lane.speed_limit)
            else:
                lo, hi = Vehicle.DEFAULT_INITIAL_SPEEDS
                speed = road.np_random.uniform(lo, hi)
        default_spacing = 12 + 1.0 * speed
        offset = spacing * default_spacing * np.exp(-5 / 40 * len(graph[_from][_to]))
        x0 = _farthest(lane, road.vehicles) if len(road.vehicles) else 3 * offset
        x0 += offset * road.np_random.uniform(0.9, 1.1)
        return cls(road, lane.position(x0, 0), lane.heading_at(x0), speed)

    def act(self, action: dict | str | None = None) -> None:
        """Stock ``IDMVehicle.act``: MOBIL lane choice, steering and IDM acceleration."""
        if self.crashed:
            return
        action = {}
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
        lim = self.MAX_STEERING_ANGLE
        action["steering"] = _clip(self.steering_control(self.target_lane_index), -lim, lim)
        front_vehicle, rear_vehicle = self.road.neighbour_vehicles(self, self.lane_index)
        action["acceleration"] = self.acceleration(
            ego_vehicle=self, front_vehicle=front_vehicle, rear_vehicle=rear_vehicle
        )
        if self.lane_index != self.target_lane_index:
            front_vehicle, rear_vehicle = self.road.neighbour_vehicles(self, self.target_lane_index)
            target_idm_acceleration = self.acceleration(
                ego_vehicle=self, front_vehicle=front_vehicle, rear_vehicle=rear_vehicle
            )
            action["acceleration"] = min(action["acceleration"], target_idm_acceleration)
        action["acceleration"] = _clip(action["acceleration"], -self.ACC_MAX, self.ACC_MAX)
        Vehicle.act(self, action)

    def acceleration(
        self,
        ego_vehicle: Any,
        front_vehicle: Vehicle | None = None,
        rear_vehicle: Vehicle | None = None,
    ) -> float:
        """Stock IDM acceleration [m/s^2] of ``ego_vehicle`` behind ``front_vehicle``."""
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None:
            ego_target_speed = _clip(ego_target_speed, 0, ego_vehicle.lane.speed_limit)
        acceleration = self.COMFORT_ACC_MAX * (
            1
            - np.power(
                max(ego_vehicle.speed, 0) / abs(utils.not_zero(ego_target_speed)),
                self.DELTA,
            )
        )
        if front_vehicle:
            d = ego_vehicle.lane_distance_to(front_vehicle)
            acceleration -= self.COMFORT_ACC_MAX * np.power(
                self.desired_gap(ego_vehicle, front_vehicle) / utils.not_zero(d), 2
            )
        return acceleration

    def steering_control(self, target_lane_index: LaneIndex) -> float:
        """Stock lane-keeping steering angle [rad] towards ``target_lane_index``."""
        target_lane = self.road.network.get_lane(target_lane_index)
        lane_coords = target_lane.local_coordinates(self.position)
        lane_next_coords = lane_coords[0] + self.speed * self.TAU_PURSUIT
        lane_future_heading = target_lane.heading_at(lane_next_coords)
        lateral_speed_command = -self.KP_LATERAL * lane_coords[1]
        heading_command = np.arcsin(
            _clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1)
        )
        heading_ref = lane_future_heading + _clip(heading_command, -_QUARTER_PI, _QUARTER_PI)
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = np.arcsin(
            _clip(
                self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command,
                -1,
                1,
            )
        )
        steering_angle = np.arctan(2 * np.tan(slip_angle))
        lim = self.MAX_STEERING_ANGLE
        return float(_clip(steering_angle, -lim, lim))
