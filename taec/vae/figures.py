"""Figures of a trained skill VAE: reconstructions, and the paper's Fig. 9 latent map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from taec.figures import plt, save_figure
from taec.vae.model import SkillVAE

__all__ = ["plot_reconstructions", "plot_latent_map"]


@torch.no_grad()
def plot_reconstructions(
    model: SkillVAE, states: torch.Tensor, final: str | Path, n: int = 16
) -> None:
    """Originals (black) and mean-z reconstructions (red) of ``n`` skills ``(N, T + 1, 4)``.

    Skills are chosen evenly across the set sorted by initial speed, so slow and fast
    ones both appear.
    """
    order = torch.argsort(states[:, 0, 3])
    pick = order[torch.linspace(0, len(order) - 1, n).long()]
    x = states[pick]
    rec = model(x.to(next(model.parameters()).device), sample=False)["recon"].cpu()
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows))
    for ax, o, r in zip(axes.ravel(), x, rec, strict=False):
        err = torch.linalg.norm(o[1:, :2] - r[1:, :2], dim=-1)
        ax.plot(o[:, 0], o[:, 1], "k.-", lw=1.2, ms=3, label="library")
        ax.plot(r[:, 0], r[:, 1], "r.--", lw=1.0, ms=3, label="decoded")
        ax.set_title(f"v0 {o[0, 3]:.1f} m/s, ADE {err.mean():.2f} m", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=7)
        ax.set_ylabel("y [m]", fontsize=7)
        ax.grid(alpha=0.3)
    axes.ravel()[0].legend(fontsize=7)
    c = model.config
    fig.suptitle(f"validation reconstructions, T = {c.horizon}, z = {c.latent_dim} (x, y in m)")
    fig.tight_layout()
    save_figure(fig, final)


@torch.no_grad()
def plot_latent_map(model: SkillVAE, final: str | Path, seed: int = 0, samples: int = 2000) -> None:
    """Fig. 9: decoded end points of z ~ N(0, I) (its tanh for a squashing model),
    coloured by latent coordinates.

    Rows: the first (up to) three latent coordinates; columns: three initial speeds.
    """
    c = model.config
    v_max = c.bicycle.speed_max_mps
    speeds = [0.2 * v_max, 0.5 * v_max, 0.85 * v_max]
    dims = list(range(min(3, c.latent_dim)))
    g = torch.Generator().manual_seed(seed)
    z = model.decoder_latent(torch.randn(samples, c.latent_dim, generator=g))
    fig, axes = plt.subplots(
        len(dims), len(speeds), figsize=(4.2 * len(speeds), 3.4 * len(dims)), squeeze=False
    )
    for j, v0 in enumerate(speeds):
        _, states = model.decode(z, torch.full((samples,), v0))
        end = states[:, -1, :2].cpu().numpy()
        for i, d in enumerate(dims):
            ax = axes[i, j]
            sc = ax.scatter(
                end[:, 0], end[:, 1], c=z[:, d].numpy(), cmap="coolwarm", s=4, vmin=-2.5, vmax=2.5
            )
            ax.set_title(f"v0 = {v0:.1f} m/s, colour = z[{d}]", fontsize=9)
            ax.set_xlabel("x_T [m]")
            ax.set_ylabel("y_T [m]")
            ax.grid(alpha=0.3)
            fig.colorbar(sc, ax=ax)
    prior = "tanh(z), z ~ N(0, I)" if c.squash else "z ~ N(0, I)"
    fig.suptitle(f"decoded end points of {prior}, T = {c.horizon}, z = {c.latent_dim}")
    fig.tight_layout()
    save_figure(fig, final)
