"""Build each method's env stack and Stable-Baselines3 model from the params.

=============  ==========================================  ===========================
method         env (on top of a ScenarioEnv)               learner
=============  ==========================================  ===========================
taec           LatentSkillWrapper (T decoded controls)     SAC over z
flat_taec      LatentSkillWrapper, execute_steps = 1       SAC over z
sac            the scenario itself (raw controls)          SAC
sac_constant   ActionRepeatWrapper (one control, T steps)  SAC
ppo            the scenario itself (raw controls)          PPO
=============  ==========================================  ===========================

Every learner uses one encoder for the Dict observation, shared between actor and critic
(``methods.encoder``: ``lean`` = :class:`~taec.methods.common.BevSpeedExtractor`, the
default; ``nature`` = SB3's default ``CombinedExtractor`` with NatureCNN, for comparison),
and counts iterations with :class:`~taec.methods.common.GradientStepCounter`. The SAC
methods use :class:`~taec.methods.sac_shared.SharedFeaturesSAC`, SB3's update with one
encoding per batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm

from taec.methods.common import BevSpeedExtractor, GradientStepCounter
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.methods.skill_env import ActionRepeatWrapper, LatentSkillWrapper
from taec.params import Params
from taec.vae import SkillVAE

__all__ = ["METHODS", "Agent", "method_env", "policy_kwargs_for", "make_agent"]

METHODS = ("taec", "flat_taec", "sac", "sac_constant", "ppo")


@dataclass
class Agent:
    """A method ready to learn: its env, its SB3 model and its iteration counter."""

    method: str
    env: gym.Env
    model: BaseAlgorithm
    iterations: GradientStepCounter


def method_env(method: str, scenario: gym.Env, vae: SkillVAE | None, params: Params) -> gym.Env:
    """Wrap ``scenario`` for ``method``; latent methods need the frozen ``vae``.

    SAC-constant holds each control for T = ``vae.main_horizon`` steps.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; accepted: {', '.join(METHODS)}")
    box = params.methods.latent_box
    if method in ("taec", "flat_taec"):
        if vae is None:
            raise ValueError(f"method {method!r} needs the skill VAE")
        steps = None if method == "taec" else 1
        return LatentSkillWrapper(scenario, vae, box, execute_steps=steps)
    if method == "sac_constant":
        return ActionRepeatWrapper(scenario, params.vae.main_horizon)
    return scenario


def policy_kwargs_for(params: Params) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` selecting the encoder named by ``methods.encoder``."""
    if params.methods.encoder == "nature":
        return {}  # SB3's default for Dict observations: CombinedExtractor + NatureCNN
    return {
        "features_extractor_class": BevSpeedExtractor,
        "features_extractor_kwargs": {
            "features_dim": params.methods.features_dim,
            "speed_scale": params.vehicle.speed_max_mps,
        },
    }


def make_agent(
    method: str,
    scenario: gym.Env,
    vae: SkillVAE | None,
    params: Params,
    seed: int,
    device: str = "auto",
) -> Agent:
    """The env stack and SB3 model of ``method``, seeded with ``seed``."""
    env = method_env(method, scenario, vae, params)
    policy_kwargs = policy_kwargs_for(params)
    model: BaseAlgorithm
    if method == "ppo":
        pp = params.methods.ppo_for(method)
        model = PPO(
            "MultiInputPolicy",
            env,
            learning_rate=pp.lr,
            gamma=pp.gamma,
            n_steps=pp.n_steps,
            batch_size=pp.batch_size,
            n_epochs=pp.n_epochs,
            policy_kwargs=policy_kwargs,
            seed=seed,
            device=device,
        )
        counter = GradientStepCounter(model.policy.optimizer)
    else:
        sp = params.methods.sac_for(method)
        policy_kwargs["share_features_extractor"] = True
        model = SharedFeaturesSAC(
            "MultiInputPolicy",
            env,
            learning_rate=sp.lr,
            gamma=sp.gamma,
            tau=sp.tau,
            batch_size=sp.batch_size,
            buffer_size=sp.buffer_size,
            learning_starts=sp.learning_starts,
            ent_coef=f"auto_{sp.initial_ent_coef}",
            policy_kwargs=policy_kwargs,
            seed=seed,
            device=device,
        )
        counter = GradientStepCounter(model.critic.optimizer)
    return Agent(method, env, model, counter)
