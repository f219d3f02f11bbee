"""Machinery shared by every method: the observation encoder and iteration counting."""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["BevSpeedExtractor", "GradientStepCounter"]


class BevSpeedExtractor(BaseFeaturesExtractor):
    """A lean CNN over the BEV, concatenated with the normalised ego speed.

    Input: ``Dict(bev=(5, H, W) in [0, 1] after SB3's image scaling, speed=(1,) [m/s])``.
    Three convolutions with ReLU — 16 channels, kernel 4, stride 4; 32, kernel 3,
    stride 2; 32, kernel 3, stride 2 — flattened into a linear layer of
    ``features_dim - 1`` units, then ``speed / speed_scale`` appended: output
    ``(B, features_dim)``. At 64 x 64 that is about 0.8 M multiply-adds per image against
    about 4.3 M for SB3's NatureCNN; the convolutions' backward pass is what sets
    learning speed on a CPU.

    Args:
        observation_space: the scenario's Dict space.
        features_dim: output size.
        speed_scale: divides the speed [m/s] (e.g. v_max).
    """

    def __init__(
        self, observation_space: spaces.Dict, features_dim: int = 128, speed_scale: float = 15.0
    ) -> None:
        super().__init__(observation_space, features_dim)
        bev = observation_space["bev"]
        assert isinstance(bev, spaces.Box) and bev.shape is not None
        c = bev.shape[0]
        self.cnn = nn.Sequential(
            nn.Conv2d(c, 16, kernel_size=4, stride=4),
            nn.ReLU(),
            nn.Conv2d(16, 32, kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 32, kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n_flat = self.cnn(torch.zeros(1, *bev.shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(n_flat, features_dim - 1), nn.ReLU())
        self.speed_scale = float(speed_scale)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features ``(B, features_dim)`` from ``bev (B, 5, H, W)`` and ``speed (B, 1)``."""
        return torch.cat([self.head(self.cnn(obs["bev"])), obs["speed"] / self.speed_scale], 1)


class GradientStepCounter:
    """Counts back-propagations ("iterations") as optimiser steps of one optimiser.

    For SAC that is the critic's optimiser (one step per gradient step; the actor and
    the entropy coefficient step with it); for PPO the policy's single optimiser (one
    step per minibatch). Uses torch's step post-hook, so SB3 is not modified.
    """

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        self.count = 0
        self._handle = optimizer.register_step_post_hook(self._hook)

    def _hook(self, optimizer: torch.optim.Optimizer, args: Any, kwargs: Any) -> None:
        self.count += 1

    def remove(self) -> None:
        """Stop counting."""
        self._handle.remove()
