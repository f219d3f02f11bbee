"""Why a TaEc-RL run stalls: its episodes, and its critic's values against real returns.

Reads one training checkpoint (``model.zip`` and ``buffer/`` of
``checkpoints/train/<scenario>/taec/seed<k>``) and prints:

1. the buffer's episodes by quarter of the buffer: how many there are, how many
   decisions they last, and how many end at the time limit;
2. at the first decision of the buffer's episodes, the Monte-Carlo discounted return
   (per-decision γ, the run's, which defaults to 0.99 ** 10; a time-limit end counts as
   an end), grouped by the end speed of the skill played. The skill is decoded with the
   VAE from the state's own speed;
3. at the last ``--states`` episode starts, the critic's min-Q of the policy's action,
   and of ``--actions`` random actions grouped by their skill's end speed (decoded from
   8 m/s).

A critic that agrees with the returns, and prefers the skills that did best, means the
policy is a fair answer to its data: the problem is what the data holds (exploration),
not the learning.

    PYTHONPATH=. python docs/measured/campaign-c3/probes/q_vs_returns.py \\
        --checkpoint <root>/checkpoints/train/roundabout/taec/seed0 --vae <root>/vae/T10_z5/model.pt
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "space_probe"))
from latent_box import decode_ends  # noqa: E402  (docs/measured/space_probe/)

from taec.methods.sac_shared import SharedFeaturesSAC  # noqa: E402
from taec.vae.model import SkillVAE  # noqa: E402

SPEED_BINS = ((0.0, 2.0), (2.0, 5.0), (5.0, 8.0), (8.0, 11.0))  # skill end speed [m/s]


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """Per-transition Monte-Carlo return ``(n,)``; each episode ends at its ``done``."""
    out, acc = np.zeros(len(rewards)), 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] + (0.0 if dones[i] else gamma * acc)
        out[i] = acc
    return out


def main() -> None:
    """Print the three parts of the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True)
    ap.add_argument("--vae", type=Path, required=True)
    ap.add_argument("--box", type=float, default=2.0, help="methods.latent_box")
    ap.add_argument("--gamma", type=float, default=0.99**10, help="per decision")
    ap.add_argument("--states", type=int, default=200)
    ap.add_argument("--actions", type=int, default=256)
    args = ap.parse_args()
    torch.set_num_threads(1)
    b = args.checkpoint / "buffer"
    pos, _ = (int(v) for v in np.load(b / "_meta.npy"))
    load = lambda name: np.load(b / f"{name}.npy", mmap_mode="r")[:pos, 0]  # noqa: E731
    rewards, dones, timeouts = (np.asarray(load(k)) for k in ("rewards", "dones", "timeouts"))
    speed, actions = np.asarray(load("observations.speed"))[:, 0], np.asarray(load("actions"))
    ends = np.nonzero(dones)[0]
    starts = np.r_[0, ends[:-1] + 1]
    lengths = ends - starts + 1
    print(f"{pos} decisions, {len(ends)} finished episodes, mean speed {speed.mean():.2f} m/s")
    for k, part in enumerate(np.array_split(np.arange(len(ends)), 4)):
        print(
            f"  quarter {k + 1}: {len(part)} episodes, {lengths[part].mean():.1f} decisions"
            f" each, {int(timeouts[ends[part]].sum())} at the time limit"
        )
    ret = discounted_returns(rewards, dones, args.gamma)
    vae = SkillVAE.load(args.vae).eval()
    played = decode_ends(
        vae,
        torch.as_tensor(actions[starts] * args.box).float(),
        torch.as_tensor(speed[starts]).float(),
    )
    print(f"first decisions: discounted return (γ {args.gamma:.3f}) by the skill's end speed")
    for lo, hi in SPEED_BINS:
        m = (played[:, 3] >= lo) & (played[:, 3] < hi)
        if m.any():
            mean = ret[starts][m].mean()
            print(f"  {lo:.0f}-{hi:.0f} m/s: {m.sum():5d} episodes, return {mean:+.2f}")

    model = SharedFeaturesSAC.load(args.checkpoint / "model.zip", device="cpu")
    idx = starts[-args.states :]
    bev = np.load(b / "observations.bev.npy", mmap_mode="r")
    obs = {"bev": np.asarray(bev[idx, 0]), "speed": speed[idx, None]}
    rng = np.random.default_rng(0)
    random_actions = rng.uniform(-1, 1, (args.actions, actions.shape[1])).astype(np.float32)
    with torch.no_grad():
        obs_t, _ = model.policy.obs_to_tensor(obs)

        def q(a: torch.Tensor) -> np.ndarray:
            return torch.cat(model.critic(obs_t, a), 1).min(1).values.numpy()

        pi = model.actor(obs_t, deterministic=True)
        q_pi = q(pi)
        q_rand = np.stack(
            [q(torch.as_tensor(np.repeat(a[None], len(idx), 0))) for a in random_actions], 1
        ).mean(0)
    own = decode_ends(vae, pi * args.box, 8.0)
    print(
        f"last {len(idx)} episode starts: min-Q of the policy's action {q_pi.mean():+.2f}"
        f" (its skill ends at {own[:, 3].mean():.1f} m/s, {own[:, 0].mean():.1f} m ahead);"
        f" their real return {ret[idx].mean():+.2f}"
    )
    rand_end = decode_ends(vae, torch.as_tensor(random_actions * args.box), 8.0)
    for lo, hi in SPEED_BINS:
        m = (rand_end[:, 3] >= lo) & (rand_end[:, 3] < hi)
        if m.any():
            print(
                f"  random actions ending at {lo:.0f}-{hi:.0f} m/s: {m.sum():3d},"
                f" mean min-Q {q_rand[m].mean():+.2f}, best {q_rand[m].max():+.2f}"
            )


if __name__ == "__main__":
    main()
