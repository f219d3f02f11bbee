"""One experiment cell (a method on a scenario over several seeds): run, then write.

Used by the ``train@scenario-method`` and ``ablation@T-z`` stages. The seeds run through
:func:`taec.executor.run_jobs`; each seed's artefacts come back as bytes and the driver
writes them, so the runs may execute anywhere. Outputs:

* ``run_dir/seed{k}/``: ``curve.csv``, ``metrics.json``, ``timing.json``, ``model.zip``
  and ``recordings/`` (``index.parquet``, one ``.mcap`` and one ``.rrd`` per episode);
* ``summary_dir/metrics.json``: mean and std over seeds of the final figures, plus each
  seed's (a DVC metrics file);
* ``summary_dir/curve.csv``: the seed-mean curve with std bands (a DVC plot), and
  ``summary_dir/curve.png``: every seed and the mean.

Both directories are swapped in whole; checkpoints are deleted only after that.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from taec.executor import run_jobs
from taec.io import staged_dir, write_csv, write_json
from taec.methods.checkpoint import remove_checkpoint
from taec.methods.run import RunResult, RunSpec, train_run
from taec.params import Params
from taec.plots import plt, save_figure  # taec.plots selects the Agg backend

__all__ = ["Cell", "run_cell", "summarise", "mean_curve"]

_SUMMARY_KEYS = (
    "final_success_rate",
    "final_road_completion",
    "final_crash_rate",
    "best_success_rate",
)


@dataclass(frozen=True)
class Cell:
    """A scenario x method over seeds, with where its outputs and checkpoints go."""

    scenario: str
    method: str
    seeds: tuple[int, ...]
    iterations: int
    run_dir: Path
    summary_dir: Path
    checkpoint_root: Path
    vae_path: Path | None = None
    label: str = ""

    def specs(self) -> list[RunSpec]:
        """One :class:`RunSpec` per seed, with absolute paths."""
        name = self.label or f"{self.scenario}/{self.method}"
        return [
            RunSpec(
                scenario=self.scenario,
                method=self.method,
                seed=s,
                iterations=self.iterations,
                checkpoint_dir=str((self.checkpoint_root / f"seed{s}").resolve()),
                vae_path=str(self.vae_path.resolve()) if self.vae_path else None,
                label=f"{name}/seed{s}",
            )
            for s in self.seeds
        ]


def mean_curve(curves: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """Seed-mean curve: one row per evaluation index, means and stds of each column.

    Rows are matched by position (every seed evaluates at the same iterations); the
    result is as long as the shortest curve.
    """
    n = min(len(c) for c in curves.values())
    stacked = np.stack([c.iloc[:n].to_numpy(dtype=np.float64) for c in curves.values()])
    cols = list(next(iter(curves.values())).columns)
    out = pd.DataFrame(stacked.mean(0), columns=cols)
    for name in ("success_rate", "road_completion", "mean_return"):
        out[f"{name}_std"] = stacked[:, :, cols.index(name)].std(0)
    out["iteration"] = out["iteration"].round().astype(np.int64)
    out["seeds"] = len(curves)
    return out


def summarise(results: list[RunResult]) -> dict[str, Any]:
    """Mean and std over seeds of the final figures, and every seed's metrics."""
    out: dict[str, Any] = {"seeds": [r.spec.seed for r in results]}
    for key in _SUMMARY_KEYS:
        v = np.array([r.metrics[key] for r in results], dtype=np.float64)
        out[f"{key}_mean"] = round(float(v.mean()), 4)
        out[f"{key}_std"] = round(float(v.std()), 4)
    out["per_seed"] = {f"seed{r.spec.seed}": r.metrics for r in results}
    return out


def _plot(curves: dict[int, pd.DataFrame], mean: pd.DataFrame, title: str, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for ax, col, label in zip(
        axes, ("success_rate", "road_completion"), ("success rate", "road completion"), strict=True
    ):
        for seed, c in curves.items():
            ax.plot(c["iteration"], c[col], lw=0.8, alpha=0.5, label=f"seed {seed}")
        ax.plot(mean["iteration"], mean[col], lw=2.0, color="k", label="mean")
        ax.set_xlabel("iterations (gradient steps)")
        ax.set_ylabel(label)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    save_figure(fig, path)


def run_cell(cell: Cell, params: Params, address: str = "local") -> list[RunResult]:
    """Train every seed of ``cell``, write its outputs; return the results in seed order."""
    specs = cell.specs()
    results = run_jobs(
        train_run,
        specs,
        params,
        executor=params.train.executor,
        cpus_per_job=params.train.cpus_per_run,
        address=address,
        on_result=lambda r: print(
            f"{r.spec.name}: success {r.metrics['final_success_rate']:.0%}, completion "
            f"{r.metrics['final_road_completion']:.2f} at iteration {r.metrics['final_iteration']}"
            + (f" (resumed at {r.resumed_from_iteration})" if r.resumed_from_iteration else ""),
            flush=True,
        ),
    )
    curves = {r.spec.seed: pd.read_csv(io.BytesIO(r.files["curve.csv"])) for r in results}
    with staged_dir(cell.run_dir) as tmp:
        for r in results:
            seed_dir = tmp / f"seed{r.spec.seed}"
            seed_dir.mkdir()
            for name, blob in r.files.items():
                (seed_dir / name).parent.mkdir(parents=True, exist_ok=True)
                (seed_dir / name).write_bytes(blob)
    mean = mean_curve(curves)
    with staged_dir(cell.summary_dir) as tmp:
        write_json(summarise(results), tmp / "metrics.json")
        write_csv(mean, tmp / "curve.csv")
        _plot(curves, mean, cell.label or f"{cell.scenario} / {cell.method}", tmp / "curve.png")
    for spec in specs:
        remove_checkpoint(Path(spec.checkpoint_dir))
        remove_checkpoint(spec.recordings_dir)
    rates = [r.metrics["final_success_rate"] for r in results]
    print(
        f"{cell.label or f'{cell.scenario}/{cell.method}'}: final success per seed {rates}"
        f" -> {cell.run_dir}",
        flush=True,
    )
    return results
