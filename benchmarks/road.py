"""Benchmark: env.step/s of stock highway-env vs ``use_fast_road`` (+ scalar IDM), same run.

For highway-v0, roundabout-v1 and intersection-v2 (each in its own subprocess:
IntersectionEnv edits IDMVehicle class attributes process-wide), a stock env and a fast
env, both ``"observation": {"type": "Kinematics"}``, ContinuousAction with speed range
[0, 15] m/s, simulation = policy = 10 Hz and the scenario's default traffic, are reset
with the same seeds and stepped in lockstep with the same random actions (normalised
acceleration in [-0.3, 0.6], steering in [-0.05, 0.05]); resets are not timed. A third
env, ``+scalar``, is the fast env whose NPCs are :class:`taec.envs.scalar_idm.ScalarIDMVehicle`
(what our scenarios use). Prints env.step/s, the simulation's own ms per step
(``_simulate``) and the ratios to stock.

    python benchmarks/road.py             # all three, one subprocess each
    python benchmarks/road.py highway-v0  # one scenario, in this process
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import types
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = {"highway-v0": 300, "roundabout-v1": 600, "intersection-v2": 400}  # timed steps


def _make(scenario: str, **extra: Any) -> Any:
    import highway_env  # noqa: F401

    from taec.envs.scenarios import stock_env

    config = {
        **extra,
        "action": {"type": "ContinuousAction", "speed_range": [0.0, 15.0]},
        "observation": {"type": "Kinematics"},
        "simulation_frequency": 10,
        "policy_frequency": 10,
    }
    return stock_env(scenario, config)


def _time_simulate(env: Any) -> list[float]:
    """Wrap the env instance's ``_simulate`` to accumulate its wall time [s]; returns the box."""
    u = env.unwrapped
    box = [0.0]
    orig = u._simulate

    def timed(self: Any, action: Any = None) -> None:
        t0 = time.perf_counter()
        orig(action)
        box[0] += time.perf_counter() - t0

    u._simulate = types.MethodType(timed, u)
    return box


def bench(scenario: str, steps: int) -> str:
    """Lockstep stock/fast run of ``scenario``; returns the result line."""
    import numpy as np

    from taec.envs.fast_road import use_fast_road

    scalar_npcs = {"other_vehicles_type": "taec.envs.scalar_idm.ScalarIDMVehicle"}
    envs = {
        "stock": _make(scenario),
        "fast": _make(scenario),
        "+scalar": _make(scenario, **scalar_npcs),
    }
    use_fast_road(envs["fast"])
    use_fast_road(envs["+scalar"])
    sim = {k: _time_simulate(env) for k, env in envs.items()}
    wall = dict.fromkeys(envs, 0.0)
    rng = np.random.default_rng(0)
    seed = 0
    for env in envs.values():
        env.reset(seed=seed)
    for _ in range(steps):
        action = np.array([rng.uniform(-0.3, 0.6), rng.uniform(-0.05, 0.05)])
        done = False
        for name, env in envs.items():
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            wall[name] += time.perf_counter() - t0
            done = terminated or truncated  # identical in both envs
        if done:
            seed += 1
            for env in envs.values():
                env.reset(seed=seed)
    sps = {k: steps / v for k, v in wall.items()}
    ms = {k: 1e3 * v[0] / steps for k, v in sim.items()}
    parts = [f"{scenario:16s} stock {sps['stock']:6.1f} step/s (sim {ms['stock']:5.2f} ms)"]
    for k in ("fast", "+scalar"):
        parts.append(
            f"{k} {sps[k]:6.1f} step/s (sim {ms[k]:5.2f} ms, env x{sps[k] / sps['stock']:4.2f},"
            f" sim x{ms['stock'] / ms[k]:4.2f})"
        )
    return "   ".join(parts) + f"   ({steps} steps, {seed} resets)"


def main() -> None:
    """Run each scenario in its own subprocess and print the result lines."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    for scenario in SCENARIOS:
        proc = subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), scenario],
            cwd=REPO,
            env=env,
            capture_output=True,
            text=True,
        )
        out = proc.stdout.strip() or proc.stderr.strip()
        print(out.splitlines()[-1] if out else f"{scenario}: no output", flush=True)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        name = sys.argv[1]
        print(bench(name, SCENARIOS[name]))
    else:
        main()
