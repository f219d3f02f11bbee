"""Benchmark: milliseconds per env step of stock highway-env, our env on the reference
traffic path and our env on the traffic core, in one run.

For each scenario, in its own process (highway-env's IntersectionEnv changes class
attributes process-wide), pinned to one core, this times ``env.step`` alone (not the
policy, not resets) over the same seeded episodes for

* stock: ``gym.make(id)`` with highway-env's ``Kinematics`` observation and
  ``ContinuousAction``, traffic as our params map it (the roundabout needs the one-line
  ``_rewards`` fix to run at all with continuous actions);
* reference: :func:`taec.envs.scenarios.make_scenario` (5-channel BEV, route, reward)
  with ``scenarios.sim_core: reference``, today's Python traffic (FastRoad);
* fast: the same with ``sim_core: fast``, the compiled traffic core
  (:mod:`taec.envs.core_road`),

under two policies: zero control, and the scripted route follower
(:func:`taec.envs.scripted.pure_pursuit_action`; stock gets the same actions as the
fast env's follower, step by step). Each cell is the fastest of ``--repeats``. Goals
(issue 45), under either policy: highway <= 1 ms, intersection <= 0.8, roundabout <= 0.5.

    python benchmarks/env.py [--steps 600] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
GOALS_MS = {"highway": 1.0, "roundabout": 0.5, "intersection": 0.8}
ZERO = np.zeros(2, dtype=np.float32)


def _time_steps(env: Any, steps: int, policy: Any, recorder: list[np.ndarray] | None,
                replay: list[np.ndarray] | None) -> float:  # fmt: skip
    """Seconds of ``env.step`` over ``steps`` steps (episodes from seed 0 on)."""
    seed = 0
    env.reset(seed=seed)
    spent = 0.0
    for k in range(steps):
        if replay is not None:
            a = replay[k]
        else:
            a = policy(env)
            if recorder is not None:
                recorder.append(a)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        spent += time.perf_counter() - t0
        if term or trunc:
            seed += 1
            env.reset(seed=seed)
    return spent


def _one(name: str, steps: int, repeats: int) -> dict[str, Any]:
    from taec.envs.scenarios import SCENARIO_IDS, inner_config, make_scenario, stock_env
    from taec.envs.scripted import pure_pursuit_action
    from taec.params import load_params

    params = load_params(REPO / "params.yaml")
    envs = {
        core: make_scenario(
            name,
            params.model_copy(
                update={"scenarios": params.scenarios.model_copy(update={"sim_core": core})}
            ),
        )
        for core in ("reference", "fast")
    }
    cfg = inner_config(name, params)
    cfg["observation"] = {"type": "Kinematics"}
    cfg["duration"] = getattr(params.scenarios, name).duration_s
    stock = stock_env(SCENARIO_IDS[name], cfg)
    for env in (*envs.values(), stock):  # load the compiled kernels before any timing
        env.reset(seed=0)
        for _ in range(3):
            env.step(ZERO)
    out: dict[str, Any] = {}
    for policy in ("zero", "follower"):
        best: dict[str, float] = {}
        for _ in range(repeats):
            actions: list[np.ndarray] = []
            drive = (lambda env: ZERO) if policy == "zero" else pure_pursuit_action
            for core in ("fast", "reference"):
                rec = actions if core == "fast" else None
                t = _time_steps(envs[core], steps, drive, rec, None)
                best[core] = min(best.get(core, np.inf), t)
            t = _time_steps(stock, steps, None, None, actions)
            best["stock"] = min(best.get("stock", np.inf), t)
        out[policy] = {k: 1e3 * v / steps for k, v in best.items()}
    return out


def main() -> int:
    """Run every scenario in a subprocess on one core and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--scenario", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.scenario:
        print(json.dumps(_one(args.scenario, args.steps, args.repeats)))
        return 0
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    pin = ["taskset", "-c", "0"] if sys.platform.startswith("linux") else []
    print(f"ms per env.step, fastest of {args.repeats} x {args.steps} steps, one core, BEV on")
    print(
        f"{'scenario':<13}{'policy':<10}{'stock':>8}{'reference':>11}{'fast':>8}"
        f"{'ref/fast':>10}{'stock/fast':>12}  goal"
    )
    for name, goal in GOALS_MS.items():
        r = subprocess.run(
            [*pin, sys.executable, __file__, "--scenario", name, "--steps", str(args.steps),
             "--repeats", str(args.repeats)],
            capture_output=True, text=True, check=True, cwd=REPO, env=env,
        )  # fmt: skip
        m = json.loads(r.stdout.strip().splitlines()[-1])
        for policy in ("zero", "follower"):
            c = m[policy]
            mark = "ok" if c["fast"] <= goal else "missed"
            print(
                f"{name:<13}{policy:<10}{c['stock']:>8.2f}{c['reference']:>11.2f}{c['fast']:>8.2f}"
                f"{c['reference'] / c['fast']:>9.1f}x{c['stock'] / c['fast']:>11.1f}x"
                f"  <= {goal} ms {mark}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
