"""Deterministic evaluation on fixed seeds: success, completion and termination rates."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["EVAL_SEED_OFFSET", "eval_seeds", "evaluate"]

EVAL_SEED_OFFSET = 1_000_000
"""Evaluation episode seeds start here; training seeds stay far below it."""


def eval_seeds(episodes: int, offset: int = EVAL_SEED_OFFSET) -> list[int]:
    """The fixed evaluation seeds ``offset, offset + 1, ...`` (disjoint from training)."""
    return [offset + i for i in range(episodes)]


def evaluate(
    env: gym.Env, policy: Callable[[Any], np.ndarray], seeds: Sequence[int]
) -> dict[str, float]:
    """Run one episode per seed with ``policy(obs) -> action``; return rates and means.

    Returns ``success_rate``, ``road_completion`` (mean), ``crash_rate``,
    ``off_road_rate``, ``timeout_rate``, ``mean_return`` and ``mean_env_steps``. The
    env's ``info`` must carry ``termination`` and ``road_completion`` (every wrapper in
    :mod:`taec.methods.skill_env` passes them through).
    """
    ends: list[str | None] = []
    completion, returns, steps = [], [], []
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        ret, n = 0.0, 0
        while True:
            obs, r, term, trunc, info = env.step(policy(obs))
            ret += float(r)
            n += int(info.get("skill_steps", 1))
            if term or trunc:
                break
        ends.append(info.get("termination"))
        completion.append(float(info["road_completion"]))
        returns.append(ret)
        steps.append(n)
    k = max(len(ends), 1)
    return {
        "success_rate": sum(e == "success" for e in ends) / k,
        "road_completion": float(np.mean(completion)) if completion else 0.0,
        "crash_rate": sum(e == "crash" for e in ends) / k,
        "off_road_rate": sum(e == "off_road" for e in ends) / k,
        "timeout_rate": sum(e == "timeout" for e in ends) / k,
        "mean_return": float(np.mean(returns)) if returns else 0.0,
        "mean_env_steps": float(np.mean(steps)) if steps else 0.0,
    }
