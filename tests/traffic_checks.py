"""Traffic checks of one scenario, in a fresh process (``python -m tests.traffic_checks NAME``).

highway-env's intersection edits IDMVehicle class attributes process-wide, so each
scenario runs alone; the JSON on the last line of stdout is asserted on by
``tests/test_traffic.py``.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from taec.envs.scenarios import SCENARIO_IDS, make_scenario, stock_env
from taec.envs.scripted import brake_action, careful_driver
from taec.params import Params, load_params
from tests.helpers import REPO

ZERO = np.zeros(2, dtype=np.float32)


def _params(**scenarios: Any) -> Params:
    p = load_params(REPO / "params.yaml")
    return p.model_copy(update={"scenarios": p.scenarios.model_copy(update=scenarios)})


def min_npc_speed(name: str, episodes: int, max_steps: int | None = None) -> float:
    """Lowest NPC speed [m/s] over ``episodes`` seeds with the ego braking to a stop,
    each to its end or for ``max_steps`` steps."""
    env = make_scenario(name, _params())
    low = np.inf
    for seed in range(episodes):
        env.reset(seed=seed)
        for _ in range(max_steps or 10**9):
            _, _, term, trunc, _ = env.step(brake_action())
            low = min(low, min(v.speed for v in env.inner.road.vehicles if v is not env.ego))
            if term or trunc:
                break
    return float(low)


# Seeds for the spawn-rate checks. Ours and stock intersection-v2 spawn from the same
# seeded RNG: over seeds 0-19 the per-seed counts matched but for 2 seeds, by one car
# each (2026-12-22). So 6 seeds judge the rate as well as 20, and the stock env's 25 s a
# seed make that worth it.
RATE_SEEDS = 6


def new_cars_per_s(name: str, seeds: int, stock: bool) -> float:
    """Cars spawned per simulated second at the intersection, the ego braking to a stop.

    ``stock``: highway-env's intersection-v2 at its own 1 Hz policy / 15 Hz simulation.
    """
    params = _params()
    seconds = params.scenarios.intersection.duration_s
    if stock:
        cfg = {
            "action": {"type": "ContinuousAction", "speed_range": [0.0, 15.0]},
            "observation": {"type": "Kinematics"},
            "duration": seconds,
        }
        env: Any = stock_env(SCENARIO_IDS[name], cfg)
        steps, road = int(seconds), lambda: env.road
    else:
        env = make_scenario(name, params)
        steps, road = int(round(seconds / params.vehicle.dt_s)), lambda: env.inner.road
    total = 0
    for seed in range(seeds):
        env.reset(seed=seed)
        seen = {id(v) for v in road().vehicles}
        start = len(seen)
        for _ in range(steps):
            out = env.step(np.array([-1.0, 0.0], dtype=np.float32))
            seen |= {id(v) for v in road().vehicles}
            if out[2]:
                break
        total += len(seen) - start
    return total / (seeds * seconds)


def zero_control(name: str, seeds: int) -> list[tuple[str, float]]:
    """(termination, completion) of ``seeds`` episodes with zero acceleration and steering."""
    env = make_scenario(name, _params())
    out = []
    for seed in range(seeds):
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, info = env.step(ZERO)
            if term or trunc:
                break
        out.append((info["termination"], info["road_completion"]))
    return out


def fast_road_identical(name: str, seed: int = 0) -> bool:
    """Our rules on the fast road give the same episode as on the stock road, bit for bit."""
    params = _params()
    fast, slow = make_scenario(name, params), make_scenario(name, params, fast_road=False)
    drive_fast, drive_slow = careful_driver(name), careful_driver(name)
    fast.reset(seed=seed)
    slow.reset(seed=seed)
    for _ in range(400):
        action = drive_fast(fast)
        if not np.array_equal(action, drive_slow(slow)):
            return False
        a, b = fast.step(action), slow.step(action)
        for va, vb in zip(fast.inner.road.vehicles, slow.inner.road.vehicles, strict=True):
            if not (np.array_equal(va.position, vb.position) and va.speed == vb.speed):
                return False
        if a[2] or a[3]:
            return bool(b[2] or b[3])
    return True


def careful(name: str, seeds: int) -> list[str]:
    """Terminations of the careful driver over seeds 0..seeds-1."""
    env = make_scenario(name, _params())
    driver = careful_driver(name)
    out = []
    for seed in range(seeds):
        env.reset(seed=seed)
        while True:
            _, _, term, trunc, info = env.step(driver(env))
            if term or trunc:
                break
        out.append(info["termination"])
    return out


def run(name: str, what: str) -> dict[str, Any]:
    """The checks ``what`` (comma-separated) for scenario ``name``."""
    out: dict[str, Any] = {}
    for w in what.split(","):
        if w == "reverse":
            # Episodes per scenario from how often highway-env's own traffic reverses
            # here (scenarios.stock_traffic, seeds 0-49, 2026-12-22): at the intersection
            # in all 50, on the roundabout in 11 (the first at seed 0), on the highway's
            # straight lanes in none (its stock IDM is kept; 10 episodes check that
            # claim). On the highway 15 s an episode: the ego stands after 2 s and the
            # traffic queues behind it.
            episodes = {"highway": 10, "intersection": 10}.get(name, 50)
            out["min_npc_speed"] = min_npc_speed(name, episodes, 150 if name == "highway" else None)
        elif w == "rate":
            out["ours_cars_per_s"] = new_cars_per_s(name, RATE_SEEDS, stock=False)
        elif w == "stock_rate":
            out["stock_cars_per_s"] = new_cars_per_s(name, RATE_SEEDS, stock=True)
        elif w == "zero":
            out["zero_control"] = zero_control(name, 5)
        elif w == "fast":
            out["fast_road_identical"] = fast_road_identical(name)
        elif w == "careful":
            out["careful"] = careful(name, 10)
        elif w == "route":
            env = make_scenario(name, _params())
            env.reset(seed=0)
            assert env.route is not None
            r = env.route
            out["max_jump_m"] = float(np.hypot(*np.diff(r.points, axis=0).T).max())
            out["lanes"] = [list(map(str, idx)) for idx in r.lanes]
    return out


if __name__ == "__main__":
    print(json.dumps(run(sys.argv[1], sys.argv[2])))
