"""How much a trained TaEc-RL policy's action depends on the state (space_probe/README.md).

Loads SB3 models (``model.zip`` of a run or a checkpoint) and the observations of one
replay buffer (a checkpoint's ``buffer/``), takes each model's deterministic action on
``--states`` of those observations, decodes it with the run's skill VAE at the state's
own speed, and prints per model: the spread (std over states) of the action, averaged
over its d dimensions (SAC's box is [-1, 1]), and of the decoded skill's terminal lateral
offset [m] and heading [deg]; with the share of states whose skill keeps the lane
(|y| < 0.5 m, |heading| < 3 deg). A policy that plays one skill everywhere has spreads
near 0.

    PYTHONPATH=. python docs/measured/space_probe/policy_spread.py --buffer <ckpt>/buffer \\
        --vae <vae/T10_z5/model.pt> <model.zip> [<model.zip> ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from latent_box import decode_ends, keeps_lane  # beside this file

from taec.methods.sac_shared import SharedFeaturesSAC
from taec.vae.model import SkillVAE


def buffer_states(buffer: Path, n: int) -> dict[str, np.ndarray]:
    """``n`` observations spread evenly over the filled part of a saved replay buffer:
    ``bev`` ``(n, 5, H, W)`` uint8 and ``speed`` ``(n, 1)``."""
    pos, full = (int(v) for v in np.load(buffer / "_meta.npy"))
    filled = len(np.load(buffer / "rewards.npy", mmap_mode="r")) if full else pos
    idx = np.linspace(0, filled - 1, n).astype(int)
    out = {}
    for key in ("bev", "speed"):
        arr = np.load(buffer / f"observations.{key}.npy", mmap_mode="r")
        out[key] = np.asarray(arr[idx, 0])  # (n, n_envs = 1, ...) -> (n, ...)
    return out


def main() -> None:
    """Print one line per model (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path)
    ap.add_argument("--buffer", type=Path, required=True)
    ap.add_argument("--vae", type=Path, required=True, help="the VAE the models decode with")
    ap.add_argument("--states", type=int, default=2000)
    ap.add_argument("--box", type=float, default=2.0, help="methods.latent_box")
    args = ap.parse_args()
    torch.set_num_threads(1)
    obs = buffer_states(args.buffer, args.states)
    vae = SkillVAE.load(args.vae).eval()
    print(f"{args.states} states of {args.buffer}; speed mean {obs['speed'].mean():.2f}")
    for path in args.models:
        model = SharedFeaturesSAC.load(path, device="cpu")  # its optimisers: encoder_loss
        action, _ = model.predict(obs, deterministic=True)
        z = torch.as_tensor(action * args.box).float()
        end = decode_ends(vae, z, torch.as_tensor(obs["speed"]).reshape(-1))
        keep = keeps_lane(end)
        print(
            f"{path}: action std {action.std(0).mean():.3f};"
            f" skill end y std {end[:, 1].std():.2f} m (mean {end[:, 1].mean():+.2f}),"
            f" heading std {np.degrees(end[:, 2].std()):.1f} deg"
            f" (mean {np.degrees(end[:, 2].mean()):+.1f}); lane-keeping {keep.mean():.0%}"
        )


if __name__ == "__main__":
    main()
