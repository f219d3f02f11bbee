"""What a learner believes, for the learning curve: its value of a state and its α.

Issue 15 asks why a run fails before anything is changed: Q-values against the real
returns, and the entropy coefficient over training. These read them from SB3 models
without touching their training state.
"""

from __future__ import annotations

import math
from typing import Any

import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm

__all__ = ["state_value", "entropy_coefficient"]


def state_value(model: BaseAlgorithm, obs: Any) -> float:
    """The learner's value of one observation (a dict of arrays, unbatched).

    SAC: min over its critics of Q(s, a) at the deterministic action a (the quantity
    its target estimates, without the entropy bonus). PPO: its value head V(s).
    """
    policy = model.policy
    with th.no_grad():
        obs_t, _ = policy.obs_to_tensor(obs)
        if isinstance(model, PPO):
            return float(policy.predict_values(obs_t).item())  # type: ignore[operator]
        assert isinstance(model, SAC)
        action = model.actor(obs_t, deterministic=True)
        q = th.cat(model.critic(obs_t, action), dim=1)
        return float(q.min().item())


def entropy_coefficient(model: BaseAlgorithm) -> float:
    """SAC's α now (tuned or fixed); NaN for PPO, whose entropy bonus is not α."""
    if not isinstance(model, SAC):
        return math.nan
    log = getattr(model, "log_ent_coef", None)
    if log is not None:
        return float(th.exp(log.detach()).item())
    return float(model.ent_coef_tensor.item())
