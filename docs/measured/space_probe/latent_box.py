"""What SAC's action box decodes to, for one skill VAE (space_probe/README.md).

For 20,000 actions drawn uniformly from [-1, 1]^d (z = latent_box * a, the wrapper's
map) at a start speed v0, prints: the share whose 1-s skill keeps its lane (terminal
|y| < 0.5 m and |heading| < 3 deg) and, of those, the share not slower than v0 - 0.5 m/s;
the skill that z = 0 decodes to (terminal x, y [m], heading [deg], v [m/s]); and at
10 m/s how far the skill's end moves for a step of 0.05 in the action (the latent's
smoothness), with the spread of the skills over the box.

    PYTHONPATH=. python docs/measured/space_probe/latent_box.py <model.pt> [--box 2.0]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from taec.vae.model import SkillVAE


def decode_ends(vae: SkillVAE, z: torch.Tensor, v0: float | torch.Tensor) -> np.ndarray:
    """Terminal ego-frame states ``(n, 4)`` (x, y [m], heading [rad], v [m/s]) of ``z``
    ``(n, d)`` from start speed ``v0`` [m/s]: one for all, or ``(n,)``."""
    speed = torch.full((z.shape[0],), v0) if isinstance(v0, float) else v0.float()
    with torch.no_grad():
        _, states = vae.decode(z, speed)
    return states[:, -1].numpy().astype(np.float64)


def keeps_lane(end: np.ndarray) -> np.ndarray:
    """Which skills ``(n,)`` of terminal states ``end`` ``(n, 4)`` keep their lane:
    |y| < 0.5 m and |heading| < 3 deg."""
    return (np.abs(end[:, 1]) < 0.5) & (np.abs(np.degrees(end[:, 2])) < 3.0)


def main() -> None:
    """Print the table of the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", help="a skill VAE's model.pt")
    ap.add_argument("--box", type=float, default=2.0, help="methods.latent_box")
    args = ap.parse_args()
    torch.set_num_threads(1)
    vae = SkillVAE.load(args.model).eval()
    d, n = vae.config.latent_dim, 20_000
    gen = torch.Generator().manual_seed(0)
    for v0 in (5.0, 8.0, 10.0):
        a = torch.rand(n, d, generator=gen) * 2 - 1
        end = decode_ends(vae, a * args.box, v0)
        zero = decode_ends(vae, torch.zeros(1, d), v0)[0]
        keep = keeps_lane(end)
        fast = keep & (end[:, 3] > v0 - 0.5)
        print(
            f"v0 {v0:4.1f} m/s: lane-keeping {keep.mean():5.1%}, not slower {fast.mean():5.1%};"
            f" z = 0 -> x {zero[0]:.2f} y {zero[1]:+.2f} h {np.degrees(zero[2]):+.1f}"
            f" v {zero[3]:.2f}"
        )
    a = torch.rand(n, d, generator=gen) * 2 - 1
    step = torch.randn(n, d, generator=gen)
    b = (a + 0.05 * step / step.norm(dim=1, keepdim=True)).clamp(-1, 1)
    ea, eb = decode_ends(vae, a * args.box, 10.0), decode_ends(vae, b * args.box, 10.0)
    dy, dh = np.abs(ea[:, 1] - eb[:, 1]), np.degrees(np.abs(ea[:, 2] - eb[:, 2]))
    print(
        f"step 0.05 at 10 m/s: |dy| median {np.median(dy):.3f} m, |dh| median"
        f" {np.median(dh):.2f} deg; spread: y std {ea[:, 1].std():.2f} m, heading std"
        f" {np.degrees(ea[:, 2].std()):.1f} deg, v std {ea[:, 3].std():.2f} m/s"
    )


if __name__ == "__main__":
    main()
