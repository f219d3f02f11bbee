"""The report's tables: success and completion at budgets, final figures, thresholds.

All are long-format DataFrames with one row per cell (and budget or threshold), mean and
population std over the seeds that have a value. A seed has a value at a budget only if
its curve reaches the budget: the policy's figures are those of its last evaluation at or
before the budget. A budget beyond where a seed's run ended gives no value for that seed
(``seeds`` counts those that have one) rather than a stale or extrapolated one.

Success rates also carry a 95 % Wilson score interval (``success_lo``, ``success_hi``) of
the binomial rate pooled over the evaluation episodes behind them: ``seeds x episodes``
at a budget, ``seeds x window x episodes`` for the final figures. It says how much of a
gap between two cells evaluation noise alone could make; the seed std says how much the
seeds differ.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from taec.report.runs import CellRuns

__all__ = [
    "wilson_interval",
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


def wilson_interval(successes: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate ``successes / n`` (95 % at z = 1.96).

    Returns ``(lo, hi)`` in [0, 1]; ``(nan, nan)`` when ``n`` is 0. Written out because it
    is four lines and the only statistic the report needs (no statsmodels dependency).
    """
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def _wilson_of_rates(rates: Sequence[float], episodes_each: int) -> tuple[float, float]:
    """Wilson interval of the rates pooled: each rate is over ``episodes_each`` episodes."""
    n = len(rates) * episodes_each
    return wilson_interval(float(np.round(np.sum(rates) * episodes_each)), n)


def value_at_budget(curve: pd.DataFrame, x: str, budget: float) -> dict[str, float] | None:
    """The success rate and road completion of ``curve`` at ``budget`` of column ``x``.

    Args:
        curve: one seed's evaluations (``iteration``, ``wall_time_s``, metrics).
        x: ``iteration`` (gradient steps), ``wall_time_s`` [s], ``cpu_time_s`` [CPU s]
            or ``env_steps``.
        budget: in the unit of ``x``.

    Returns:
        ``{success_rate, road_completion}`` of the last evaluation with ``x <= budget``,
        or ``None`` when the run ended before ``budget`` or its curve does not record
        ``x`` (no such column, or NaN at its last evaluation).
    """
    if x not in curve.columns or pd.isna(curve[x].iloc[-1]) or curve[x].iloc[-1] < budget:
        return None
    row = curve[curve[x] <= budget].iloc[-1]
    return {m: float(row[m]) for m in _METRICS}


def budget_table(
    cells: Sequence[CellRuns], x: str, budgets: Sequence[float], episodes: int
) -> pd.DataFrame:
    """Mean and std over seeds at every budget of ``x`` (``iteration``, ``wall_time_s``,
    ``cpu_time_s`` or ``env_steps``); each evaluation is over ``episodes`` episodes.

    Returns:
        Rows ``kind, cell, scenario, method, budget, success_mean, success_std,
        success_lo, success_hi`` (Wilson, module docstring), ``completion_mean,
        completion_std, seeds`` (seeds with a value at that budget), ``recorded`` (seeds
        whose curve records ``x``: curves made before CPU time was recorded lack it).
    """
    rows = []
    for runs in cells:
        recorded = sum(x in c.columns and not pd.isna(c[x].iloc[-1]) for c in runs.curves.values())
        for b in budgets:
            vals = [v for c in runs.curves.values() if (v := value_at_budget(c, x, b))]
            rates = [v["success_rate"] for v in vals]
            sm, ss = _mean_std(rates)
            lo, hi = _wilson_of_rates(rates, episodes)
            cm, cs = _mean_std([v["road_completion"] for v in vals])
            rows.append(
                {
                    **_cell_columns(runs),
                    "budget": b,
                    "success_mean": sm,
                    "success_std": ss,
                    "success_lo": lo,
                    "success_hi": hi,
                    "completion_mean": cm,
                    "completion_std": cs,
                    "seeds": len(vals),
                    "recorded": recorded,
                }
            )
    return pd.DataFrame(rows)


def _last_recorded(runs: CellRuns, column: str) -> list[float]:
    """Each loaded seed's last value of ``column``, for the seeds that record it."""
    last = [c[column].iloc[-1] for c in runs.curves.values() if column in c.columns]
    return [float(v) for v in last if not pd.isna(v)]


def final_table(cells: Sequence[CellRuns], window: int, episodes: int) -> pd.DataFrame:
    """Final figures per cell: each seed's mean over its last ``window`` evaluations of
    ``episodes`` episodes each.

    Returns:
        Rows ``kind, cell, scenario, method, final_iteration`` (the last iteration all
        seeds reached), ``wall_time_s`` (seed-mean wall time of the whole run [s]),
        ``env_steps`` (seed-mean simulator steps of the whole run), ``cpu_time_s``
        (seed-mean process CPU seconds of the whole run, over the seeds that record it;
        NaN when none does),
        ``success_mean, success_std, success_lo, success_hi`` (Wilson over the
        seeds x window x episodes), ``completion_mean, completion_std``,
        ``best_success`` (the best evaluation of the seed-mean curve), ``seeds``.
    """
    rows = []
    for runs in cells:
        rates = runs.final_per_seed(window, "success_rate")
        sm, ss = _mean_std(rates)
        k = min(window, min((len(c) for c in runs.curves.values()), default=0))
        lo, hi = _wilson_of_rates(rates, k * episodes)
        cm, cs = _mean_std(runs.final_per_seed(window, "road_completion"))
        mean = runs.mean
        rows.append(
            {
                **_cell_columns(runs),
                "final_iteration": runs.covered_iterations,
                "wall_time_s": _mean_std(
                    [float(c["wall_time_s"].iloc[-1]) for c in runs.curves.values()]
                )[0],
                "env_steps": _mean_std(
                    [float(c["env_steps"].iloc[-1]) for c in runs.curves.values()]
                )[0],
                "cpu_time_s": _mean_std(_last_recorded(runs, "cpu_time_s"))[0],
                "success_mean": sm,
                "success_std": ss,
                "success_lo": lo,
                "success_hi": hi,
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
