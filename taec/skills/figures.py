"""Figures of the skill library, after the paper's Fig. 3, and of its diversity (PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm

from taec.figures import plt, save_figure, subsample
from taec.skills.library import WindowOccupancy
from taec.skills.library_kernels import histogram2d

__all__ = [
    "plot_path_fan",
    "plot_speed_fan",
    "plot_endpoint_occupancy",
    "plot_diversity",
]


def _lines(
    ax: plt.Axes, xs: np.ndarray, ys: np.ndarray, colour: np.ndarray, vmax: float
) -> LineCollection:
    """Evenly spaced rows (:func:`subsample`) of ``xs``, ``ys`` ``(n, k)`` as lines coloured by
    ``colour (n,)``; float32 rows (raw states as stored) are drawn as float64."""
    idx = subsample(xs.shape[0])
    segs = np.stack([xs[idx], ys[idx]], axis=-1).astype(np.float64, copy=False)
    lc = LineCollection(list(segs), cmap="viridis", linewidths=0.4, alpha=0.5)
    lc.set_array(colour[idx].astype(np.float64, copy=False))
    lc.set_clim(0.0, vmax)
    ax.add_collection(lc)
    ax.autoscale()
    return lc


def plot_path_fan(
    raw_xy: tuple[np.ndarray, np.ndarray, np.ndarray],
    skill_xy: tuple[np.ndarray, np.ndarray, np.ndarray],
    v_max: float,
    horizon: int,
    final: str | Path,
) -> None:
    """Fig. 3a: raw trajectories and the library's skills in the ego frame.

    Args:
        raw_xy: ``(x, y, v0)`` with x, y ``(n, N + 1)`` [m] and v0 ``(n,)`` [m/s].
        skill_xy: the same for the kept skills, ``(k, T + 1)``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for ax, (x, y, v0), title in zip(
        axes,
        (raw_xy, skill_xy),
        ("raw trajectories (lattice paths)", f"skills, T = {horizon}"),
        strict=True,
    ):
        lc = _lines(ax, x, y, v0, v_max)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x, forward [m]")
        ax.set_ylabel("y, left [m]")
        ax.set_title(f"{title}: {len(subsample(len(x)))} of {len(x)} shown")
        ax.grid(alpha=0.3)
    fig.colorbar(lc, ax=axes, label="initial speed [m/s]", shrink=0.8)
    save_figure(fig, final)


def plot_speed_fan(
    raw_tv: tuple[np.ndarray, np.ndarray],
    skill_tv: tuple[np.ndarray, np.ndarray],
    v_max: float,
    horizon: int,
    final: str | Path,
) -> None:
    """Fig. 3b: speed profiles v(t) of raw trajectories and of skills.

    Args:
        raw_tv: ``(t (N + 1,), v (n, N + 1))`` in s and m/s.
        skill_tv: ``(t (T + 1,), v (k, T + 1))``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, (t, v), title in zip(
        axes, (raw_tv, skill_tv), ("raw speed profiles", f"skills, T = {horizon}"), strict=True
    ):
        tt = np.broadcast_to(t, v.shape)
        _lines(ax, tt, v, v[:, 0], v_max)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("v [m/s]")
        ax.set_ylim(-0.5, v_max + 0.5)
        ax.set_title(f"{title}: {len(subsample(len(v)))} of {len(v)} shown")
        ax.grid(alpha=0.3)
    save_figure(fig, final)


def plot_endpoint_occupancy(
    before: WindowOccupancy,
    after: np.ndarray,
    horizon: int,
    final: str | Path,
) -> None:
    """Fig. 3c: grid occupancy of skill end points (x_T, y_T), before and after filtering.

    Args:
        before: the occupancy of all windows (:func:`taec.skills.library.build_library`),
            on the lookup table's own x and y cells.
        after: ``(k, 2)`` end points [m] of the kept skills, counted on the same cells.
    """
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharex=True, sharey=True)
    bx, by = before.edges_x, before.edges_y
    x, y = (np.ascontiguousarray(after[:, j], dtype=np.float64) for j in (0, 1))
    kept = histogram2d(x, y, bx, by)  # np.histogram2d(x, y, bins=(bx, by))[0]
    for ax, counts, title in zip(
        axes,
        (before.counts, kept),
        (f"all windows ({before.windows})", f"kept skills ({len(after)})"),
        strict=True,
    ):
        # what ax.hist2d(x, y, bins=(bx, by), cmin=1, ...) draws, from the counts
        h = counts.copy()
        h[h < 1] = None
        im = ax.pcolormesh(bx, by, h.T, cmap="magma", norm=LogNorm())
        ax.set_title(f"T = {horizon} end points, {title}")
        ax.set_xlabel("x_T [m]")
        ax.set_ylabel("y_T [m]")
        fig.colorbar(im, ax=ax, label="skills per cell")
    save_figure(fig, final)


def plot_diversity(
    rows: list[dict[str, Any]],
    sets: dict[float, dict[str, np.ndarray]],
    horizon: int,
    final: str | Path,
) -> None:
    """Fig. 3-style diversity panels, one per v0: end heading [deg] against end lateral
    offset [m] of the reference set, the library and (when ``sets`` hold it) the decoder.

    ``rows`` and ``sets`` are :func:`taec.skills.diversity.diversity_rows`' output.
    """
    fig, axes = plt.subplots(1, len(sets), figsize=(4.2 * len(sets), 4.2), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, row, (v0, s) in zip(axes, rows, sets.items(), strict=True):
        title = f"v0 = {v0:g} m/s: library {row['library_covers_reference']:.0%}"
        layers = [("reference", "0.8", 4, 1.0, f"reference ({row['reference']})")]
        if "decoder" in s:
            layers.append(("decoder", "tab:red", 2, 0.3, f"decoder ({row['decoder_samples']})"))
            title += f", decoder {row['decoder_covers_reference']:.0%}"
        layers.append(("library", "tab:blue", 3, 0.6, f"library ({row['library_skills']})"))
        for name, colour, size, alpha, label in layers:
            pts = s[name]
            idx = subsample(pts.shape[0], 6000)
            ax.scatter(
                pts[idx, 1],
                np.rad2deg(pts[idx, 2]),
                s=size,
                c=colour,
                alpha=alpha,
                lw=0,
                label=label,
                rasterized=True,
            )
        ax.set_title(title + " of the reference", fontsize=8)
        ax.set_xlabel("end lateral offset y [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, markerscale=3, loc="upper left")
    axes[0].set_ylabel("end heading [deg]")
    fig.suptitle(
        f"Skill diversity, T = {horizon}: end states against the smooth feasible manoeuvres",
        fontsize=10,
    )
    save_figure(fig, final)
