"""Build ``data/report/``: every run turned into the paper's tables, figures and claims.

Layout of the output directory:

* ``REPORT.md``: run status, the claims side by side with the paper, the tables, the
  figures;
* ``tables/``: ``final``, ``at_iterations``, ``at_wall_time``, ``at_cpu_time``,
  ``at_env_steps``, ``to_threshold``, ``claims``, ``ceiling``, ``runs``, ``vae``,
  ``library`` as CSV, and the first nine and ``runs`` as Markdown (``ceiling``: the careful
  reference driver and the follower per scenario; ``runs``: every run's status and
  provenance, :mod:`taec.report.provenance`; a wall-time table flags the cells whose runs
  shared the machine). Every Markdown table and figure of runs states its protocol
  (:func:`taec.report.markdown.protocol_line`); success rates carry a 95 % Wilson
  interval of their evaluation episodes;
* ``figures/``: ``fig7_curves.png``, ``fig10_ablation.png``, and copies of the library's
  Fig. 3 and the main VAE's Fig. 9;
* ``plots/{scenario}/{method}.csv`` and ``plots/ablation/T{T}_z{z}.csv``: seed-mean
  curves with ``*_lo`` / ``*_hi`` bands, read by the top-level ``plots:`` of dvc.yaml;
* ``summary.json``: the headline numbers as DVC metrics (no wall times, so equal params
  and seeds give equal metrics; wall times are in ``tables/``).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import pandas as pd

from taec.io import write_csv, write_json
from taec.layout import DataLayout
from taec.params import Params
from taec.report.ceiling import load_ceiling
from taec.report.claims import CONVERGED_ITERATIONS, VERDICTS, check_claims
from taec.report.figures import plot_fig7, plot_fig10
from taec.report.markdown import (
    budget_markdown,
    final_markdown,
    protocol_line,
    provenance_markdown,
    runs_markdown,
    threshold_markdown,
)
from taec.report.provenance import (
    COLUMNS,
    load_unrecorded,
    run_provenance,
    sharing_flags,
    sharing_note,
)
from taec.report.runs import CellRuns, expected_cells, load_cell
from taec.report.tables import budget_table, final_table, threshold_table

__all__ = ["build_report"]

_PLOT_COLUMNS = [
    "iteration",
    "wall_time_s",
    "env_steps",
    "success_rate",
    "success_rate_lo",
    "success_rate_hi",
    "road_completion",
    "road_completion_lo",
    "road_completion_hi",
    "seeds",
]


def _plain(value: Any) -> Any:
    """JSON-friendly: NaN / NA -> None, numpy scalars -> Python, floats rounded."""
    if value is None or value is pd.NA:
        return None
    if hasattr(value, "item"):  # numpy scalar
        value = value.item()
    if isinstance(value, float):
        return None if math.isnan(value) else round(value, 4)
    return value


def _stage_metrics(data: Path, params: Params) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """The VAE and library metrics tables, and the names of absent files."""
    missing, vae_rows, lib_rows = [], [], []
    layout = DataLayout(data)
    for t in params.library.horizons:
        path = layout.library(t) / "metrics.json"
        if path.is_file():
            m = json.loads(path.read_text())
            lib_rows.append({"horizon": t, "kept": m.get("kept"), "sliced": m.get("sliced")})
        else:
            missing.append(f"library T{t}: {path} missing")
        for z in params.vae.latent_dims:
            path = layout.vae(t, z) / "metrics.json"
            if not path.is_file():
                missing.append(f"vae T{t}_z{z}: {path} missing")
                continue
            m = json.loads(path.read_text())
            vae_rows.append(
                {
                    "model": f"T{t}_z{z}",
                    "val_ade_m": m["val_ade_m"],
                    "val_fde_m": m["val_fde_m"],
                    "val_heading_err_rad": m["val_heading_err_rad"],
                    "val_speed_err_mps": m["val_speed_err_mps"],
                    # absent from models made before taec.vae.box_fit
                    "library_in_box": m.get("box_fit", {}).get("library_in_box"),
                    "clipped_ade_m": m.get("box_fit", {}).get("clipped_ade_m"),
                    "epochs": m.get("epochs"),
                }
            )
    return pd.DataFrame(vae_rows), pd.DataFrame(lib_rows), missing


def stage_figures(layout: DataLayout, horizon: int, latent: int) -> dict[Path, str]:
    """The stage figures the report shows, Fig. 3 (the library of ``horizon``) and Fig. 9
    (the VAE ``horizon``, ``latent``): each source path under ``layout`` and its name in
    the report's ``figures/``."""
    lib, vae = layout.library(horizon), layout.vae(horizon, latent)
    return {
        lib / "fig3a_paths.png": "fig3a_paths.png",
        lib / "fig3b_speed.png": "fig3b_speed.png",
        lib / "fig3c_occupancy.png": "fig3c_occupancy.png",
        vae / "fig9_latent.png": "fig9_latent.png",
        vae / "fig_reconstructions.png": "fig9_reconstructions.png",
    }


