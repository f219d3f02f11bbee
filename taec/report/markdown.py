"""Markdown renderings of the report's tables (pandas ``to_markdown``, i.e. tabulate)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from taec.params import Params
from taec.report.figures import METHOD_LABELS

__all__ = [
    "protocol_line",
    "mean_std",
    "wall_label",
    "budget_label",
    "budget_markdown",
    "final_markdown",
    "threshold_markdown",
]


def protocol_line(params: Params) -> str:
    """One line: how every run behind a table or figure was trained and evaluated.

    It names what makes curves of different protocols incomparable: parallel envs,
    SAC gradient steps per decision (and its ``train_freq`` / ``gradient_steps``), batch,
    the discount per 0.1-s step, α, the learning rate and its decay, PPO's rollout, the
    vehicle's top speed (the skill space's too) and the evaluation schedule.
    """
    sac, ppo, tr = params.methods.sac, params.methods.ppo, params.train
    ratio = sac.updates_per_decision(tr.n_envs)
    gamma = (
        f"γ {sac.gamma:g} per decision"
        if sac.gamma is not None
        else (f"γ {sac.gamma_step:g} per step, compounded per decision")
    )
    alpha = "α auto-tuned" if sac.ent_coef == "auto" else f"α fixed at {sac.ent_coef:g}"
    lr = f"lr {sac.lr:g}"
    if (decay := sac.lr_decay()) is not None:
        start, end, final = decay
        lr += f" then linear to {final:g} from {start:,} to {end:,} iterations"
    return (
        f"Protocol: {tr.n_envs} env{'s' * (tr.n_envs != 1)}; SAC {ratio:g} gradient"
        f" step{'s' * (ratio != 1)} per"
        f" decision (train_freq {sac.train_freq}, gradient_steps {sac.gradient_steps}),"
        f" batch {sac.batch_size}, {gamma}, {alpha}, {lr}; PPO n_steps"
        f" {ppo.n_steps} x {ppo.n_epochs} epochs; top speed {params.vehicle.speed_max_mps:g}"
        f" m/s; evaluation every {tr.eval_every:,}"
        f" iterations on {tr.eval_episodes} fixed episodes."
    )


def mean_std(
    mean: float,
    std: float,
    seeds: int | None = None,
    expected: int | None = None,
    interval: tuple[float, float] | None = None,
) -> str:
    """``"0.90 ± 0.10"``, with ``" [0.83, 0.95]"`` when an ``interval`` is given; ``"n/a"``
    for NaN; ``" (2/3 seeds)"`` appended when short."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "n/a"
    out = f"{mean:.2f} ± {std:.2f}"
    if interval is not None and not math.isnan(interval[0]):
        out += f" [{interval[0]:.2f}, {interval[1]:.2f}]"
    if seeds is not None and expected is not None and seeds < expected:
        out += f" ({seeds}/{expected} seeds)"
    return out


def wall_label(seconds: float) -> str:
    """``"2.31 h"`` from an hour up, else ``"4.2 min"``; ``"n/a"`` for NaN."""
    if math.isnan(seconds):
        return "n/a"
    return f"{seconds / 3600:.2f} h" if seconds >= 3600 else f"{seconds / 60:.1f} min"


def budget_label(budget: float, unit: str) -> str:
    """``"2.5k"`` for iterations, ``"100k steps"`` for env steps, ``"4 h"`` / ``"90 s"``
    for wall time."""
    if unit in ("iteration", "env_steps"):
        label = f"{budget / 1000:g}k" if budget >= 1000 else f"{budget:g}"
        return label if unit == "iteration" else f"{label} steps"
    return f"{budget / 3600:g} h" if budget >= 3600 else f"{budget:g} s"


def _interval(row: pd.Series) -> tuple[float, float] | None:
    """The row's Wilson interval of the success rate, when the table carries one."""
    if "success_lo" not in row:
        return None
    return float(row["success_lo"]), float(row["success_hi"])


def _row_label(row: pd.Series) -> str:
    if row["kind"] == "ablation":
        return str(row["cell"])
    return f"{row['scenario']} / {METHOD_LABELS.get(row['method'], row['method'])}"


def budget_markdown(
    table: pd.DataFrame, final: pd.DataFrame, unit: str, expected_seeds: dict[str, int]
) -> str:
    """Success and completion at each budget (columns) per cell (rows), plus ``final``.

    Args:
        table: :func:`taec.report.tables.budget_table` rows.
        final: :func:`taec.report.tables.final_table` rows of the same cells.
        unit: ``iteration``, ``wall_time_s`` or ``env_steps``, for the column labels.
        expected_seeds: cell name -> seeds it should have.
    """
    out: dict[str, dict[str, str]] = {}
    for _, r in table.iterrows():
        cells = out.setdefault(_row_label(r), {})
        n = expected_seeds[r["cell"]]
        cells[budget_label(r["budget"], unit)] = (
            mean_std(r["success_mean"], r["success_std"], r["seeds"], n, _interval(r))
            + " / "
            + mean_std(r["completion_mean"], r["completion_std"])
        )
    for _, r in final.iterrows():
        if not r["seeds"]:
            out[_row_label(r)] = {k: "no runs" for k in out.get(_row_label(r), {})}
            out[_row_label(r)]["final"] = "no runs"
            continue
        out.setdefault(_row_label(r), {})["final"] = (
            mean_std(
                r["success_mean"],
                r["success_std"],
                r["seeds"],
                expected_seeds[r["cell"]],
                _interval(r),
            )
            + " / "
            + mean_std(r["completion_mean"], r["completion_std"])
            + f" at {r['final_iteration']:,}"
        )
    frame = pd.DataFrame.from_dict(out, orient="index").fillna("n/a")
    frame.index.name = "cell"
    return frame.to_markdown()


def final_markdown(final: pd.DataFrame) -> str:
    """The final figures per cell: success, completion, best, iterations, wall time."""
    rows = [
        {"cell": _row_label(r), "seeds": 0, "final success": "no runs"}
        if not r["seeds"]
        else {
            "cell": _row_label(r),
            "seeds": r["seeds"],
            "iterations": f"{r['final_iteration']:,}",
            "wall time": wall_label(r["wall_time_s"]),
            "env steps": f"{r['env_steps']:,.0f}" if "env_steps" in r else "n/a",
            "final success": mean_std(r["success_mean"], r["success_std"], interval=_interval(r)),
            "final completion": mean_std(r["completion_mean"], r["completion_std"]),
            "best seed-mean success": "n/a"
            if math.isnan(r["best_success"])
            else f"{r['best_success']:.2f}",
        }
        for _, r in final.iterrows()
    ]
    return pd.DataFrame(rows).fillna("").to_markdown(index=False)


def threshold_markdown(table: pd.DataFrame, thresholds: Sequence[float]) -> str:
    """Iterations (and wall time) to each success threshold; "never (N it.)" if not reached."""
    out: dict[str, dict[str, str]] = {}
    for _, r in table.iterrows():
        if pd.isna(r["iteration"]):
            cell = f"never ({r['covered_iterations']:,} it.)" if r["seeds"] else "no runs"
        else:
            cell = f"{int(r['iteration']):,} it. ({wall_label(r['wall_time_s'])})"
        out.setdefault(_row_label(r), {})[f"success >= {r['threshold']:g}"] = cell
    frame = pd.DataFrame.from_dict(out, orient="index")
    frame.index.name = "cell"
    return frame[[f"success >= {t:g}" for t in thresholds]].to_markdown()
