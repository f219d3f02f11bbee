"""The training callback: evaluate every N iterations, checkpoint, stop at the budget.

Modelled on SB3's ``EvalCallback`` (``stable_baselines3/common/callbacks.py``), but
counted in gradient steps, not environment steps (the paper's "iterations"), with the
diagnostics of the learning curve (:mod:`taec.methods.run`) and checkpoints that a
resume can replay exactly.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from taec.methods.agents import Agent
from taec.methods.checkpoint import RunState
from taec.methods.evaluate import eval_seeds, evaluate
from taec.methods.introspect import entropy_coefficient, state_value

__all__ = ["EvalEveryIterations"]


class EvalEveryIterations(BaseCallback):
    """Evaluates every ``eval_every`` iterations, checkpoints, and stops at ``iterations``.

    ``state`` carries what a resumed run already did (curve, env steps, wall and CPU
    time). ``on_evaluate()``, when given, is called at each evaluation (e.g.
    :meth:`taec.provenance.SharingSampler.sample`).
    ``checkpoint(state)`` is called every ``checkpoint_every`` iterations (after the
    evaluation due at the same iteration, if any). With ``at_episode_start`` (one env, an
    off-policy learner) it waits for the first training episode to begin after that
    mark, at the start of SB3's next rollout: the last transition is then stored and
    trained on, and the new episode can be replayed from its index, so a resume is exact.
    """

    def __init__(
        self,
        agent: Agent,
        eval_env: gym.Env,
        iterations: int,
        eval_every: int,
        episodes: int,
        state: RunState | None = None,
        checkpoint_every: int | None = None,
        checkpoint: Any = None,
        progress: tqdm | None = None,
        at_episode_start: bool = False,
        on_evaluate: Callable[[], None] | None = None,
    ) -> None:
        super().__init__()
        self.agent, self.eval_env = agent, eval_env
        self.iterations, self.eval_every = iterations, eval_every
        self.seeds = eval_seeds(episodes)
        self.state = state or RunState(fingerprint="")
        self.checkpoint_every, self._checkpoint = checkpoint_every, checkpoint
        self.progress = progress
        done = self.state.iterations
        self._next_eval = (done // eval_every + 1) * eval_every if self.state.curve else 0
        every = checkpoint_every or 0
        self._next_ckpt = (done // every + 1) * every if every else None
        self._t0 = time.perf_counter()
        self._wall0 = self.state.wall_time_s
        self._c0 = time.process_time()
        self._cpu0 = self.state.cpu_time_s
        self.on_evaluate = on_evaluate
        self.at_episode_start = at_episode_start
        self._due = False
        self._episode_ended = False

    @property
    def curve(self) -> list[dict[str, Any]]:
        """The learning curve so far (rows as in the module docstring)."""
        return self.state.curve

    def _sync(self) -> None:
        self.state.iterations = self.agent.iterations.count
        self.state.wall_time_s = self._wall0 + time.perf_counter() - self._t0
        if self._cpu0 is not None:  # process CPU: user + system, every thread [s]
            self.state.cpu_time_s = self._cpu0 + time.process_time() - self._c0

    def _policy(self, obs: Any) -> np.ndarray:
        action, _ = self.agent.model.predict(obs, deterministic=True)
        return np.asarray(action)

    def evaluate_now(self) -> None:
        """Append one evaluation row at the current iteration."""
        self._sync()
        row: dict[str, Any] = {
            "iteration": self.state.iterations,
            "wall_time_s": round(self.state.wall_time_s, 3),
            "env_steps": self.state.env_steps,
        }
        cpu = self.state.cpu_time_s
        row["cpu_time_s"] = float("nan") if cpu is None else round(cpu, 3)
        if self.on_evaluate is not None:
            self.on_evaluate()
        model = self.agent.model
        row.update(
            evaluate(
                self.eval_env,
                self._policy,
                self.seeds,
                gamma=float(model.gamma),  # type: ignore[attr-defined]
                value=lambda obs: state_value(model, obs),
            )
        )
        row["ent_coef"] = entropy_coefficient(model)
        row.pop("mean_env_steps", None)
        self.state.curve.append(row)
        self._next_eval = (self.state.iterations // self.eval_every + 1) * self.eval_every
        if self.progress is not None:
            self.progress.set_postfix(
                success=row["success_rate"], completion=round(row["road_completion"], 2)
            )

    def _on_training_start(self) -> None:
        self._t0, self._c0 = time.perf_counter(), time.process_time()
        if not self.state.curve:
            self.evaluate_now()

    def _save(self, at_episode_start: bool) -> None:
        self._sync()
        self.state.at_episode_start = at_episode_start
        self._checkpoint(self.state)
        every = self.checkpoint_every or 1
        self._next_ckpt = (self.agent.iterations.count // every + 1) * every
        self._due = False

    def _on_rollout_start(self) -> None:
        if self._due and self._episode_ended and self.agent.iterations.count < self.iterations:
            self._save(at_episode_start=True)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            self.state.env_steps += int(info.get("skill_steps", 1))
        self._episode_ended = bool(np.all(self.locals.get("dones", [False])))
        count = self.agent.iterations.count
        if self.progress is not None:
            self.progress.update(count - self.progress.n)
        if count >= self._next_eval:
            self.evaluate_now()
        if self._next_ckpt is not None and count >= self._next_ckpt and count < self.iterations:
            if self.at_episode_start:
                self._due = True  # saved when the next rollout starts a new episode
            else:
                self._save(at_episode_start=False)
        return count < self.iterations