def _copy_stage_figures(data: Path, params: Params, figures: Path) -> list[str]:
    """Copy :func:`stage_figures` of the main (T, z) into ``figures``; return what is absent."""
    wanted = stage_figures(DataLayout(data), params.vae.main_horizon, params.vae.main_latent_dim)
    absent = []
    for src, name in wanted.items():
        if src.is_file():
            shutil.copyfile(src, figures / name)
        else:
            absent.append(f"figure {name}: {src} missing")
    return absent


def _write_plot_data(cells: list[CellRuns], plots: Path) -> None:
    for runs in cells:
        mean = runs.mean
        if mean.empty:
            continue
        s = runs.spec
        path = (
            plots / s.scenario / f"{s.method}.csv"
            if s.kind == "train"
            else plots / "ablation" / f"{s.name}.csv"
        )
        write_csv(mean[_PLOT_COLUMNS].round(4), path)


def _runs_table(cells: list[CellRuns], provenance: pd.DataFrame) -> pd.DataFrame:
    """One row per expected run: its status, then its :func:`run_provenance` columns
    (empty for a missing run)."""
    rows = []
    for runs in cells:
        for seed in runs.spec.seeds:
            if seed in runs.missing:
                status, last = "missing", None
            else:
                last = int(runs.curves[seed]["iteration"].iloc[-1])
                status = "partial" if seed in runs.partial else "complete"
            rows.append(
                {
                    "kind": runs.spec.kind,
                    "cell": runs.spec.name,
                    "seed": seed,
                    "status": status,
                    "last_iteration": last,
                    "budget": runs.spec.iterations,
                }
            )
    out = pd.DataFrame(rows)
    if out.empty:
        return pd.DataFrame(columns=[*out.columns, *COLUMNS[3:]])
    return out.merge(provenance, on=["kind", "cell", "seed"], how="left")


def _summary(
    final: pd.DataFrame, thresholds: pd.DataFrame, claims: pd.DataFrame, runs: pd.DataFrame
) -> dict[str, Any]:
    out: dict[str, Any] = {"train": {}, "ablation": {}}
    for _, r in final.iterrows():
        entry = {
            "final_success_mean": _plain(r["success_mean"]),
            "final_success_std": _plain(r["success_std"]),
            "final_success_wilson_lo": _plain(r["success_lo"]),
            "final_success_wilson_hi": _plain(r["success_hi"]),
            "final_completion_mean": _plain(r["completion_mean"]),
            "final_completion_std": _plain(r["completion_std"]),
            "best_success": _plain(r["best_success"]),
            "final_iteration": _plain(r["final_iteration"]),
        }  # no wall time: metrics must be equal for equal params and seeds (it is in tables/)
        hits = thresholds[thresholds["cell"] == r["cell"]]
        for _, h in hits.iterrows():
            entry[f"iterations_to_{round(h['threshold'] * 100)}pct"] = _plain(h["iteration"])
        if r["kind"] == "train":
            out["train"].setdefault(r["scenario"], {})[r["method"]] = entry
        else:
            out["ablation"][r["cell"]] = entry
    counts = claims["verdict"].value_counts()
    out["claims"] = {v.replace(" ", "_"): int(counts.get(v, 0)) for v in VERDICTS}
    status = runs["status"].value_counts() if len(runs) else pd.Series(dtype=int)
    out["runs"] = {k: int(status.get(k, 0)) for k in ("complete", "partial", "missing")}
    return out


_FIGURES = (
    ("fig7_curves.png", "Fig. 7: every scenario and method against iterations and wall time"),
    ("fig10_ablation.png", "Fig. 10: the ablation over skill horizon x latent size"),
    ("fig9_latent.png", "Fig. 9: the main skill VAE's latent space"),
    ("fig9_reconstructions.png", "The main skill VAE's reconstructions"),
    ("fig3a_paths.png", "Fig. 3a: raw trajectories and the library's skills"),
    ("fig3b_speed.png", "Fig. 3b: speed profiles"),
    ("fig3c_occupancy.png", "Fig. 3c: occupancy of the skill end points"),
)


