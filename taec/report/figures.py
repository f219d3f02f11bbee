"""The paper's learning-curve figures, regenerated: Fig. 7 (methods) and Fig. 10 (ablation).

Every curve is the seed mean at the evaluations all seeds share, with a band of ± one
population std over seeds. Against wall time, a curve's x is the seed-mean wall time at
each evaluation (in hours, or minutes when every run is under two hours).
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from taec.figures import plt, save_figure  # taec.figures selects the Agg backend
from taec.methods.registry import REGISTRY
from taec.report.runs import CellRuns

__all__ = ["plot_fig7", "plot_fig10", "METHOD_LABELS", "wall_time_unit"]

METHOD_LABELS = {name: spec.label for name, spec in REGISTRY.items()}
_COLOURS = {name: spec.colour for name, spec in REGISTRY.items()}
_SUCCESS, _COMPLETION = "success rate [share of episodes]", "road completion [share of route]"
_PANELS = (
    ("iteration", "success_rate", "iterations [gradient steps]", _SUCCESS),
    ("iteration", "road_completion", "iterations [gradient steps]", _COMPLETION),
    ("wall_time_s", "success_rate", "wall time", _SUCCESS),
    ("wall_time_s", "road_completion", "wall time", _COMPLETION),
    ("env_steps", "success_rate", "environment steps [0.1 s each]", _SUCCESS),
    ("env_steps", "road_completion", "environment steps [0.1 s each]", _COMPLETION),
)


def wall_time_unit(seconds: float) -> tuple[float, str]:
    """``(seconds per unit, unit)`` for a wall-time axis that reaches ``seconds``: minutes
    up to 3 h, hours beyond, so that ticks read as people count time."""
    return (3600.0, "h") if seconds > 3 * 3600 else (60.0, "min")


def _band(
    ax: plt.Axes, runs: CellRuns, x: str, y: str, label: str, colour: str, x_scale: float = 1.0
) -> None:
    mean = runs.mean
    if mean.empty:
        return
    xs = mean[x].to_numpy() / x_scale
    n = len(runs.curves)
    ax.plot(xs, mean[y], color=colour, lw=1.6, label=f"{label} ({n} seed{'s' * (n != 1)})")
    ax.fill_between(xs, mean[f"{y}_lo"], mean[f"{y}_hi"], color=colour, alpha=0.18, lw=0)


def plot_fig7(
    cells: Sequence[CellRuns],
    scenarios: Sequence[str],
    final: str | Path,
    ceiling: pd.DataFrame | None = None,
    protocol: str = "",
) -> None:
    """Fig. 7: one row per scenario; success and completion against iterations, wall time
    and environment steps.

    Args:
        cells: train cells; one curve per method with its band over seeds.
        scenarios: row order.
        final: the PNG path (written atomically).
        ceiling: :func:`taec.report.ceiling.load_ceiling`'s table; the careful driver's
            success and completion are drawn as dashed lines, the sighted driver's
            success as a dotted line.
        protocol: one line under the title saying how the runs were trained.
    """
    ceil = {} if ceiling is None else {r["scenario"]: r for _, r in ceiling.iterrows()}
    longest = max(
        (float(c.mean["wall_time_s"].max()) for c in cells if not c.mean.empty), default=0
    )
    per_unit, unit = wall_time_unit(longest)
    fig, axes = plt.subplots(
        len(scenarios),
        len(_PANELS),
        figsize=(4.2 * len(_PANELS), 3.4 * len(scenarios)),
        squeeze=False,
        constrained_layout=True,
    )
    for row, scenario in zip(axes, scenarios, strict=True):
        for ax, (x, y, xlabel, ylabel) in zip(row, _PANELS, strict=True):
            scale = per_unit if x == "wall_time_s" else 1.0
            if x == "wall_time_s":
                xlabel = f"{xlabel} [{unit}]"
            for runs in cells:
                if runs.spec.scenario == scenario:
                    m = runs.spec.method
                    _band(ax, runs, x, y, METHOD_LABELS.get(m, m), _COLOURS.get(m, "k"), scale)
            if scenario in ceil:
                level = ceil[scenario][
                    "careful_success" if y == "success_rate" else "careful_completion"
                ]
                ax.axhline(level, color="k", ls="--", lw=1.0, label="careful driver (ceiling)")
                sighted = float(ceil[scenario].get("sighted_success", float("nan")))
                if y == "success_rate" and not np.isnan(sighted):
                    ax.axhline(
                        sighted, color="k", ls=":", lw=1.0, label="careful on a learner's view"
                    )
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
        row[0].set_title(scenario, loc="left", fontweight="bold")
        if row[0].get_legend_handles_labels()[0]:
            row[0].legend(fontsize=7, loc="upper left")
    title = "Fig. 7: success rate and road completion (mean ± std over seeds)"
    _suptitle(fig, title, protocol)
    save_figure(fig, final)


def _suptitle(fig: plt.Figure, title: str, protocol: str) -> None:
    """``title`` over ``protocol``, the protocol wrapped to the figure's width (at about
    0.09 inch per character of the 10-pt title font) so that no line runs off the PNG."""
    width = max(40, int(fig.get_figwidth() / 0.09))
    lines = [title, *textwrap.wrap(protocol, width)] if protocol else [title]
    fig.suptitle("\n".join(lines), fontsize=10)


def plot_fig10(
    cells: Sequence[CellRuns], window: int, final: str | Path, protocol: str = ""
) -> None:
    """Fig. 10: the ablation. One panel per horizon (a curve per latent size), then a map
    over horizon x latent of the learning-curve mean (:meth:`CellRuns.learning_mean`, what
    the ablation's claims are judged on), each square also giving the final success.

    Args:
        cells: ablation cells (``spec.horizon`` and ``spec.latent`` set).
        window: evaluations averaged per seed for the final figure.
        final: the PNG path (written atomically).
    """
    horizons = sorted({c.spec.horizon or 0 for c in cells})
    latents = sorted({c.spec.latent or 0 for c in cells})
    fig, axes = plt.subplots(
        1, len(horizons) + 1, figsize=(4.4 * (len(horizons) + 1), 3.6), constrained_layout=True
    )
    grid = np.full((len(horizons), len(latents)), np.nan)
    finals = np.full_like(grid, np.nan)
    for runs in cells:
        i, j = horizons.index(runs.spec.horizon or 0), latents.index(runs.spec.latent or 0)
        _band(axes[i], runs, "iteration", "success_rate", f"z = {runs.spec.latent}", f"C{j}")
        if runs.curves:
            grid[i, j] = runs.learning_mean()
            finals[i, j] = np.mean(runs.final_per_seed(window))
    for ax, t in zip(axes, horizons, strict=False):
        ax.set_title(f"T = {t}")
        ax.set_xlabel("iterations [gradient steps]")
        ax.set_ylabel(_SUCCESS)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper left")
    ax = axes[-1]
    im = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="viridis", origin="lower")
    ax.set_xticks(range(len(latents)), [str(z) for z in latents])
    ax.set_yticks(range(len(horizons)), [str(t) for t in horizons])
    ax.set_xlabel("latent size z [dimensions]")
    ax.set_ylabel("skill horizon T [0.1-s steps]")
    ax.set_title("learning-curve mean (final), seed mean")
    for (i, j), v in np.ndenumerate(grid):
        text = "n/a" if np.isnan(v) else f"{v:.0%}\n({finals[i, j]:.0%})"
        ax.text(j, i, text, ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(im, ax=ax, shrink=0.8)
    title = "Fig. 10: ablation over skill horizon x latent size (highway, TaEc-RL)"
    _suptitle(fig, title, protocol)
    save_figure(fig, final)
