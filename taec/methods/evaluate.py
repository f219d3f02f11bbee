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
    env: gym.Env,
    policy: Callable[[Any], np.ndarray],
    seeds: Sequence[int],
    gamma: float = 1.0,
    value: Callable[[Any], float] | None = None,
) -> dict[str, float]:
    """Run one episode per seed with ``policy(obs) -> action``; return rates and means.

    Returns ``success_rate``, ``road_completion`` (mean), ``crash_rate``,
    ``off_road_rate``, ``timeout_rate``, ``mean_return``, ``mean_env_steps``,
    ``mean_decisions`` (policy calls per episode), ``saturation`` (share of decisions
    with some action component at the box edge, ``|a| >= 0.99``), ``discounted_return``
    (mean of sum_k gamma^k r_k over decisions: what a critic's value of the first state
    should approach) and, when ``value(obs)`` is given, ``initial_value`` (its mean over
    the episodes' first observations). The env's ``info`` must carry ``termination`` and
    ``road_completion`` (every wrapper in :mod:`taec.methods.skill_env` passes them through).
    Raises ``ValueError`` for no seeds: a rate over no episodes is undefined.
    """
    if len(seeds) == 0:
        raise ValueError("evaluate needs at least one seed (train.eval_episodes >= 1)")
    ends: list[str | None] = []
    completion, returns, discounted, steps, decisions, values = [], [], [], [], [], []
    saturated = 0
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        if value is not None:
            values.append(float(value(obs)))
        ret, disc, n, k = 0.0, 0.0, 0, 0
        while True:
            action = policy(obs)
            saturated += bool(np.any(np.abs(action) >= 0.99))
            obs, r, term, trunc, info = env.step(action)
            ret += float(r)
            disc += gamma**k * float(r)
            k += 1
            n += int(info.get("skill_steps", 1))
            if term or trunc:
                break
        ends.append(info.get("termination"))
        completion.append(float(info["road_completion"]))
        returns.append(ret)
        discounted.append(disc)
        steps.append(n)
        decisions.append(k)
    e = len(ends)
    out = {
        "success_rate": sum(x == "success" for x in ends) / e,
        "road_completion": float(np.mean(completion)),
        "crash_rate": sum(x == "crash" for x in ends) / e,
        "off_road_rate": sum(x == "off_road" for x in ends) / e,
        "timeout_rate": sum(x == "timeout" for x in ends) / e,
        "mean_return": float(np.mean(returns)),
        "mean_env_steps": float(np.mean(steps)),
        "mean_decisions": float(np.mean(decisions)),
        "saturation": saturated / sum(decisions),
        "discounted_return": float(np.mean(discounted)),
    }
    if value is not None:
        out["initial_value"] = float(np.mean(values))
    return out
