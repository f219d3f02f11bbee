"""SharedFeaturesSAC makes exactly SB3's SAC update, with fewer encoder passes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.logger import configure
from stable_baselines3.common.preprocessing import preprocess_obs

from taec.methods.common import BevSpeedExtractor
from taec.methods.sac_shared import SharedFeaturesSAC, preprocess_batch


class _RandomBev(gym.Env):
    """A Dict-observation env with random uint8 BEVs; only its spaces matter here."""

    observation_space = spaces.Dict(
        {
            "bev": spaces.Box(0, 255, shape=(5, 32, 32), dtype=np.uint8),
            "speed": spaces.Box(0.0, 15.0, shape=(1,), dtype=np.float32),
        }
    )
    action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), float(np.sum(action)), False, False, {}


def _model(cls: type[SAC], **extra: Any) -> SAC:
    kwargs = {
        "features_extractor_class": BevSpeedExtractor,
        "features_extractor_kwargs": {"features_dim": 16},
        "share_features_extractor": True,
        "net_arch": [32, 32],
    }
    return cls(
        "MultiInputPolicy",
        _RandomBev(),
        batch_size=16,
        buffer_size=200,
        learning_starts=0,
        ent_coef="auto_0.2",
        policy_kwargs=kwargs,
        seed=0,
        device="cpu",
        **extra,
    )


def _fill(*models: SAC) -> None:
    """The same 64 random transitions into each model's replay buffer."""
    rng = np.random.default_rng(0)

    def obs() -> dict[str, np.ndarray]:
        bev = rng.integers(0, 256, (1, 5, 32, 32), dtype=np.uint8)
        return {"bev": bev, "speed": rng.random((1, 1)) * 15}

    for _ in range(64):
        o, nxt = obs(), obs()
        act, rew, done = rng.uniform(-1, 1, (1, 3)), rng.normal(size=1), rng.random(1) < 0.1
        for m in models:
            m.replay_buffer.add(o, nxt, act, rew, done, [{}])  # type: ignore[union-attr]


def test_update_equals_sb3_sac() -> None:
    ref, fast = _model(SAC), _model(SharedFeaturesSAC)
    fast.policy.load_state_dict(ref.policy.state_dict())
    with torch.no_grad():
        fast.log_ent_coef.copy_(ref.log_ent_coef)
    _fill(ref, fast)
    for m in (ref, fast):
        m.set_logger(configure(None, []))
        np.random.seed(1)  # noqa: NPY002  (SB3 samples the buffer with it)
        torch.manual_seed(1)
        m.train(gradient_steps=5, batch_size=16)
    fast_state = fast.policy.state_dict()
    for name, a in ref.policy.state_dict().items():
        b = fast_state[name]
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=name)
    assert torch.allclose(ref.log_ent_coef, fast.log_ent_coef)
    assert fast._n_updates == ref._n_updates == 5
    # The update did change the weights (the comparison is not vacuous).
    before = _model(SAC).policy.state_dict()
    moved = [k for k, v in fast.policy.state_dict().items() if not torch.equal(v, before[k])]
    assert any("features_extractor" in k for k in moved) and any("qf0" in k for k in moved)


def test_needs_a_shared_encoder() -> None:
    with pytest.raises(ValueError, match="share_features_extractor"):
        SharedFeaturesSAC(
            "MultiInputPolicy",
            _RandomBev(),
            policy_kwargs={"features_extractor_class": BevSpeedExtractor},
            device="cpu",
        )


def test_preprocess_batch_equals_sb3_and_leaves_the_batch_alone() -> None:
    space = _RandomBev.observation_space
    rng = np.random.default_rng(0)
    batch = {
        "bev": torch.as_tensor(rng.integers(0, 256, (8, 5, 32, 32), dtype=np.uint8)),
        "speed": torch.as_tensor(rng.uniform(0, 15, (8, 1)).astype(np.float32)),
    }
    before = {k: v.clone() for k, v in batch.items()}
    for normalize in (True, False):
        ours = preprocess_batch(batch, space, normalize)
        sb3 = preprocess_obs(batch, space, normalize_images=normalize)
        assert isinstance(ours, dict) and isinstance(sb3, dict)
        for key in sb3:
            assert ours[key].dtype == sb3[key].dtype == torch.float32
            assert torch.equal(ours[key], sb3[key]), key
    for key, value in batch.items():
        assert torch.equal(value, before[key])


