"""Every RL method as one registry entry, and the two learners they use.

To add a method, add one :class:`MethodSpec` to :data:`REGISTRY` (and its name to
``taec.params``' method list, which ``tests/test_agents.py`` checks against this one).
A spec holds everything else that used to branch on the method's name: its report
label and colour, whether it decodes latents with the skill VAE, how its env wraps a
scenario, how many simulator steps one decision runs, and its learner. A learner
(:class:`Learner`) builds the SB3 model from the params and names the optimiser whose
steps count as iterations. The table is modelled on rl-baselines3-zoo's ``ALGOS``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from taec.methods.sac_shared import SharedFeaturesSAC
from taec.methods.skill_env import ActionRepeatWrapper, LatentSkillWrapper, check_skill_env
from taec.params import Params
from taec.vae.model import SkillVAE

__all__ = [
    "Learner",
    "MethodSpec",
    "REGISTRY",
    "METHODS",
    "SKILL_METHODS",
    "method_spec",
    "method_inputs",
    "SAC_LEARNER",
    "PPO_LEARNER",
]


@dataclass(frozen=True)
class Learner:
    """An SB3 algorithm as the methods use it.

    ``build(method, venv, params, steps_per_decision, policy_kwargs, seed, device)``
    returns the model, with the method's own hyperparameters (``methods.sac_for`` /
    ``ppo_for``) and the discount per decision; ``counted(model)`` is the optimiser
    whose steps are the iterations (:class:`~taec.methods.common.GradientStepCounter`).
    """

    cls: type[BaseAlgorithm]
    build: Callable[..., BaseAlgorithm]
    counted: Callable[[BaseAlgorithm], torch.optim.Optimizer]


def _build_sac(
    method: str,
    venv: VecEnv,
    params: Params,
    k: int,
    policy_kwargs: dict[str, Any],
    seed: int,
    device: str,
) -> BaseAlgorithm:
    sp = params.methods.sac_for(method)
    ent_coef = f"auto_{sp.initial_ent_coef}" if sp.ent_coef == "auto" else sp.ent_coef
    return SharedFeaturesSAC(
        "MultiInputPolicy",
        venv,
        learning_rate=sp.lr,
        gamma=sp.decision_gamma(k),
        tau=sp.tau,
        batch_size=sp.batch_size,
        buffer_size=sp.buffer_size,
        learning_starts=sp.learning_starts,
        train_freq=sp.train_freq,
        gradient_steps=sp.gradient_steps,
        ent_coef=ent_coef,
        target_entropy=sp.target_entropy,
        policy_kwargs={**policy_kwargs, "share_features_extractor": True},
        encoder_loss=sp.encoder_loss,
        lr_decay=sp.lr_decay(),
        seed=seed,
        device=device,
    )


def _build_ppo(
    method: str,
    venv: VecEnv,
    params: Params,
    k: int,
    policy_kwargs: dict[str, Any],
    seed: int,
    device: str,
) -> BaseAlgorithm:
    pp = params.methods.ppo_for(method)
    return PPO(
        "MultiInputPolicy",
        venv,
        learning_rate=pp.lr,
        gamma=pp.decision_gamma(k),
        n_steps=pp.n_steps,
        batch_size=pp.batch_size,
        n_epochs=pp.n_epochs,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device=device,
    )


SAC_LEARNER = Learner(SharedFeaturesSAC, _build_sac, lambda m: m.critic.optimizer)  # type: ignore[attr-defined]
"""SAC, one encoding per batch; an iteration is a critic step (one per update)."""
PPO_LEARNER = Learner(PPO, _build_ppo, lambda m: m.policy.optimizer)  # type: ignore[union-attr]
"""PPO; an iteration is an optimiser step (one per minibatch)."""


@dataclass(frozen=True)
class MethodSpec:
    """One RL method: how it acts in a scenario, what learns it, how the report shows it.

    ``wrap(scenario, vae, params)`` returns the method's env on a ScenarioEnv;
    ``steps(vae, params)`` is the simulator steps one decision runs (its discount per
    decision is ``gamma_step ** steps``).
    """

    name: str
    label: str
    colour: str
    needs_vae: bool
    learner: Learner
    wrap: Callable[[gym.Env, SkillVAE | None, Params], gym.Env]
    steps: Callable[[SkillVAE | None, Params], int]


def _decoder(vae: SkillVAE | None, name: str, params: Params) -> SkillVAE:
    """``vae``, checked against the vehicle of ``params`` (:func:`check_skill_env`)."""
    if vae is None:
        raise ValueError(f"method {name!r} needs the skill VAE")
    check_skill_env(vae, params)
    return vae


def _raw(scenario: gym.Env, vae: SkillVAE | None, params: Params) -> gym.Env:
    return scenario


def _one_step(vae: SkillVAE | None, params: Params) -> int:
    return 1


REGISTRY: dict[str, MethodSpec] = {
    spec.name: spec
    for spec in (
        MethodSpec(
            "taec",
            "TaEc-RL",
            "C3",
            needs_vae=True,
            learner=SAC_LEARNER,
            wrap=lambda s, vae, p: LatentSkillWrapper(
                s, _decoder(vae, "taec", p), p.methods.latent_box, execute_steps=None
            ),
            steps=lambda vae, p: int(_decoder(vae, "taec", p).config.horizon),
        ),
        MethodSpec(
            "flat_taec",
            "Flat TaEc-RL",
            "C1",
            needs_vae=True,
            learner=SAC_LEARNER,
            wrap=lambda s, vae, p: LatentSkillWrapper(
                s, _decoder(vae, "flat_taec", p), p.methods.latent_box, execute_steps=1
            ),
            steps=_one_step,
        ),
        MethodSpec("sac", "SAC", "C0", False, SAC_LEARNER, _raw, _one_step),
        MethodSpec(
            "sac_constant",
            "SAC-constant",
            "C2",
            needs_vae=False,
            learner=SAC_LEARNER,
            wrap=lambda s, vae, p: ActionRepeatWrapper(s, p.vae.main_horizon),
            steps=lambda vae, p: p.vae.main_horizon,
        ),
        MethodSpec("ppo", "PPO", "C4", False, PPO_LEARNER, _raw, _one_step),
    )
}
"""Every method, in the report's order."""

