"""Markdown renderings of the report's tables (pandas ``to_markdown``, i.e. tabulate)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from taec.params import Params
from taec.report.figures import METHOD_LABELS
from taec.report.provenance import NOT_RECORDED
from taec.report.provenance import label as provenance_label

__all__ = [
    "protocol_line",
    "mean_std",
    "wall_label",
    "cpu_label",
    "budget_label",
    "budget_markdown",
    "final_markdown",
    "threshold_markdown",
    "runs_markdown",
    "provenance_markdown",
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


def cpu_label(seconds: float) -> str:
    """``"2.31 CPU-h"`` from a CPU-hour up, else ``"4.2 CPU-min"``; ``"not recorded"``
    for NaN (runs made before CPU time was recorded)."""
    if math.isnan(seconds):
        return "not recorded"
    return f"{seconds / 3600:.2f} CPU-h" if seconds >= 3600 else f"{seconds / 60:.1f} CPU-min"


def budget_label(budget: float, unit: str) -> str:
    """``"2.5k"`` for iterations, ``"100k steps"`` for env steps, ``"4 h"`` / ``"90 s"``
    for wall time, ``"4 CPU-h"`` / ``"90 CPU-s"`` for CPU time."""
    if unit in ("iteration", "env_steps"):
        label = f"{budget / 1000:g}k" if budget >= 1000 else f"{budget:g}"
        return label if unit == "iteration" else f"{label} steps"
    cpu = "CPU-" if unit == "cpu_time_s" else ""
    return f"{budget / 3600:g} {cpu}h" if budget >= 3600 else f"{budget:g} {cpu}s"


def _interval(row: pd.Series) -> tuple[float, float] | None:
    """The row's Wilson interval of the success rate, when the table carries one."""
    if "success_lo" not in row:
        return None
    return float(row["success_lo"]), float(row["success_hi"])


def _row_label(row: pd.Series, flags: dict[str, str] | None = None) -> str:
    """The cell's name in a table, followed by its flag in ``flags`` (cell -> mark)."""
    flag = (flags or {}).get(str(row["cell"]), "")
    if row["kind"] == "ablation":
        name = str(row["cell"])
    else:
        name = f"{row['scenario']} / {METHOD_LABELS.get(row['method'], row['method'])}"
    return f"{name} {flag}" if flag else name


