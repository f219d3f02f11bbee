"""Action wrappers that turn one policy decision into several simulator steps.

* :class:`LatentSkillWrapper` (TaEc-RL, Flat TaEc-RL): the action is a latent z in
  [-1, 1]^d, scaled to the latent box; the frozen VAE decoder turns z and the current
  ego speed into T controls, executed one per simulation step as the env's own
  ContinuousAction. The T rewards are summed into one transition (semi-MDP); the
  episode may end inside a skill, and then the skill stops there. ``execute_steps=1``
  gives Flat TaEc-RL: only the first decoded control runs, and a new z is chosen
  every step.
* :class:`ActionRepeatWrapper` (SAC-constant): one raw control held for T steps.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from taec.kinematics import Bicycle
from taec.params import Params
from taec.recording.episode import PLAN_ATTR
from taec.vae.model import SkillVAE

__all__ = ["LatentSkillWrapper", "ActionRepeatWrapper", "skill_to_world", "check_skill_env"]


def check_skill_env(vae: SkillVAE, params: Params) -> None:
    """Raise ValueError unless ``vae`` was trained for the vehicle of ``params``.

    The decoder integrates its controls with the bicycle saved in its model file; the
    simulator uses ``params.vehicle``. A model trained under other limits (a top speed
    of 15 m/s against the campaign's 10) would decode skills that the car then does not
    drive, silently. The error names each differing field and the stage that rebuilds
    the model. Modelled on SB3's ``check_env``. Returns None.
    """
    want = Bicycle.from_params(params.vehicle)
    have = vae.config.bicycle
    diff = [
        f"{k} {getattr(have, k)} (model) vs {getattr(want, k)} (params)"
        for k in want.__dataclass_fields__
        if getattr(have, k) != getattr(want, k)
    ]
    if diff:
        t, z = vae.config.horizon, vae.config.latent_dim
        raise ValueError(
            f"the skill VAE T{t}_z{z} was trained for another vehicle: {'; '.join(diff)}"
            f" (rebuild it: dvc repro vae@{t}-{z})"
        )


def skill_to_world(states: np.ndarray, x0: float, y0: float, heading0: float) -> np.ndarray:
    """Ego-frame skill states ``(T + 1, 4)`` -> world frame, same shape (x, y [m], heading)."""
    c, s = math.cos(heading0), math.sin(heading0)
    out = np.array(states, dtype=np.float64, copy=True)
    out[:, 0] = x0 + c * states[:, 0] - s * states[:, 1]
    out[:, 1] = y0 + s * states[:, 0] + c * states[:, 1]
    out[:, 2] = heading0 + states[:, 2]
    return out


class _MultiStep(gym.Wrapper):
    """Runs a sequence of normalised controls, summing rewards, stopping at the end."""

    def _run(self, controls: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        total = 0.0
        obs: Any = None
        term = trunc = False
        info: dict[str, Any] = {}
        steps = 0
        terms: dict[str, float] = {}
        for u in controls:
            obs, r, term, trunc, info = self.env.step(u)
            steps += 1
            total += float(r)
            for name, v in info.get("reward_terms", {}).items():
                terms[name] = terms.get(name, 0.0) + v
            if term or trunc:
                break
        info = dict(info)
        info["skill_steps"] = steps
        info["skill_reward_terms"] = terms
        return obs, total, term, trunc, info


class LatentSkillWrapper(_MultiStep):
    """Latent-skill actions (see the module docstring).

    Args:
        env: a :class:`~taec.envs.scenarios.ScenarioEnv` (or a wrapper of one).
        vae: the frozen skill VAE; its horizon is T.
        latent_box: the SAC action in [-1, 1]^d maps to z in [-latent_box, latent_box]^d.
        execute_steps: controls run per decision: T for TaEc-RL, 1 for Flat TaEc-RL.
    """

    def __init__(
        self, env: gym.Env, vae: SkillVAE, latent_box: float, execute_steps: int | None = None
    ) -> None:
        super().__init__(env)
        self.vae = vae.eval()
        for p in self.vae.parameters():
            p.requires_grad_(False)
        self.latent_box = float(latent_box)
        self.horizon = vae.config.horizon
        self.execute_steps = self.horizon if execute_steps is None else int(execute_steps)
        if not 1 <= self.execute_steps <= self.horizon:
            raise ValueError(f"execute_steps must be in [1, {self.horizon}]")
        d = vae.config.latent_dim
        self.action_space = spaces.Box(-1.0, 1.0, shape=(d,), dtype=np.float32)
        bike = vae.config.bicycle
        self._scale = np.array([bike.accel_max_mps2, bike.steer_max_rad])
        self.last_plan: np.ndarray | None = None
        """World-frame decoded states ``(T + 1, 4)`` of the latest decision."""

    def _ego(self) -> Any:
        """The controlled highway-env vehicle of the wrapped ScenarioEnv."""
        return getattr(self.env.unwrapped, "ego")  # noqa: B009  (Env has no typed ego)

    def decode(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Controls ``(T, 2)`` [m/s^2, rad] and ego-frame states ``(T + 1, 4)`` for an action."""
        z = torch.as_tensor(np.clip(action, -1.0, 1.0) * self.latent_box, dtype=torch.float32)
        ego = self._ego()
        v0 = torch.tensor([float(ego.speed)], dtype=torch.float32)
        v0 = v0.clamp(0.0, self.vae.config.bicycle.speed_max_mps)
        controls, states = self.vae.decode(z.reshape(1, -1), v0)
        return controls[0].numpy().astype(np.float64), states[0].numpy().astype(np.float64)

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Decode ``action`` and run ``execute_steps`` of its controls."""
        controls, states = self.decode(np.asarray(action, dtype=np.float64))
        ego = self._ego()
        self.last_plan = skill_to_world(states, ego.position[0], ego.position[1], ego.heading)
        if self.env.has_wrapper_attr(PLAN_ATTR):  # a recorder below: draw it where planned
            self.env.set_wrapper_attr(PLAN_ATTR, self.last_plan, force=False)
        normalised = (controls / self._scale).astype(np.float32)[: self.execute_steps]
        obs, r, term, trunc, info = self._run(normalised)
        info["skill_plan_world"] = self.last_plan
        info["skill_controls"] = controls[: info["skill_steps"]]
        return obs, r, term, trunc, info


class ActionRepeatWrapper(_MultiStep):
    """Hold one raw normalised control for ``repeat`` simulation steps (SAC-constant)."""

    def __init__(self, env: gym.Env, repeat: int) -> None:
        super().__init__(env)
        if repeat < 1:
            raise ValueError("repeat must be >= 1")
        self.repeat = int(repeat)

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Run ``action`` ``repeat`` times (fewer if the episode ends)."""
        a = np.asarray(action, dtype=np.float32)
        return self._run(np.repeat(a[None], self.repeat, axis=0))
