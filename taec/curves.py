"""Learning curves: their columns, the mean over seeds, and the "final" window.

One home for what the train stages (``data/summary/.../curve.csv``, a DVC plot) and the
aggregate report (Fig. 7, the tables, the claims) both compute, so that the per-cell plot
and the report can never average seeds, or define "final", in two different ways.

A curve is one row per evaluation, with :data:`CURVE_COLUMNS`; ``iteration`` counts
gradient steps (PPO: optimiser steps), ``wall_time_s`` is seconds since the run started,
``cpu_time_s`` the run's process CPU seconds so far (user + system, every thread; both
summed over resumed segments). Curves made before CPU time was recorded lack
``cpu_time_s``; :data:`CLOCK_COLUMNS` are what two runs of the same computation may differ
in.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = ["CURVE_COLUMNS", "CLOCK_COLUMNS", "BANDED", "seed_mean", "final_window"]

CURVE_COLUMNS = (
    "iteration",
    "wall_time_s",
    "env_steps",
    "success_rate",
    "road_completion",
    "crash_rate",
    "off_road_rate",
    "timeout_rate",
    "mean_return",
    "mean_decisions",
    "saturation",
    "discounted_return",
    "initial_value",
    "ent_coef",
    "cpu_time_s",
)
"""The columns of a run's ``curve.csv``, in order (one row per evaluation)."""

CLOCK_COLUMNS = ("wall_time_s", "cpu_time_s")
"""The curve columns that time the machine, not the computation: equal runs (the same
params and seed, a resume, another node) agree in every other column."""

BANDED = ("success_rate", "road_completion", "mean_return")
"""The columns whose spread over seeds the per-cell curve reports (``*_std``)."""


def seed_mean(
    curves: Mapping[int, pd.DataFrame],
    columns: Sequence[str] | None = None,
    std_of: Sequence[str] = BANDED,
) -> pd.DataFrame:
    """The mean over seeds, at the iterations that every seed evaluated.

    Args:
        curves: seed -> curve (one row per evaluation, an ``iteration`` column).
        columns: the columns to average; default every column of the first curve but
            ``iteration``, in its order.
        std_of: columns (among those averaged and present) that also get ``{c}_std``,
            the population std over seeds.

    Returns:
        One row per common iteration, ascending: ``iteration`` (int64), the seed mean of
        each column, then each ``{c}_std``, then ``seeds`` (how many were averaged).
        Empty (those columns, no rows) when ``curves`` is empty.
    """
    first = next(iter(curves.values()), pd.DataFrame(columns=["iteration"]))
    cols = [c for c in first.columns if c != "iteration"] if columns is None else list(columns)
    banded = [c for c in std_of if c in cols]
    if not curves:
        return pd.DataFrame(columns=["iteration", *cols, *(f"{c}_std" for c in banded), "seeds"])
    common = set.intersection(*(set(c["iteration"]) for c in curves.values()))
    its = np.array(sorted(common), dtype=np.int64)
    stacked = np.stack(
        [c.set_index("iteration").loc[its, cols].to_numpy(np.float64) for c in curves.values()]
    )  # (seeds, iterations, columns)
    out = pd.DataFrame(stacked.mean(0), columns=cols)
    out.insert(0, "iteration", its)
    std = stacked.std(0)
    for c in banded:
        out[f"{c}_std"] = std[:, cols.index(c)]
    out["seeds"] = len(curves)
    return out


def final_window(curve: pd.DataFrame, window: int, metric: str = "success_rate") -> float:
    """A run's "final" figure: the mean of ``metric`` over its last ``window`` evaluations
    (all of them when it has fewer). The report's ``report.final_window`` sets ``window``."""
    return float(curve[metric].iloc[-window:].mean())
