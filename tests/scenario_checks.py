"""Behaviour checks of one scenario, run in a fresh process per scenario.

highway-env changes IDMVehicle class attributes process-wide, so each scenario's checks
run as ``python -m tests.scenario_checks NAME`` and report JSON on the last line of
stdout; ``tests/test_scenarios.py`` asserts on it.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from taec.envs.scenarios import ScenarioEnv, make_scenario
from taec.envs.scripted import brake_action, hard_steer_action, pure_pursuit_action
from taec.envs.tasks import task
from taec.params import Params
from tests.helpers import REPO


def _params(density: float, duration_s: float | None = None, name: str = "") -> Params:
    from taec.params import load_params

    p = load_params(REPO / "params.yaml")
    sc = p.scenarios.model_copy(update={"traffic_density": density})
    if duration_s is not None:
        sub = getattr(sc, name).model_copy(update={"duration_s": duration_s})
        sc = sc.model_copy(update={name: sub})
    return p.model_copy(update={"scenarios": sc})


def _episode(env: ScenarioEnv, seed: int, policy: Any) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    sums_ok = True
    trace = []
    driving = termination = 0.0
    while True:
        obs, r, term, trunc, info = env.step(policy(env))
        sums_ok &= abs(sum(info["reward_terms"].values()) - r) < 1e-9
        driving += info["reward_terms"]["driving"]
        termination += info["reward_terms"]["termination"]
        trace.append((*info["ego_xy"], info["speed_mps"]))
        if term or trunc:
            break
    return {
        "driving_sum": driving,
        "termination_sum": termination,
        "progress_m": info["progress_m"],
        "route_length_m": info["route_length_m"],
        "termination": info["termination"],
        "completion": info["road_completion"],
        "steps": info["steps"],
        "sums_ok": sums_ok,
        "trace": trace,
        "term": term,
        "trunc": trunc,
        "success": info["is_success"],
    }


def _forced_collision(env: ScenarioEnv, seed: int) -> str | None:
    env.reset(seed=seed)
    ego = env.ego
    others = [v for v in env.inner.road.vehicles if v is not ego]
    if not others:
        from highway_env.vehicle.kinematics import Vehicle

        others = [Vehicle(env.inner.road, ego.position, ego.heading, 0.0)]
        env.inner.road.vehicles.append(others[0])
    blocker = others[0]
    c, s = np.cos(ego.heading), np.sin(ego.heading)
    blocker.position = ego.position + 9.0 * np.array([c, s])
    blocker.heading = ego.heading
    blocker.speed = 0.0
    for _ in range(60):
        _, _, term, trunc, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if term or trunc:
            return info["termination"]
    return None


def run(name: str) -> dict[str, Any]:
    """All checks for ``name``; returns a JSON-able dict."""
    out: dict[str, Any] = {}
    env = make_scenario(name, _params(0.05))
    pp = [
        _episode(env, s, lambda e: pure_pursuit_action(e, task(name).follower_cruise_mps))
        for s in range(5)
    ]
    out["pursuit"] = [e["termination"] for e in pp]
    out["pursuit_completion"] = [e["completion"] for e in pp]
    out["pursuit_progress"] = [
        {k: e[k] for k in ("driving_sum", "termination_sum", "progress_m", "route_length_m")}
        for e in pp
    ]
    out["reward_weights"] = env.params.reward.model_dump()
    out["goal_tolerance_m"] = env.params.scenarios.goal_tolerance_m
    out["sums_ok"] = all(e["sums_ok"] for e in pp)
    out["success_flags_match"] = all(e["success"] == (e["termination"] == "success") for e in pp)
    out["terminal_flags"] = all(
        e["term"] == (e["termination"] in ("success", "crash", "off_road"))
        and e["trunc"] == (e["termination"] == "timeout")
        for e in pp
    )
    a = _episode(env, 3, lambda e: pure_pursuit_action(e, task(name).follower_cruise_mps))
    b = _episode(env, 3, lambda e: pure_pursuit_action(e, task(name).follower_cruise_mps))
    out["same_seed_same_episode"] = a["trace"] == b["trace"]
    env.close()

    env = make_scenario(name, _params(0.0, duration_s=4.0, name=name))
    out["brake"] = _episode(env, 0, lambda e: brake_action())["termination"]
    out["steer"] = _episode(env, 0, lambda e: hard_steer_action())["termination"]
    env.close()
    env = make_scenario(name, _params(0.3))
    out["forced_collision"] = _forced_collision(env, 0)

    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    gym_check(env, skip_render_check=True)
    sb3_check(env, warn=True)
    out["checkers"] = "passed"
    try:
        make_scenario("highway" if name != "highway" else "roundabout", _params(0.3))
        out["second_scenario_refused"] = False
    except ValueError as e:
        out["second_scenario_refused"] = "another process" in str(e)
    return out


if __name__ == "__main__":
    result = run(sys.argv[1])
    print(json.dumps(result))
