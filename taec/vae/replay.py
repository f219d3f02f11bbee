"""Replay a skill's controls on a real highway-env vehicle: the check that a decoded skill
is what the simulator does with it (the decoder integrates the same bicycle)."""

from __future__ import annotations

import numpy as np

from taec.kinematics import Bicycle

__all__ = ["replay_in_highway_env"]


def replay_in_highway_env(controls: np.ndarray, v0: float, bike: Bicycle) -> np.ndarray:
    """Drive ``controls (T, 2)`` (acceleration [m/s^2], steering [rad]) from speed ``v0``
    [m/s] in a traffic-free stock ``highway-v0`` (ContinuousAction within ``bike``'s
    limits, simulation = policy = 1 / ``bike.dt_s``).

    Returns:
        ``(T + 1, 4)`` states in the frame of the first: x, y [m], heading [rad], speed
        [m/s], as :meth:`taec.vae.model.SkillVAE.decode` gives them.
    """
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the envs)

    hz = round(1.0 / bike.dt_s)
    env = gym.make(
        "highway-v0",
        config={
            "action": {
                "type": "ContinuousAction",
                "speed_range": [bike.speed_min_mps, bike.speed_max_mps],
            },
            "vehicles_count": 0,
            "simulation_frequency": hz,
            "policy_frequency": hz,
            "duration": 1000,
        },
    )
    try:
        env.reset(seed=0)
        ego = env.unwrapped.vehicle  # type: ignore[attr-defined]  # highway-env's AbstractEnv
        ego.speed = v0
        p0, h0 = np.array(ego.position, dtype=float), float(ego.heading)
        c, s = np.cos(h0), np.sin(h0)
        out = []
        for t in range(len(controls) + 1):
            d = np.array(ego.position) - p0
            out.append([c * d[0] + s * d[1], -s * d[0] + c * d[1], ego.heading - h0, ego.speed])
            if t < len(controls):
                a, delta = controls[t]
                env.step(np.array([a / bike.accel_max_mps2, delta / bike.steer_max_rad]))
    finally:
        env.close()
    return np.array(out)
