"""Decoded skills of a trained model, replayed in stock highway-env (issue 14).

    python docs/measured/diversity/replay_check.py [data/vae/T10_z5/model.pt]

For 60 latents (uniform over the RL's box [-2, 2]^5, seed 0) at each v0 in {2, 5, 8, 12}
m/s, the decoder's T controls drive the ego of a traffic-free highway-v0
(ContinuousAction, 10 Hz) from speed v0; its states, in the frame of its first state,
are compared with the decoded states. Prints the largest position, heading and speed
differences.
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from taec.vae.model import SkillVAE
from taec.vae.replay import replay_in_highway_env


def main(path: str) -> None:
    """Print the replay errors per v0 and overall."""
    model = SkillVAE.load(path).eval()
    bike = model.config.bicycle
    rng = np.random.default_rng(0)
    worst = np.zeros(3)
    for v0 in (2.0, 5.0, 8.0, 12.0):
        z = rng.uniform(-2.0, 2.0, size=(60, model.config.latent_dim))
        u, s = model.decode(torch.as_tensor(z, dtype=torch.float32), torch.full((60,), v0))
        u, s = u.double().numpy(), s.double().numpy()
        err = np.zeros(3)
        for k in range(60):
            g = replay_in_highway_env(u[k], v0, bike)
            e = np.abs(g - s[k])
            err = np.maximum(err, [np.hypot(e[:, 0], e[:, 1]).max(), e[:, 2].max(), e[:, 3].max()])
        worst = np.maximum(worst, err)
        print(
            f"v0 = {v0:4.1f} m/s: max |dxy| {err[0]:.2e} m, |dheading| {err[1]:.2e} rad,"
            f" |dv| {err[2]:.2e} m/s over 60 skills"
        )
    print(
        f"all: max |dxy| {worst[0]:.2e} m, |dheading| {worst[1]:.2e} rad, |dv| {worst[2]:.2e} m/s"
    )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "data/vae/T10_z5/model.pt")
