"""SAC that encodes each sampled batch once: the same update as SB3's, fewer passes.

SB3's ``SAC.train`` with ``share_features_extractor=True`` runs the (shared) encoder five
times per gradient step (actor on s, actor on s', target critic on s', critic on s
twice) and converts the uint8 BEV to float each time. With a shared encoder only the
actor loss trains it (``ContinuousCritic.forward`` extracts under ``no_grad``), and the
critic's optimiser does not hold its weights, so the features of ``s`` are the same in
every one of those passes. :class:`SharedFeaturesSAC` therefore converts each batch once
and runs the encoder three times: on s (with gradient, for the actor), on s' (online,
for the next action) and on s' (target). Every loss, optimiser step and Polyak update is
SB3's, in SB3's order; ``tests/test_sac_shared.py`` checks one update against SB3's to
float precision. Subclassing SB3 rather than writing SAC from scratch keeps its replay
buffer, entropy tuning, saving and logging.

``encoder_loss="critic"`` turns the sharing around, as pixel-based SAC does (SAC-AE,
DrQ): the TD loss trains the encoder (the critic's optimiser holds its weights) and the
actor reads the same batch's features, detached (encoded before the critic's step).
With SB3's way (``"actor"``) the encoder learns only
what moves the actor's action along the critic's gradient, and the critic never shapes
the features it reads; on the highway four of five TaEc-RL policies then played one
skill whatever the state (``docs/measured/space_probe/``). Still three encoder passes.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from stable_baselines3.common.utils import polyak_update, update_learning_rate
from stable_baselines3.sac.policies import LOG_STD_MAX, LOG_STD_MIN
from torch.nn import functional as F

__all__ = ["SharedFeaturesSAC", "preprocess_batch"]


def preprocess_batch(obs: Any, space: spaces.Space, normalize_images: bool) -> Any:
    """SB3's ``preprocess_obs`` of a sampled batch, with uint8 images scaled in place.

    ``x.float() / 255`` allocates the float batch twice (the cast, then the quotient);
    ``x.float().div_(255)`` computes the same floats into the cast's own buffer, about
    1 ms less per (64, 5, 64, 64) batch on this CPU. Every other space goes to SB3.
    Returns the same structure as ``obs``: a dict of float tensors for a Dict space.
    """
    if isinstance(space, spaces.Dict):
        return {
            key: preprocess_batch(obs[key], sub, normalize_images) for key, sub in space.items()
        }
    if normalize_images and obs.dtype == th.uint8 and is_image_space(space):
        return obs.float().div_(255.0)
    return preprocess_obs(obs, space, normalize_images=normalize_images)


class SharedFeaturesSAC(SAC):
    """SB3 SAC whose ``train`` reuses one encoding of each batch (see the module docstring).

    Needs ``policy_kwargs["share_features_extractor"] = True`` and no gSDE.
    ``encoder_loss``: ``"actor"`` (SB3's update) or ``"critic"`` (module docstring).
    """

    def __init__(
        self,
        *args: Any,
        encoder_loss: str = "actor",
        lr_decay: tuple[int, int, float] | None = None,
        **kwargs: Any,
    ) -> None:
        if encoder_loss not in ("actor", "critic"):
            raise ValueError(f"encoder_loss: got {encoder_loss!r}; accepted: actor, critic")
        # before SB3's __init__ runs _setup_model; "actor" by default, because a model saved
        # before the option existed has no such attribute and was trained SB3's way
        self.encoder_loss = encoder_loss
        self.lr_decay = lr_decay
        super().__init__(*args, **kwargs)

    def learning_rate_at(self, updates: int) -> float:
        """Learning rate of gradient step ``updates`` (0-based): the initial rate, or with
        ``lr_decay = (start, end, final)`` the initial rate until ``start``, then linear
        to ``final`` at ``end``, held after. Keyed on the gradient steps done, which a
        checkpoint keeps, rather than on SB3's progress within one ``learn`` call, which
        restarts with each resumed piece of a run."""
        decay = getattr(self, "lr_decay", None)  # absent from models saved before it existed
        lr0 = float(self.lr_schedule(1.0))  # taec builds SAC with a constant rate
        if decay is None:
            return lr0
        start, end, final = decay
        frac = min(max((updates - start) / (end - start), 0.0), 1.0)
        return lr0 + frac * (float(final) - lr0)

    def _update_learning_rate(self, optimizers: Any) -> None:
        """SB3's update, with :meth:`learning_rate_at` of the gradient steps done."""
        if getattr(self, "lr_decay", None) is None:
            super()._update_learning_rate(optimizers)
            return
        lr = self.learning_rate_at(self._n_updates)
        self.logger.record("train/learning_rate", lr)
        for optimizer in optimizers if isinstance(optimizers, list) else [optimizers]:
            update_learning_rate(optimizer, lr)

    def _setup_model(self) -> None:
        super()._setup_model()
        if not self.policy.share_features_extractor:
            raise ValueError("SharedFeaturesSAC needs share_features_extractor=True")
        if self.use_sde:
            raise ValueError("SharedFeaturesSAC does not support gSDE")
        if self.encoder_loss == "critic":  # the encoder's weights move to the critic's optimiser
            make = self.policy.optimizer_class  # as SB3's SACPolicy._build makes them
            kwargs: dict[str, Any] = {"lr": self.lr_schedule(1), **self.policy.optimizer_kwargs}
            encoder = set(self.actor.features_extractor.parameters())
            actor_params = [q for q in self.actor.parameters() if q not in encoder]
            critic_params = list(self.critic.parameters())  # holds the shared encoder too
            self.actor.optimizer = make(actor_params, **kwargs)
            self.critic.optimizer = make(critic_params, **kwargs)

    def _actor_from_features(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Squashed actions ``(B, d)`` and log-probabilities ``(B, 1)`` from features."""
        latent = self.actor.latent_pi(features)
        mean = self.actor.mu(latent)
        log_std = th.clamp(self.actor.log_std(latent), LOG_STD_MIN, LOG_STD_MAX)  # type: ignore[operator]
        actions, log_prob = self.actor.action_dist.log_prob_from_params(mean, log_std)  # type: ignore[call-arg]
        return actions, log_prob.reshape(-1, 1)

    def _q(self, critic: th.nn.Module, features: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """Twin Q-values ``(B, n_critics)`` of a critic's heads on given features."""
        x = th.cat([features, actions], dim=1)
        return th.cat([q(x) for q in critic.q_networks], dim=1)  # type: ignore[union-attr]

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``gradient_steps`` SAC updates on batches of ``batch_size`` (SB3's semantics)."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)
        space, normalize = self.observation_space, self.policy.normalize_images
        encoder = self.actor.features_extractor
        target_encoder = self.critic_target.features_extractor
        ent_coef_losses, ent_coefs, actor_losses, critic_losses = [], [], [], []
        by_critic = self.encoder_loss == "critic"

        for gradient_step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = data.discounts if data.discounts is not None else self.gamma
            obs = preprocess_batch(data.observations, space, normalize)
            next_obs = preprocess_batch(data.next_observations, space, normalize)

            features = encoder(obs)  # the only pass with gradient: one loss trains it
            fixed = features.detach()  # what the loss that does not train the encoder reads
            actions_pi, log_prob = self._actor_from_features(fixed if by_critic else features)

            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(
                    self.log_ent_coef * (log_prob + self.target_entropy).detach()
                ).mean()
                ent_coef_losses.append(ent_coef_loss.item())
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())

            with th.no_grad():
                next_actions, next_log_prob = self._actor_from_features(encoder(next_obs))
                next_q = self._q(self.critic_target, target_encoder(next_obs), next_actions)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                next_q = next_q - ent_coef * next_log_prob
                target_q = data.rewards + (1 - data.dones) * discounts * next_q

            # SB3's critic extracts under no_grad when shared; by_critic, the TD loss trains it
            current_q = self._q(self.critic, features if by_critic else fixed, data.actions)
            critic_loss = 0.5 * sum(
                F.mse_loss(current_q[:, i : i + 1], target_q) for i in range(current_q.shape[1])
            )
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            min_qf_pi, _ = th.min(self._q(self.critic, fixed, actions_pi), dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_qf_pi).mean()
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