def _report_md(
    params: Params,
    sections: dict[str, str],
    problems: list[str],
    claims: pd.DataFrame,
    figures: set[str],
) -> str:
    tr, ab, rp = params.train, params.ablation, params.report
    protocol = protocol_line(params)

    def table(title: str, key: str) -> list[str]:
        return [f"## {title}", "", protocol, "", sections[key], ""]

    lines = [
        "# TaEc-RL reproduction report",
        "",
        "Generated by the `aggregate` stage from every run of this params file. Curves and",
        'figures are means over seeds with a band of ± one (population) std; "final" is',
        f"each seed's mean over its last {rp.final_window} evaluations, then mean ± std over",
        "seeds. A value at a budget is the last evaluation at or before it; a budget past",
        "the end of a run gives n/a, never an extrapolation. A success rate's [lo, hi] is the",
        "95 % Wilson interval of the rate pooled over its evaluation episodes (seeds x",
        "episodes): a gap inside it could be evaluation noise alone.",
        "",
        f"- {protocol}",
        f"- Train: scenarios {', '.join(params.scenarios.names)}; methods"
        f" {', '.join(params.methods.names)}; seeds {tr.seeds}; {tr.iterations:,} iterations"
        f" (gradient steps) per run, evaluated every {tr.eval_every:,} on {tr.eval_episodes}"
        " fixed episodes.",
        f"- Ablation: {ab.scenario}, T in {ab.horizons} x z in {ab.latent_dims}, seeds"
        f" {ab.seeds}, {ab.iterations:,} iterations.",
        "",
        "## Runs",
        "",
    ]
    if problems:
        lines += ["Missing or partial (named, not skipped):", ""]
        lines += [f"- {p}" for p in problems]
    else:
        lines.append("Every expected run is present and complete.")
    lines += [
        "",
        "Where the runs come from, by commit (every run: `tables/runs.md`). A commit's code is",
        '"recorded" when the commit is in the history of this checkout and its tree was clean',
        '("tree unknown": a campaign ledger names the commit, not the state of the tree);',
        '"code not recorded" when the commit is not (or is listed in the campaign\'s',
        "`unrecorded_commits.yaml`), so the code behind those runs cannot be checked out.",
        '"Shared the machine": runs that had other runs beside them (`timing.json`, or a',
        "campaign ledger's `workers` > 1); their wall times are longer than alone.",
        "",
        sections["provenance"],
    ]
    counts = claims["verdict"].value_counts()
    lines += [
        "",
        "## The paper's claims, side by side",
        "",
        "Verdicts: " + ", ".join(f"{int(counts.get(v, 0))} {v}" for v in VERDICTS) + "."
        f" Claims about convergence are judged only on runs of at least {CONVERGED_ITERATIONS:,}"
        ' iterations ("untested" below that).',
        "",
        claims.rename(columns=str.capitalize).to_markdown(index=False),
        "",
        "## The reachable ceiling",
        "",
        "What a privileged careful driver (taec.envs.scripted.CarefulDriver: it knows every",
        "car's route and follows the traffic's own rules) and the simple route follower",
        "reach in each scenario, measured by the `scenario` stage on seeds 0, 1, ... The",
        "`sighted` driver is the careful one held to a learner's information",
        "(taec.envs.sighted): only the cars inside the BEV's square, none of their plans.",
        "Fig. 7 draws the careful driver as a dashed line and the sighted one's success as",
        "a dotted line. The `_eval_seeds` columns are these drivers on the learners' own",
        "evaluation episodes. A column is blank where a summary was made before it was",
        "measured.",
        "",
        sections["ceiling"],
        "",
        *table("Final figures", "final"),
        *table("Success / completion at iteration budgets", "at_iterations"),
        *table("Success / completion at wall-time budgets", "at_wall_time"),
        "## Success / completion at CPU-time budgets",
        "",
        protocol,
        "",
        "CPU time is the run's process CPU seconds (user + system, every thread, summed over"
        " resumed segments), the budgets those of the wall-time table read as CPU seconds."
        " Other runs on the machine lengthen wall time, far less CPU time. Runs made before"
        ' CPU time was recorded read "not recorded".',
        "",
        sections["at_cpu_time"],
        "",
        *table("Success / completion at environment-step budgets", "at_env_steps"),
        *table("Iterations to a success threshold (seed-mean curve)", "to_threshold"),
        "## Figures",
        "",
    ]
    for name, caption in _FIGURES:
        if name in figures:
            lines += [caption, "", f"![{caption}](figures/{name})", ""]
        else:
            lines += [f"{caption}: not drawn (its inputs are missing).", ""]
    lines += [
        "## Skill library and VAE",
        "",
        sections["library"],
        "",
        "`library_in_box`: the share of the library's skills whose posterior mean lies in the"
        f" RL's latent box [-{params.methods.latent_box:g}, {params.methods.latent_box:g}]^d;"
        " `clipped_ade_m` [m]: the displacement error of the skills decoded from the means"
        " clipped to that box, the nearest the agent can reach (both empty for models made"
        " before the VAE stage measured them).",
        "",
        sections["vae"],
        "",
    ]
    return "\n".join(lines)


