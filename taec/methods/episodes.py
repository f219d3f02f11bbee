"""Training episodes seeded by their index, so that a resumed run replays the same ones.

SB3 seeds a vectorised env once, at its first reset; later episodes then draw on the env's
own random state, which no checkpoint holds, so a resumed run used to start different
episodes from the run it replaced (issue 17). :class:`EpisodeSeeds` makes each training
episode's seed a function of (run seed, env index, episode index) alone: restoring the
episode index restores the episode.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["EpisodeSeeds", "episode_seed"]


def episode_seed(run_seed: int, env_index: int, episode: int) -> int:
    """The reset seed of training episode ``episode`` of env ``env_index`` of a run (a
    32-bit integer from NumPy's SeedSequence: independent streams, no overlaps)."""
    return int(np.random.SeedSequence([run_seed, env_index, episode]).generate_state(1)[0])


class EpisodeSeeds(gym.Wrapper):
    """Reset ``env`` with :func:`episode_seed` of the next episode index, ignoring the seed
    a caller passes (SB3 passes one at the first reset only).

    ``next_episode`` is the index the next reset uses; a resumed run sets it to the episode
    that was in progress at its checkpoint, and resets.
    """

    def __init__(self, env: gym.Env, run_seed: int, env_index: int) -> None:
        super().__init__(env)
        self.run_seed, self.env_index = int(run_seed), int(env_index)
        self.next_episode = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset with the next episode's own seed (``seed`` is ignored)."""
        k, self.next_episode = self.next_episode, self.next_episode + 1
        return self.env.reset(seed=episode_seed(self.run_seed, self.env_index, k), options=options)