METHODS = tuple(REGISTRY)
SKILL_METHODS = tuple(name for name, spec in REGISTRY.items() if spec.needs_vae)
"""The methods that decode latents with the VAE."""


def method_spec(name: str) -> MethodSpec:
    """The spec of method ``name``; ValueError naming the accepted ones otherwise."""
    if name not in REGISTRY:
        raise ValueError(f"unknown method {name!r}; accepted: {', '.join(METHODS)}")
    return REGISTRY[name]


def method_inputs(method: str, params: Params) -> dict[str, Any]:
    """The ``methods`` params that ``method`` reads, JSON-ready: its own hyperparameters
    (``sac_for`` / ``ppo_for``, overrides applied), the encoder, and for a skill method
    the latent box. A method without the VAE adds its simulator steps per decision
    (SAC-constant's hold, ``vae.main_horizon``); a skill method's steps come with the
    VAE's bytes. :func:`taec.methods.run.run_fingerprint` hashes this, so that a param
    one method ignores (the box, for SAC) leaves that method's runs and checkpoints valid.
    """
    spec = method_spec(method)
    m = params.methods
    hyper = m.ppo_for(method) if spec.learner is PPO_LEARNER else m.sac_for(method)
    out: dict[str, Any] = {
        "hyper": hyper.model_dump(mode="json"),
        "encoder": m.encoder,
        "features_dim": m.features_dim,
    }
    if spec.needs_vae:
        out["latent_box"] = m.latent_box
    else:
        out["steps_per_decision"] = spec.steps(None, params)
    return out