def build_report(params: Params, data: Path, out: Path, repo: Path | None = None) -> dict[str, Any]:
    """Aggregate every run of ``params`` under ``data`` into the directory ``out``.

    ``out`` should be a fresh (staged) directory; this writes every file listed in the
    module docstring. Missing or partial runs are named in ``REPORT.md``, in
    ``tables/runs.csv`` and in the returned summary's ``problems``. ``repo``: the git
    checkout that says whether a run's commit is recorded (default: the working
    directory; without git, commits read "unknown").

    Returns:
        The contents of ``summary.json``, plus ``problems``: one line per absent or short
        run or file.
    """
    cells = [load_cell(spec) for spec in expected_cells(params, data)]
    train = [c for c in cells if c.spec.kind == "train"]
    ablation = [c for c in cells if c.spec.kind == "ablation"]
    rp = params.report
    problems = [p for c in cells for p in c.problems()]

    episodes = params.train.eval_episodes
    final = final_table(cells, rp.final_window, episodes)
    at_it = budget_table(cells, "iteration", rp.iteration_budgets, episodes)
    at_wall = budget_table(cells, "wall_time_s", rp.wall_time_budgets_s, episodes)
    at_cpu = budget_table(cells, "cpu_time_s", rp.wall_time_budgets_s, episodes)
    at_env = budget_table(cells, "env_steps", rp.env_step_budgets, episodes)
    to_thr = threshold_table(cells, rp.success_thresholds)
    claims = check_claims(train, ablation, rp.final_window)
    provenance = run_provenance(cells, data, Path.cwd() if repo is None else repo)
    flags = sharing_flags(provenance)
    runs = _runs_table(cells, provenance)
    vae, library, absent = _stage_metrics(data, params)
    ceiling, no_ceiling = load_ceiling(data, params.scenarios.names)

    tables, figures, plots = out / "tables", out / "figures", out / "plots"
    for d in (tables, figures, plots):
        d.mkdir(parents=True, exist_ok=True)
    problems += absent + no_ceiling + _copy_stage_figures(data, params, figures)
    expected = {c.spec.name: len(c.spec.seeds) for c in cells}
    sections = {
        "final": final_markdown(final, flags) + "\n\n" + sharing_note(),
        "at_iterations": budget_markdown(at_it, final, "iteration", expected),
        "at_wall_time": budget_markdown(at_wall, final, "wall_time_s", expected, flags)
        + "\n\n"
        + sharing_note(),
        "at_cpu_time": budget_markdown(at_cpu, final, "cpu_time_s", expected),
        "at_env_steps": budget_markdown(at_env, final, "env_steps", expected),
        "to_threshold": threshold_markdown(to_thr, rp.success_thresholds),
        "claims": claims.to_markdown(index=False),
        "ceiling": (
            ceiling.round(3).to_markdown(index=False) if len(ceiling) else "(no scenario summaries)"
        ),
        "library": library.to_markdown(index=False) if len(library) else "(no library metrics)",
        "vae": vae.round(4).to_markdown(index=False) if len(vae) else "(no VAE metrics)",
        "runs": runs_markdown(runs),
        "provenance": provenance_markdown(provenance, load_unrecorded(data)),
    }
    for name, frame in (
        ("final", final),
        ("at_iterations", at_it),
        ("at_wall_time", at_wall),
        ("at_cpu_time", at_cpu),
        ("at_env_steps", at_env),
        ("to_threshold", to_thr),
        ("claims", claims),
        ("ceiling", ceiling),
        ("runs", runs),
        ("vae", vae),
        ("library", library),
    ):
        write_csv(frame.round(4) if name != "claims" else frame, tables / f"{name}.csv")
    protocol = protocol_line(params)
    for name in (
        "final",
        "at_iterations",
        "at_wall_time",
        "at_cpu_time",
        "at_env_steps",
        "to_threshold",
    ):
        (tables / f"{name}.md").write_text(f"{protocol}\n\n{sections[name]}\n")
    for name in ("claims", "ceiling", "runs"):
        (tables / f"{name}.md").write_text(sections[name] + "\n")

    if any(c.curves for c in train):
        plot_fig7(train, params.scenarios.names, figures / "fig7_curves.png", ceiling, protocol)
    if any(c.curves for c in ablation):
        plot_fig10(ablation, rp.final_window, figures / "fig10_ablation.png", protocol)
    _write_plot_data(cells, plots)
    drawn = {p.name for p in figures.glob("*.png")}
    (out / "REPORT.md").write_text(_report_md(params, sections, problems, claims, drawn))
    summary = _summary(final, to_thr, claims, runs)
    summary["ceiling"] = {
        r["scenario"]: {
            key: _plain(r[key])
            for key in ("careful_success", "sighted_success", "follower_success")
        }
        for _, r in ceiling.iterrows()
    }
    write_json(summary, out / "summary.json")
    return {**summary, "problems": problems}
