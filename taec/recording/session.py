"""The recordings of one training run: what to record, under which names.

* **Evaluation episodes**: every one, with the BEV every ``bev_every_steps`` steps;
  named ``eval-it{iteration}-seed{episode seed}``.
* **Scripted previews** (the ``scenario`` stage): ``preview-seed{seed}``, with the BEV.
* **Training episodes**: every ``train_every_episodes``-th, lightweight (no BEV); named
  ``train-it{iteration}-ep{n}``, n counting the run's training episodes. A resumed run
  replays the episode in progress at its checkpoint under the same name
  (:meth:`RunRecordings.resume_train_episode`), so names never repeat.

Files go to ``directory`` as they are made; the index is rewritten at every checkpoint,
so a resumed run keeps what was recorded up to its checkpoint and records the rest again.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from taec.params import RecordingParams
from taec.recording.episode import EpisodeRecorder
from taec.recording.writer import RecordingWriter

__all__ = ["RunRecordings"]


class RunRecordings:
    """Recorders for a run's training and evaluation envs, writing into one directory.

    Args:
        directory: where the files and ``index.parquet`` go while the run trains.
        params: the ``recording`` section.
        meta: metadata of every episode (scenario, method, seed, params hash).
        resume_iteration: the checkpoint's iteration when resuming, else None.
    """

    def __init__(
        self,
        directory: str | Path,
        params: RecordingParams,
        meta: dict[str, Any],
        resume_iteration: int | None = None,
    ) -> None:
        self.params, self.meta = params, dict(meta)
        self.writer = RecordingWriter(directory, params.formats, resume_iteration)
        self.iteration: Callable[[], int] = lambda: 0
        done = [r["episode_index"] for r in self.writer.rows if r["kind"] == "train"]
        self._train_episodes = max(done) + 1 if done else 0
        self._eval_episodes: dict[int, int] = {}
        self._replay_iteration: int | None = None
        self.last_train_episode: tuple[int, int] | None = None
        """``(episode index, iteration)`` of the training episode started last."""

    def resume_train_episode(self, episode: int, iteration: int | None = None) -> None:
        """Make the next training episode number ``episode``; with ``iteration``, named as
        started there: a resumed run replays the episode its checkpoint was in, under the
        same name. Without it, the episode takes the iteration it starts at."""
        self._train_episodes = int(episode)
        self._replay_iteration = None if iteration is None else int(iteration)

    def bind(self, iteration: Callable[[], int]) -> None:
        """Where the current iteration (gradient steps so far) comes from."""
        self.iteration = iteration

    def _train_context(self, seed: int | None) -> dict[str, Any]:
        every = self.params.train_every_episodes
        n, self._train_episodes = self._train_episodes, self._train_episodes + 1
        it = self.iteration() if self._replay_iteration is None else self._replay_iteration
        self._replay_iteration = None
        self.last_train_episode = (n, it)
        return {
            "record": every > 0 and n % every == 0,
            "bev": False,
            "kind": "train",
            "iteration": it,
            "episode_index": n,
            "episode_id": f"train-it{it:07d}-ep{n:06d}",
        }

    def _eval_context(self, seed: int | None) -> dict[str, Any]:
        it = self.iteration()
        n = self._eval_episodes[it] = self._eval_episodes.get(it, -1) + 1
        return {
            "record": True,
            "episode_index": n,
            "bev": True,
            "kind": "eval",
            "iteration": it,
            "episode_id": f"eval-it{it:07d}-seed{-1 if seed is None else seed}",
        }

    def _preview_context(self, seed: int | None) -> dict[str, Any]:
        return {
            "record": True,
            "bev": True,
            "kind": "preview",
            "iteration": 0,
            "episode_index": -1 if seed is None else seed,
            "episode_id": f"preview-seed{-1 if seed is None else seed}",
        }

    def _recorder(self, env: gym.Env, context: Callable[[int | None], dict[str, Any]]) -> gym.Env:
        p = self.params  # the BEV stride matters only where the context asks for the BEV
        return EpisodeRecorder(
            env, self.writer, self.meta, context, p.bev_every_steps, p.scene_radius_m
        )

    def wrap_preview(self, env: gym.Env) -> gym.Env:
        """``env`` (a ScenarioEnv) recording scripted preview episodes, with the BEV."""
        return self._recorder(env, self._preview_context)

    def wrap_train(self, env: gym.Env) -> gym.Env:
        """``env`` (a ScenarioEnv) recording training episodes."""
        return self._recorder(env, self._train_context)

    def wrap_eval(self, env: gym.Env) -> gym.Env:
        """``env`` (a ScenarioEnv) recording every evaluation episode, with the BEV."""
        return self._recorder(env, self._eval_context)

    def files(self, inline_limit_bytes: int) -> dict[str, bytes | Path]:
        """Every file, index included, keyed ``"recordings/<name>"``.

        The values are the files' bytes when they total at most ``inline_limit_bytes``:
        they then travel with the run's result and need no shared storage. Otherwise
        they are the files' paths, and whoever collects the result must see this
        machine's storage (one machine, or a filesystem the cluster shares): a run's
        recordings can be GBs, too much to pass through Ray's object store.
        """
        self.writer.flush_index()
        d = self.writer.directory
        paths = [p for p in sorted(d.iterdir()) if p.is_file()]
        inline = sum(p.stat().st_size for p in paths) <= inline_limit_bytes
        return {f"recordings/{p.name}": p.read_bytes() if inline else p for p in paths}
