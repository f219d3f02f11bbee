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
encoding per batch. Each method's entry (label, wrapper, learner) is in
:mod:`taec.methods.registry`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from taec.methods.common import BevSpeedExtractor, GradientStepCounter
from taec.methods.episodes import EpisodeSeeds
from taec.methods.registry import METHODS, SKILL_METHODS, method_spec
from taec.params import Params
from taec.vae.model import SkillVAE

__all__ = [
    "METHODS",
    "SKILL_METHODS",
    "Agent",
    "method_env",
    "steps_per_decision",
    "policy_kwargs_for",
    "make_agent",
]


@dataclass
class Agent:
    """A method ready to learn: its (vectorised) env, its SB3 model, its iteration counter."""

    method: str
    env: VecEnv
    model: BaseAlgorithm
    iterations: GradientStepCounter


def method_env(method: str, scenario: gym.Env, vae: SkillVAE | None, params: Params) -> gym.Env:
    """Wrap ``scenario`` for ``method`` (its registry entry); latent methods need the
    frozen ``vae``. SAC-constant holds each control for T = ``vae.main_horizon`` steps."""
    return method_spec(method).wrap(scenario, vae, params)


def steps_per_decision(method: str, vae: SkillVAE | None, params: Params) -> int:
    """Simulator steps one decision of ``method`` runs: T for ``taec`` (the decoder's
    horizon) and ``sac_constant`` (``vae.main_horizon``), 1 for the others."""
    return method_spec(method).steps(vae, params)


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
    scenario: gym.Env | Sequence[gym.Env],
    vae: SkillVAE | None,
    params: Params,
    seed: int,
    device: str = "auto",
) -> Agent:
    """The env stack and SB3 model of ``method``, seeded with ``seed``.

    ``scenario`` is one scenario env or ``train.n_envs`` of them: each is wrapped for the
    method and Monitor, as SB3 would, into one DummyVecEnv (a single process: the
    decoder and the learner share the run's cores). The discount per decision is
    ``gamma_step ** steps_per_decision`` unless ``gamma`` is set.
    """
    spec = method_spec(method)
    scenarios = [scenario] if isinstance(scenario, gym.Env) else list(scenario)
    # Each training episode is seeded by its index (taec.methods.episodes): exact resume.
    envs = [
        Monitor(spec.wrap(EpisodeSeeds(s, seed, i), vae, params)) for i, s in enumerate(scenarios)
    ]
    venv = DummyVecEnv([lambda e=e: e for e in envs])  # type: ignore[misc]
    k = spec.steps(vae, params)
    model = spec.learner.build(method, venv, params, k, policy_kwargs_for(params), seed, device)
    return Agent(method, venv, model, GradientStepCounter(spec.learner.counted(model)))
