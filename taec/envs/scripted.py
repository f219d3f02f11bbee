"""Scripted drivers for tests, smoke runs and recordings: they use privileged state."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from taec.envs.scenarios import ScenarioEnv
from taec.envs.tasks import task
from taec.envs.traffic import TrafficRules

__all__ = [
    "pure_pursuit_action",
    "brake_action",
    "hard_steer_action",
    "CarefulDriver",
    "DriverIdm",
]


def _vehicle_ahead(env: ScenarioEnv, ahead_m: float, half_width_m: float) -> bool:
    """True when another vehicle's centre is within the box ahead of the ego."""
    ego = env.ego
    c, s = math.cos(ego.heading), math.sin(ego.heading)
    for v in env.inner.road.vehicles:
        if v is ego:
            continue
        dx, dy = v.position[0] - ego.position[0], v.position[1] - ego.position[1]
        fwd, lat = c * dx + s * dy, -s * dx + c * dy
        if 0.0 < fwd < ahead_m and abs(lat) < half_width_m:
            return True
    return False


def pure_pursuit_action(
    env: ScenarioEnv,
    target_speed_mps: float = 7.0,
    lookahead_m: float | None = None,
    speed_gain: float = 1.0,
    yield_ahead_m: float = 12.0,
) -> np.ndarray:
    """A normalised ContinuousAction that follows the route (pure pursuit + P speed).

    Pure pursuit aims at the route point ``lookahead_m`` ahead of the current progress
    (default 3 m + 0.25 s x speed: short enough to hold the roundabout's tight blends);
    the curvature 2 sin(alpha) / l_d is turned into steering through the CG bicycle
    (kappa = sin(beta) / l_r, tan(delta) = L / l_r tan(beta)). It brakes while another
    vehicle is less than ``yield_ahead_m`` ahead within 3 m of its heading line.

    Returns:
        ``(2,)`` float32 in [-1, 1]: (acceleration, steering).
    """
    assert env.route is not None and env.tracker is not None
    veh = env.params.vehicle
    ego = env.ego
    r = env.route
    if lookahead_m is None:
        lookahead_m = 3.0 + 0.25 * float(ego.speed)
    s_goal = min(env.tracker.progress_m + lookahead_m, r.length)
    goal = np.array(
        [np.interp(s_goal, r.s, r.points[:, 0]), np.interp(s_goal, r.s, r.points[:, 1])]
    )
    d = goal - ego.position
    alpha = math.atan2(d[1], d[0]) - ego.heading
    ld = max(float(np.hypot(*d)), 1e-3)
    kappa = 2.0 * math.sin(alpha) / ld
    beta = math.asin(float(np.clip(kappa * veh.cg_to_rear_m, -1.0, 1.0)))
    delta = math.atan(veh.length_m / veh.cg_to_rear_m * math.tan(beta))
    if yield_ahead_m > 0 and _vehicle_ahead(env, yield_ahead_m, 3.0):
        target_speed_mps = 0.0
    accel = speed_gain * (target_speed_mps - ego.speed)
    return np.array(
        [np.clip(accel / veh.accel_max_mps2, -1, 1), np.clip(delta / veh.steer_max_rad, -1, 1)],
        dtype=np.float32,
    )


def brake_action() -> np.ndarray:
    """Full braking, no steering: ``(2,)`` float32."""
    return np.array([-1.0, 0.0], dtype=np.float32)


def hard_steer_action() -> np.ndarray:
    """Gentle acceleration with full steering lock: ``(2,)`` float32."""
    return np.array([0.3, 1.0], dtype=np.float32)


@dataclass(frozen=True)
class DriverIdm:
    """IDM parameters of the careful driver (highway-env's names, SI units)."""

    COMFORT_ACC_MAX: float = 3.0
    COMFORT_ACC_MIN: float = -4.0
    DISTANCE_WANTED: float = 9.0
    TIME_WANTED: float = 1.5
    DELTA: float = 4.0


class CarefulDriver:
    """A privileged reference driver: the reachable ceiling of a scenario.

    It follows the route by pure pursuit and sets its speed with IDM under the same
    rules as the traffic (:class:`taec.envs.traffic.TrafficRules`): it brakes for
    anything on its route ahead, knows every other car's planned route, waits at the
    line until every car with priority is at least ``gap_s`` behind its own arrival at
    each conflict zone (cars that are not committed yet give way to it once it is),
    gives way to cars committed to a crossing, and does not enter a crossing it cannot
    leave. On the highway (no rules installed) it uses the same leader search.

    ``driver(env)`` returns the normalised ContinuousAction ``(2,)`` float32.
    """

    def __init__(self, cruise_mps: float, gap_s: float = 1.0, idm: DriverIdm | None = None):
        self.cruise_mps = cruise_mps
        self.gap_s = gap_s
        self.idm = idm or DriverIdm()
        self._own: TrafficRules | None = None

    def _rules(self, env: ScenarioEnv) -> TrafficRules:
        """The env's traffic rules, or (highway: none installed) our own on its road."""
        if env.rules is not None:
            return env.rules
        road = env.inner.road
        if self._own is None or self._own.road is not road:
            self._own = TrafficRules(road, lambda idx, lane: 0)
        rules = self._own
        assert env.route is not None
        rules.ego, rules.ego_route = env.ego, env.route.lanes
        return rules

    def _snapshot(self, rules: TrafficRules, env: ScenarioEnv) -> None:
        """Take the snapshot this decision reads (every car, with its planned route)."""
        rules.begin_act()

    def __call__(self, env: ScenarioEnv) -> np.ndarray:
        """The action for the current state of ``env``: ``(2,)`` float32 in [-1, 1]."""
        veh = env.params.vehicle
        rules = self._rules(env)
        self._snapshot(rules, env)
        acc = rules.acceleration(
            env.ego, idm=self.idm, v0=self.cruise_mps, gap_s=self.gap_s, until_entry=True
        )
        # never ask for more than the bicycle allows, nor a reversal
        acc = float(np.clip(acc, -veh.accel_max_mps2, veh.accel_max_mps2))
        acc = max(acc, -float(env.ego.speed) / veh.dt_s)
        steer = pure_pursuit_action(env, self.cruise_mps, yield_ahead_m=0.0)[1]
        return np.array([acc / veh.accel_max_mps2, steer], dtype=np.float32)


def careful_driver(name: str) -> Any:
    """The :class:`CarefulDriver` tuned for scenario ``name``."""
    return CarefulDriver(task(name).careful_cruise_mps)
