"""Checkpoints: a damaged one is set aside and the run starts over, never resumed."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC

from taec.executor import run_jobs
from taec.methods.checkpoint import (
    RunState,
    checkpoint_damage,
    model_zip_bytes,
    restore_buffer,
    resumable_state,
    save_checkpoint,
)
from taec.methods.episodes import EpisodeSeeds, episode_seed


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    model = SAC("MlpPolicy", gym.make("Pendulum-v1"), buffer_size=200, learning_starts=10, seed=0)
    model.learn(40)
    d = tmp_path / "ckpt"
    save_checkpoint(d, model, RunState("fp", iterations=30, env_steps=40))
    return d


def _flip(path: Path, at: int) -> None:
    b = bytearray(path.read_bytes())
    b[at] ^= 0xFF
    path.write_bytes(bytes(b))


def test_a_sound_checkpoint_resumes(checkpoint: Path) -> None:
    assert checkpoint_damage(checkpoint) is None
    state = resumable_state(checkpoint, "fp")
    assert state is not None and state.iterations == 30
    model = SAC("MlpPolicy", gym.make("Pendulum-v1"), buffer_size=200)
    assert restore_buffer(checkpoint, model) == 40


def _damage_model(d: Path) -> None:
    # a byte inside the first member's data: the CRC no longer matches
    _flip(d / "model.zip", 200)


def _truncate_buffer(d: Path) -> None:
    f = d / "buffer" / "rewards.npy"
    f.write_bytes(f.read_bytes()[:-16])


def _garble_rng(d: Path) -> None:
    (d / "rng.pkl").write_bytes(b"not a pickle")


@pytest.mark.parametrize(
    "damage, named",
    [(_damage_model, "model.zip"), (_truncate_buffer, "rewards.npy"), (_garble_rng, "rng.pkl")],
)
def test_a_damaged_checkpoint_is_set_aside_and_the_run_starts_over(
    checkpoint: Path, damage, named: str, capsys: pytest.CaptureFixture[str]
) -> None:  # type: ignore[no-untyped-def]
    damage(checkpoint)
    assert named in (checkpoint_damage(checkpoint) or "")
    assert resumable_state(checkpoint, "fp") is None
    aside = checkpoint.with_name("ckpt.damaged")
    assert not checkpoint.exists() and (aside / "state.json").is_file()  # kept, not deleted
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "checkpoint damaged" in err and named in err


def test_another_runs_checkpoint_is_not_touched(checkpoint: Path) -> None:
    assert resumable_state(checkpoint, "other fingerprint") is None
    assert checkpoint.is_dir()
    assert np.load(checkpoint / "buffer" / "rewards.npy").shape[0] == 40


def test_training_episodes_are_seeded_by_their_index_alone() -> None:
    class Probe(gym.Env):
        observation_space = gym.spaces.Discrete(1)
        action_space = gym.spaces.Discrete(1)

        def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
            self.seen = seed
            return 0, {}

    a, b = EpisodeSeeds(Probe(), run_seed=3, env_index=0), EpisodeSeeds(Probe(), 3, 0)
    seeds_a = [(a.reset(seed=123), a.env.seen)[1] for _ in range(4)]  # a caller's seed: ignored
    b.next_episode = 2  # a resume into episode 2 replays it
    b.reset()
    assert b.env.seen == seeds_a[2] == episode_seed(3, 0, 2)
    assert len(set(seeds_a)) == 4 and episode_seed(3, 1, 2) != episode_seed(3, 0, 2)


def _pendulum_model_bytes(seed: int) -> bytes:
    """model.zip bytes of a small SAC trained in this (fresh) process."""
    model = SAC(
        "MlpPolicy", gym.make("Pendulum-v1"), buffer_size=200, learning_starts=10, seed=seed
    )
    model.learn(20)
    return model_zip_bytes(model)


def test_the_same_model_saves_to_the_same_bytes_in_any_process() -> None:
    # issue 19 §5: SB3's archive lists each saved class's functions with their memory
    # addresses, which differ from process to process (and node to node)
    a, b = run_jobs(_pendulum_model_bytes, [0, 0], executor="local")
    assert a == b
    c = run_jobs(_pendulum_model_bytes, [1], executor="local")[0]
    assert c != a  # another seed, another model: the bytes say so
    with zipfile.ZipFile(io.BytesIO(a)) as z:
        assert b" at 0x" not in z.read("data")
        SAC.load(io.BytesIO(a))  # and SB3 still loads it


def test_cpu_time_and_sharing_survive_a_resume_and_old_checkpoints_say_unknown(
    checkpoint: Path,
) -> None:
    path = checkpoint / "state.json"
    saved = json.loads(path.read_text())
    saved.update(cpu_time_s=12.5, sharing={"samples": 3, "other_runs_max": 1})
    path.write_text(json.dumps(saved))
    state = resumable_state(checkpoint, "fp")
    assert state is not None and state.cpu_time_s == 12.5
    assert state.sharing == {"samples": 3, "other_runs_max": 1}
    # a checkpoint from before CPU time was recorded: its CPU time so far is unknown
    for key in ("cpu_time_s", "sharing"):
        del saved[key]
    path.write_text(json.dumps({**saved, "curve": [{"iteration": 0}]}))
    old = resumable_state(checkpoint, "fp")
    assert old is not None and old.cpu_time_s is None and old.sharing == {}
    path.write_text(json.dumps({**saved, "curve": []}))  # nothing ran yet: nothing unknown
    fresh = resumable_state(checkpoint, "fp")
    assert fresh is not None and fresh.cpu_time_s == 0.0
