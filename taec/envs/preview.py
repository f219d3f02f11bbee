"""A scenario's reference figures: BEV channel PNGs and scripted-driver statistics."""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from taec.envs.scenarios import ScenarioEnv, inner_config
from taec.envs.scripted import careful_driver, pure_pursuit_action
from taec.envs.sighted import sighted_driver
from taec.envs.tasks import task
from taec.figures import plt, save_figure

__all__ = [
    "plot_bev_channels",
    "scripted_episode",
    "drive_episode",
    "scripted_driver_stats",
    "driver_outcomes",
]

CHANNELS = ("road (100) + route (255)", "ego history", "vehicles t", "vehicles t-1", "vehicles t-2")


def plot_bev_channels(bev: np.ndarray, title: str, final: str | Path) -> None:
    """The five channels of one observation ``(5, H, W)`` uint8, side by side, as PNG."""
    fig, axes = plt.subplots(1, 5, figsize=(16, 3.6))
    for k, ax in enumerate(axes):
        ax.imshow(bev[k], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
        ax.set_title(f"{k + 1}: {CHANNELS[k]}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        h, w = bev.shape[1:]
        ax.plot([w / 2 - 0.5], [h / 2 - 0.5], "r^", ms=5)  # the ego, facing up
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, final)


def drive_episode(
    step_env: Any,
    env: ScenarioEnv,
    seed: int,
    driver: Callable[[ScenarioEnv], np.ndarray],
    on_step: Callable[[dict[str, np.ndarray], dict[str, Any]], None] | None = None,
) -> tuple[dict[str, Any], float, int]:
    """Drive one episode of ``env`` with ``driver(env) -> action``.

    ``step_env`` is what is reset and stepped: ``env`` itself or a wrapper of it (a
    recorder). Returns the final ``info``, the return and the number of steps.
    """
    obs, info = step_env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = step_env.step(driver(env))
        ret += float(r)
        steps += 1
        if on_step is not None:
            on_step(obs, info)
        if term or trunc:
            return info, ret, steps


def scripted_episode(
    step_env: Any,
    env: ScenarioEnv,
    seed: int,
    speed_mps: float,
    on_step: Callable[[dict[str, np.ndarray], dict[str, Any]], None] | None = None,
) -> tuple[dict[str, Any], float, int]:
    """:func:`drive_episode` with the pure-pursuit route follower at ``speed_mps``."""
    return drive_episode(step_env, env, seed, lambda e: pure_pursuit_action(e, speed_mps), on_step)


def driver_outcomes(
    env: ScenarioEnv,
    driver: Callable[[ScenarioEnv], np.ndarray],
    seeds: Sequence[int],
    label: str,
) -> dict[str, Any]:
    """Drive one episode per seed of ``seeds`` with ``driver(env) -> action``.

    Returns the episode count, success rate, mean completion, mean return, termination
    counts, the seeds that did not succeed (with their termination) and env steps per
    second.
    """
    results, failed = [], {}
    n_steps, t0 = 0, time.perf_counter()
    for seed in tqdm(seeds, desc=f"{label} {env.name}", unit="episode"):
        info, ret, steps = drive_episode(env, env, seed, driver)
        n_steps += steps
        results.append((info["termination"], info["road_completion"], ret))
        if info["termination"] != "success":
            failed[str(seed)] = info["termination"]
    elapsed = time.perf_counter() - t0
    return {
        "episodes": len(results),
        "success_rate": float(np.mean([r[0] == "success" for r in results])),
        "road_completion": float(np.mean([r[1] for r in results])),
        "mean_return": float(np.mean([r[2] for r in results])),
        "terminations": dict(Counter(r[0] for r in results)),
        "failed_seeds": failed,
        "env_steps_per_s": n_steps / elapsed,
    }


def scripted_driver_stats(
    env: ScenarioEnv,
    episodes: int,
    png: str | Path,
    preview_step: int = 30,
    reference_episodes: int | None = None,
    eval_seeds: Sequence[int] = (),
) -> dict[str, Any]:
    """Run the pure-pursuit route follower for ``episodes`` seeds (0..n-1).

    Saves the BEV of episode 0 at ``preview_step`` to ``png`` and returns the route,
    duration, traffic settings and the driver's outcomes: success rate, mean
    completion, mean return, termination counts and env steps per second. With
    ``reference_episodes``, also the reference drivers' outcomes over that many seeds
    (``reference_drivers``: the careful driver, the reachable ceiling; the same driver
    on a learner's information, :mod:`taec.envs.sighted`; and the simple follower);
    with ``eval_seeds`` too, the careful and sighted drivers' outcomes on those, the
    learners' evaluation episodes (``reference_drivers.careful_on_eval_seeds``,
    ``sighted_on_eval_seeds``).
    """
    speed = task(env.name).follower_cruise_mps
    results = []
    n_steps, t0 = 0, time.perf_counter()

    def preview(obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        if info["steps"] == preview_step:
            plot_bev_channels(
                obs["bev"],
                f"{env.name}, seed 0, step {preview_step} "
                f"({env.bev_spec.size_px} px at {env.bev_spec.m_per_px} m/px)",
                png,
            )

    for seed in tqdm(range(episodes), desc=f"scripted {env.name}", unit="episode"):
        info, ret, steps = scripted_episode(env, env, seed, speed, preview if seed == 0 else None)
        n_steps += steps
        results.append((info["termination"], info["road_completion"], ret, info["route_length_m"]))
    elapsed = time.perf_counter() - t0
    cfg = inner_config(env.name, env.params)
    reference: dict[str, Any] = {}
    if reference_episodes:
        seeds = range(reference_episodes)
        reference["careful"] = driver_outcomes(env, careful_driver(env.name), seeds, "careful")
        reference["follower"] = driver_outcomes(
            env, lambda e: pure_pursuit_action(e, speed), seeds, "follower"
        )
        reference["sighted"] = driver_outcomes(env, sighted_driver(env.name), seeds, "sighted")
        if eval_seeds:
            reference["careful_on_eval_seeds"] = driver_outcomes(
                env, careful_driver(env.name), eval_seeds, "careful (evaluation seeds)"
            )
            reference["sighted_on_eval_seeds"] = driver_outcomes(
                env, sighted_driver(env.name), eval_seeds, "sighted (evaluation seeds)"
            )
    return {
        "reference_drivers": reference,
        "stock_traffic": env.params.scenarios.stock_traffic,
        "scenario": env.name,
        "route_length_m": [round(r[3], 2) for r in results],
        "max_steps": env.max_steps,
        "traffic": {
            k: v
            for k, v in cfg.items()
            if k
            in (
                "vehicles_count",
                "vehicles_density",
                "initial_vehicle_count",
                "spawn_probability",
                "lanes_count",
            )
        },
        "traffic_density": env.params.scenarios.density(env.name),
        "scripted_driver": {
            "target_speed_mps": speed,
            "episodes": episodes,
            "success_rate": float(np.mean([r[0] == "success" for r in results])),
            "road_completion": float(np.mean([r[1] for r in results])),
            "mean_return": float(np.mean([r[2] for r in results])),
            "terminations": dict(Counter(r[0] for r in results)),
        },
        "env_steps_per_s": n_steps / elapsed,
    }
