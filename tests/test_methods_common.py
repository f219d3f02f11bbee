"""Iteration counting and the lean encoder, on SB3's SAC and PPO with a tiny env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC

from taec.methods.common import BevSpeedExtractor, GradientStepCounter


class _TinyDriving(gym.Env):
    """A stand-in with the scenarios' observation and action spaces (fast, no physics)."""

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {
                "bev": spaces.Box(0, 255, (5, 32, 32), np.uint8),
                "speed": spaces.Box(0.0, 15.0, (1,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.t = 0

    def _obs(self) -> dict:
        return {
            "bev": np.full((5, 32, 32), self.t % 255, np.uint8),
            "speed": np.array([min(self.t, 15)], np.float32),
        }

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):  # type: ignore[no-untyped-def]
        self.t += 1
        return self._obs(), float(action[0]), False, self.t >= 20, {}


def _kwargs() -> dict:
    return {
        "features_extractor_class": BevSpeedExtractor,
        "features_extractor_kwargs": {"features_dim": 32},
    }


def test_sac_iterations_are_gradient_steps() -> None:
    model = SAC(
        "MultiInputPolicy",
        _TinyDriving(),
        learning_starts=10,
        batch_size=8,
        buffer_size=200,
        policy_kwargs=_kwargs(),
        seed=0,
        device="cpu",
    )
    counter = GradientStepCounter(model.critic.optimizer)
    model.learn(total_timesteps=50)
    assert counter.count == model._n_updates == 40


def test_ppo_iterations_are_minibatch_steps() -> None:
    model = PPO(
        "MultiInputPolicy",
        _TinyDriving(),
        n_steps=32,
        batch_size=16,
        n_epochs=3,
        policy_kwargs=_kwargs(),
        seed=0,
        device="cpu",
    )
    counter = GradientStepCounter(model.policy.optimizer)
    model.learn(total_timesteps=64)
    assert counter.count == 2 * 3 * (32 // 16)


def test_extractor_output_shape_and_speed_feature() -> None:
    env = _TinyDriving()
    ext = BevSpeedExtractor(env.observation_space, features_dim=48, speed_scale=15.0)
    obs = {"bev": torch.rand(4, 5, 32, 32), "speed": torch.tensor([[0.0], [3.0], [7.5], [15.0]])}
    out = ext(obs)
    assert out.shape == (4, 48)
    torch.testing.assert_close(out[:, -1], torch.tensor([0.0, 0.2, 0.5, 1.0]))
