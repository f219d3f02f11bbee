"""The report's tables: success and completion at budgets, final figures, thresholds.

All are long-format DataFrames with one row per cell (and budget or threshold), mean and
population std over the seeds that have a value. A seed has a value at a budget only if
its curve reaches the budget: the policy's figures are those of its last evaluation at or
before the budget. A budget beyond where a seed's run ended gives no value for that seed
(``seeds`` counts those that have one) rather than a stale or extrapolated one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from taec.report.runs import CellRuns

__all__ = [
    "value_at_budget",
    "budget_table",
    "final_table",
    "threshold_table",
]

_METRICS = ("success_rate", "road_completion")


def _cell_columns(runs: CellRuns) -> dict[str, Any]:
    s = runs.spec
    return {"kind": s.kind, "cell": s.name, "scenario": s.scenario, "method": s.method}


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    if not values:
        return float("nan"), float("nan")
    v = np.asarray(values, dtype=np.float64)
    return float(v.mean()), float(v.std())


def value_at_budget(curve: pd.DataFrame, x: str, budget: float) -> dict[str, float] | None:
    """The success rate and road completion of ``curve`` at ``budget`` of column ``x``.

    Args:
        curve: one seed's evaluations (``iteration``, ``wall_time_s``, metrics).
        x: ``iteration`` (gradient steps) or ``wall_time_s`` [s].
        budget: in the unit of ``x``.

    Returns:
        ``{success_rate, road_completion}`` of the last evaluation with ``x <= budget``,
        or ``None`` when the run ended before ``budget``.
    """
    if curve[x].iloc[-1] < budget:
        return None
    row = curve[curve[x] <= budget].iloc[-1]
    return {m: float(row[m]) for m in _METRICS}


def budget_table(cells: Sequence[CellRuns], x: str, budgets: Sequence[float]) -> pd.DataFrame:
    """Mean and std over seeds at every budget of ``x`` (``iteration`` or ``wall_time_s``).

    Returns:
        Rows ``kind, cell, scenario, method, budget, success_mean, success_std,
        completion_mean, completion_std, seeds`` (seeds with a value at that budget).
    """
    rows = []
    for runs in cells:
        for b in budgets:
            vals = [v for c in runs.curves.values() if (v := value_at_budget(c, x, b))]
            sm, ss = _mean_std([v["success_rate"] for v in vals])
            cm, cs = _mean_std([v["road_completion"] for v in vals])
            rows.append(
                {
                    **_cell_columns(runs),
                    "budget": b,
                    "success_mean": sm,
                    "success_std": ss,
                    "completion_mean": cm,
                    "completion_std": cs,
                    "seeds": len(vals),
                }
            )
    return pd.DataFrame(rows)


def final_table(cells: Sequence[CellRuns], window: int) -> pd.DataFrame:
    """Final figures per cell: each seed's mean over its last ``window`` evaluations.

    Returns:
        Rows ``kind, cell, scenario, method, final_iteration`` (the last iteration all
        seeds reached), ``wall_time_s`` (seed-mean wall time of the whole run [s]),
        ``success_mean, success_std, completion_mean, completion_std``,
        ``best_success`` (the best evaluation of the seed-mean curve), ``seeds``.
    """
    rows = []
    for runs in cells:
        sm, ss = _mean_std(runs.final_per_seed(window, "success_rate"))
        cm, cs = _mean_std(runs.final_per_seed(window, "road_completion"))
        mean = runs.mean
        rows.append(
            {
                **_cell_columns(runs),
                "final_iteration": runs.covered_iterations,
                "wall_time_s": _mean_std(
                    [float(c["wall_time_s"].iloc[-1]) for c in runs.curves.values()]
                )[0],
                "success_mean": sm,
                "success_std": ss,
                "completion_mean": cm,
                "completion_std": cs,
                "best_success": float(mean["success_rate"].max()) if len(mean) else float("nan"),
                "seeds": len(runs.curves),
            }
        )
    return pd.DataFrame(rows)


def threshold_table(cells: Sequence[CellRuns], thresholds: Sequence[float]) -> pd.DataFrame:
    """Iterations to the first evaluation whose seed-mean success reaches each threshold.

    Returns:
        Rows ``kind, cell, scenario, method, threshold, iteration`` (``<NA>``: never
        reached), ``wall_time_s`` (seed-mean wall time at that evaluation [s], NaN if
        never), ``covered_iterations`` (how far every seed ran), ``seeds``.
    """
    rows = []
    for runs in cells:
        for t in thresholds:
            hit = runs.first_reaching(t)
            rows.append(
                {
                    **_cell_columns(runs),
                    "threshold": t,
                    "iteration": pd.NA if hit is None else int(hit["iteration"]),
                    "wall_time_s": float("nan") if hit is None else float(hit["wall_time_s"]),
                    "covered_iterations": runs.covered_iterations,
                    "seeds": len(runs.curves),
                }
            )
    out = pd.DataFrame(rows)
    if len(out):
        out["iteration"] = out["iteration"].astype("Int64")
    return out