def _encoder_moves(model: SAC, frozen: str) -> bool:
    """Train ``model`` 5 steps with the ``frozen`` ("actor" or "critic") optimiser's
    learning rate at 0; return whether the shared encoder's weights changed."""
    model.set_logger(configure(None, []))
    model._update_learning_rate = lambda optimizers: None  # type: ignore[method-assign]
    optimizer = model.actor.optimizer if frozen == "actor" else model.critic.optimizer
    for group in optimizer.param_groups:
        group["lr"] = 0.0
    before = [q.detach().clone() for q in model.actor.features_extractor.parameters()]
    np.random.seed(1)  # noqa: NPY002  (SB3 samples the buffer with it)
    torch.manual_seed(1)
    model.train(gradient_steps=5, batch_size=16)
    after = list(model.actor.features_extractor.parameters())
    return any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))


@pytest.mark.parametrize("encoder_loss", ["actor", "critic"])
def test_one_loss_trains_the_shared_encoder(encoder_loss: str) -> None:
    other = "critic" if encoder_loss == "actor" else "actor"
    # the named loss moves the encoder even with the other optimiser frozen ...
    m = _model(SharedFeaturesSAC, encoder_loss=encoder_loss)
    _fill(m)
    assert _encoder_moves(m, frozen=other)
    # ... and with its own optimiser frozen the encoder stays where it is
    m = _model(SharedFeaturesSAC, encoder_loss=encoder_loss)
    _fill(m)
    assert not _encoder_moves(m, frozen=encoder_loss)
    encoder = set(m.actor.features_extractor.parameters())
    owner = m.critic.optimizer if encoder_loss == "critic" else m.actor.optimizer
    held = {q for g in owner.param_groups for q in g["params"]}
    assert encoder <= held


def test_critic_trained_encoder_survives_save_and_load(tmp_path: Path) -> None:
    m = _model(SharedFeaturesSAC, encoder_loss="critic")
    _fill(m)
    m.set_logger(configure(None, []))
    m.train(gradient_steps=2, batch_size=16)
    m.save(tmp_path / "model.zip")
    back = SharedFeaturesSAC.load(tmp_path / "model.zip", device="cpu")
    assert back.encoder_loss == "critic"
    held = {q for g in back.critic.optimizer.param_groups for q in g["params"]}
    assert set(back.actor.features_extractor.parameters()) <= held
    state = back.critic.optimizer.state_dict()["state"]
    assert len(state) == len(held)  # Adam's moments came back for every weight, encoder too


def test_encoder_loss_must_be_actor_or_critic() -> None:
    with pytest.raises(ValueError, match="accepted: actor, critic"):
        _model(SharedFeaturesSAC, encoder_loss="both")


def _lrs(model: SAC) -> list[float]:
    """The learning rate of every optimiser's first group."""
    opts = [model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer]
    return [o.param_groups[0]["lr"] for o in opts if o is not None]


def test_late_decay_follows_the_gradient_steps_done_and_survives_save_and_load(
    tmp_path: Path,
) -> None:
    # 1e-3 until step 2, then linear to 1e-4 at step 6, held after
    m = _model(SharedFeaturesSAC, learning_rate=1e-3, lr_decay=(2, 6, 1e-4))
    assert [m.learning_rate_at(n) for n in (0, 2, 4, 6, 9)] == pytest.approx(
        [1e-3, 1e-3, 5.5e-4, 1e-4, 1e-4]
    )
    _fill(m)
    m.set_logger(configure(None, []))
    m.train(gradient_steps=1, batch_size=16)  # the rate is set before each round
    assert _lrs(m) == pytest.approx([1e-3] * 3)
    m._n_updates = 4  # a round that starts after four steps
    m.train(gradient_steps=1, batch_size=16)
    assert _lrs(m) == pytest.approx([5.5e-4] * 3)
    # a resumed piece: SB3's progress restarts with each learn call, the steps done do not
    m.save(tmp_path / "model.zip")
    back = SharedFeaturesSAC.load(tmp_path / "model.zip", device="cpu")
    back.set_logger(configure(None, []))
    back._current_progress_remaining = 1.0
    _fill(back)
    back.train(gradient_steps=1, batch_size=16)  # step 5 of 6
    assert _lrs(back) == pytest.approx([3.25e-4] * 3)


def test_without_decay_the_rate_is_sb3s_constant() -> None:
    m = _model(SharedFeaturesSAC, learning_rate=1e-3)
    _fill(m)
    m.set_logger(configure(None, []))
    m._n_updates = 50_000
    m.train(gradient_steps=1, batch_size=16)
    assert _lrs(m) == pytest.approx([1e-3] * 3)