def budget_markdown(
    table: pd.DataFrame,
    final: pd.DataFrame,
    unit: str,
    expected_seeds: dict[str, int],
    flags: dict[str, str] | None = None,
) -> str:
    """Success and completion at each budget (columns) per cell (rows), plus ``final``.

    Args:
        table: :func:`taec.report.tables.budget_table` rows.
        final: :func:`taec.report.tables.final_table` rows of the same cells.
        unit: ``iteration``, ``wall_time_s``, ``cpu_time_s`` or ``env_steps``, for the
            column labels. A cell none of whose seeds records ``unit`` (CPU time, before
            it was recorded) reads "not recorded" at every budget.
        expected_seeds: cell name -> seeds it should have.
        flags: cell name -> a mark after its row label (e.g.
            :func:`taec.report.provenance.sharing_flags` on a wall-time table).
    """
    out: dict[str, dict[str, str]] = {}
    for _, r in table.iterrows():
        cells = out.setdefault(_row_label(r, flags), {})
        n = expected_seeds[r["cell"]]
        cells[budget_label(r["budget"], unit)] = (
            "not recorded"
            if "recorded" in r and not r["recorded"]
            else mean_std(r["success_mean"], r["success_std"], r["seeds"], n, _interval(r))
            + " / "
            + mean_std(r["completion_mean"], r["completion_std"])
        )
    for _, r in final.iterrows():
        label = _row_label(r, flags)
        if not r["seeds"]:
            out[label] = {k: "no runs" for k in out.get(label, {})}
            out[label]["final"] = "no runs"
            continue
        out.setdefault(label, {})["final"] = (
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


def final_markdown(final: pd.DataFrame, flags: dict[str, str] | None = None) -> str:
    """The final figures per cell: success, completion, best, iterations, wall time (with
    the cell's mark in ``flags``, cell -> mark, e.g. who shared the machine) and CPU
    time."""
    rows = [
        {"cell": _row_label(r), "seeds": 0, "final success": "no runs"}
        if not r["seeds"]
        else {
            "cell": _row_label(r),
            "seeds": r["seeds"],
            "iterations": f"{r['final_iteration']:,}",
            "wall time": " ".join(
                filter(None, (wall_label(r["wall_time_s"]), (flags or {}).get(str(r["cell"]))))
            ),
            "CPU time": cpu_label(float(r.get("cpu_time_s", float("nan")))),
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


_RUN_COLUMNS = {
    "cell": "cell",
    "seed": "seed",
    "status": "status",
    "last_iteration": "last iteration",
    "commit": "commit",
    "dirty": "dirty",
    "code": "code",
    "torch": "torch",
    "stable_baselines3": "SB3",
    "highway_env": "highway-env",
    "cpu_model": "CPU",
    "other_runs_max": "other runs (max)",
    "other_runs_mean": "other runs (mean)",
    "cpu_time_s": "CPU time",
}


def runs_markdown(runs: pd.DataFrame) -> str:
    """Every expected run: its status and its provenance (commit, dirty tree, whether its
    code is recorded, library versions, CPU model, the other runs beside it, CPU time);
    ``"not recorded"`` where a run did not record a field, blank for missing runs."""
    rows = []
    for _, r in runs.iterrows():
        present = r["status"] != "missing"
        row = {}
        for key, name in _RUN_COLUMNS.items():
            value = r.get(key)
            if key == "cpu_time_s":
                row[name] = cpu_label(float(value)) if present else ""
            elif key in ("cell", "seed", "status"):
                row[name] = str(value)
            elif key == "last_iteration":
                row[name] = f"{int(value):,}" if present else ""
            else:
                row[name] = provenance_label(value) if present else ""
        rows.append(row)
    return pd.DataFrame(rows, columns=list(_RUN_COLUMNS.values())).to_markdown(index=False)


def _same_commit(a: str, b: str) -> bool:
    """Whether two shas, either of them short, name the same commit."""
    return a.startswith(b) or b.startswith(a)


def _distinct(rows: pd.DataFrame, column: str) -> str:
    """The distinct values of ``column`` in ``rows``, as labels, sorted and joined."""
    return ", ".join(sorted({provenance_label(v) for v in rows[column]}))


def _count_of(flags: pd.Series) -> str:
    """``"2 of 3"``: how many of the recorded (non-null) values are true."""
    known = [bool(v) for v in flags if v is not None and not pd.isna(v)]
    return f"{sum(known)} of {len(known)}" if known else "not recorded"


def provenance_markdown(provenance: pd.DataFrame, unrecorded: dict[str, str]) -> str:
    """The runs grouped by commit: how many, whether the code is recorded, dirty trees,
    library versions, CPU models and how many shared the machine; then, for each commit
    of ``unrecorded`` (commit -> reason) that a run names, its reason."""
    if provenance.empty:
        return "(no runs)"
    rows, named = [], []
    commits = provenance["commit"].fillna("not recorded")
    for commit, g in provenance.groupby(commits, sort=False):
        others = g["other_runs_max"].astype(float)
        rows.append(
            {
                "commit": commit,
                "runs": len(g),
                "code": _distinct(g, "code"),
                "dirty tree": _count_of(g["dirty"]),
                "torch / SB3 / highway-env": " / ".join(
                    _distinct(g, c) for c in ("torch", "stable_baselines3", "highway_env")
                ),
                "CPU": _distinct(g, "cpu_model"),
                "shared the machine": _count_of(others.where(others.isna(), others > 0)),
            }
        )
        named += [f"- `{c}`: {w}" for c, w in unrecorded.items() if _same_commit(str(commit), c)]
    out = pd.DataFrame(rows).to_markdown(index=False)
    if named:
        out += f"\n\n{NOT_RECORDED.capitalize()}:\n\n" + "\n".join(named)
    return out
