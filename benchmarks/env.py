"""Benchmark: our scenario env (fast road + BEV) against stock highway-env, same run.

For each scenario, in its own process (highway-env's IntersectionEnv changes class
attributes process-wide), this measures env steps per second over the same seeded
random actions and the same traffic settings for

* stock: ``gym.make(id)`` with highway-env's ``Kinematics`` observation and
  ``ContinuousAction``, traffic as our params map it (the roundabout needs the one-line
  ``_rewards`` fix to run at all with continuous actions);
* ours: :func:`taec.envs.scenarios.make_scenario` with the 5-channel BEV, route,
  reward and the fast road,

and prints the ratio. Goal: >= 3x on highway, >= 1.5x on roundabout and intersection.

    python benchmarks/env.py [--steps 600]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def _actions(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.stack([rng.uniform(-0.3, 0.6, n), rng.uniform(-0.05, 0.05, n)], axis=1)


def _run(env, actions: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    seed = 0
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a.astype(np.float32))
        if term or trunc:
            seed += 1
            env.reset(seed=seed)
    return len(actions) / (time.perf_counter() - t0)


def _one(name: str, steps: int) -> dict[str, float]:
    from taec.envs.scenarios import SCENARIO_IDS, inner_config, make_scenario, stock_env
    from taec.params import load_params

    params = load_params(REPO / "params.yaml")
    actions = _actions(steps)
    cfg = inner_config(name, params)
    cfg["observation"] = {"type": "Kinematics"}
    cfg["duration"] = getattr(params.scenarios, name).duration_s
    stock = stock_env(SCENARIO_IDS[name], cfg)
    stock_sps = _run(stock, actions)
    ours = make_scenario(name, params)
    ours_sps = _run(ours, actions)
    return {
        "stock_steps_per_s": stock_sps,
        "ours_steps_per_s": ours_sps,
        "ratio": ours_sps / stock_sps,
    }


def main() -> int:
    """Run every scenario in a subprocess and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--scenario", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.scenario:
        print(json.dumps(_one(args.scenario, args.steps)))
        return 0
    goals = {"highway": 3.0, "roundabout": 1.5, "intersection": 1.5}
    print(
        f"{'scenario':<13} {'stock (Kinematics)':>19} {'ours (BEV, fast)':>17} {'ratio':>7}  goal"
    )
    for name, goal in goals.items():
        r = subprocess.run(
            [sys.executable, __file__, "--scenario", name, "--steps", str(args.steps)],
            capture_output=True,
            text=True,
            check=True,
            cwd=REPO,
        )
        m = json.loads(r.stdout.strip().splitlines()[-1])
        print(
            f"{name:<13} {m['stock_steps_per_s']:>13.0f} st/s {m['ours_steps_per_s']:>11.0f} st/s "
            f"{m['ratio']:>6.2f}x  >= {goal}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
