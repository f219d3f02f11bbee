"""One training run: a method on a scenario with a seed, evaluated every N iterations.

The learning curve has one row per evaluation (and one before learning), with
``iteration`` (gradient steps so far), ``wall_time_s`` (everything: interaction and
learning), ``env_steps`` (simulation steps so far), ``success_rate``,
``road_completion``, ``crash_rate``, ``off_road_rate``, ``timeout_rate`` and
``mean_return``. Checkpointing and resume are not implemented yet (issue 5).
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from taec.methods.agents import Agent
from taec.methods.evaluate import eval_seeds, evaluate

__all__ = ["EvalEveryIterations", "learn_with_curve"]


class EvalEveryIterations(BaseCallback):
    """Evaluates ``agent`` every ``eval_every`` iterations and stops at ``iterations``."""

    def __init__(
        self, agent: Agent, eval_env: gym.Env, iterations: int, eval_every: int, episodes: int
    ) -> None:
        super().__init__()
        self.agent, self.eval_env = agent, eval_env
        self.iterations, self.eval_every = iterations, eval_every
        self.seeds = eval_seeds(episodes)
        self.curve: list[dict[str, Any]] = []
        self.env_steps = 0
        self.t0 = time.perf_counter()
        self._next = 0

    def _policy(self, obs: Any) -> np.ndarray:
        action, _ = self.agent.model.predict(obs, deterministic=True)
        return np.asarray(action)

    def _evaluate(self) -> None:
        row: dict[str, Any] = {
            "iteration": self.agent.iterations.count,
            "wall_time_s": time.perf_counter() - self.t0,
            "env_steps": self.env_steps,
        }
        row.update(evaluate(self.eval_env, self._policy, self.seeds))
        row.pop("mean_env_steps", None)
        self.curve.append(row)
        self._next += self.eval_every

    def _on_training_start(self) -> None:
        self.t0 = time.perf_counter()
        self._evaluate()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            self.env_steps += int(info.get("skill_steps", 1))
        if self.agent.iterations.count >= self._next:
            self._evaluate()
        return self.agent.iterations.count < self.iterations


def learn_with_curve(
    agent: Agent, eval_env: gym.Env, iterations: int, eval_every: int, episodes: int
) -> list[dict[str, Any]]:
    """Train ``agent`` until ``iterations`` gradient steps; return the learning curve.

    ``eval_env`` must be its own env instance (same scenario and method wrapper), never
    the training env: evaluating resets it.
    """
    cb = EvalEveryIterations(agent, eval_env, iterations, eval_every, episodes)
    agent.model.learn(total_timesteps=10**12, callback=cb)
    if not cb.curve or cb.curve[-1]["iteration"] < agent.iterations.count:
        cb._evaluate()
    return cb.curve
