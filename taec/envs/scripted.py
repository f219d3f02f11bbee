"""Scripted drivers for tests, smoke runs and recordings: they use privileged state."""

from __future__ import annotations

import math

import numpy as np

from taec.envs.scenarios import ScenarioEnv

__all__ = ["pure_pursuit_action", "brake_action", "hard_steer_action"]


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
    lookahead_m: float = 8.0,
    speed_gain: float = 1.0,
    yield_ahead_m: float = 12.0,
) -> np.ndarray:
    """A normalised ContinuousAction that follows the route (pure pursuit + P speed).

    Pure pursuit aims at the route point ``lookahead_m`` ahead of the current progress;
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
