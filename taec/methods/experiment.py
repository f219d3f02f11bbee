"""One experiment cell (a method on a scenario over several seeds): run, then write.

Used by the ``train@scenario-method`` and ``ablation@T-z`` stages. The seeds run through
:func:`taec.executor.run_jobs`; each seed's small artefacts come back as bytes, so the runs
may execute anywhere, and recordings over :data:`taec.methods.run.INLINE_RECORDINGS_BYTES`
come back as paths, which the driver hard-links (a cluster then needs shared storage).
Outputs:

* ``run_dir/seed{k}/``: ``curve.csv``, ``metrics.json``, ``timing.json``, ``model.zip``
  and ``recordings/`` (``index.parquet``, one ``.mcap`` and one ``.rrd`` per episode);
* ``summary_dir/metrics.json``: mean and std over seeds of the last evaluation's figures
  (``last_*``) and the best, plus each seed's (a DVC metrics file);
* ``summary_dir/curve.csv``: the seed-mean curve with std bands (a DVC plot), and
  ``summary_dir/curve.png``: every seed and the mean.

Both directories are swapped in whole; checkpoints are deleted only after that.
"""

from __future__ import annotations

import io
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from taec.curves import seed_mean
from taec.executor import run_jobs
from taec.figures import plt, save_figure  # taec.figures selects the Agg backend
from taec.io import staged_dir, write_csv, write_json
from taec.methods.checkpoint import remove_checkpoint
from taec.methods.run import RunResult, RunSpec, finished_result, train_run
from taec.params import Params
from taec.provenance import code_provenance
from taec.storage import fetch_file, is_uri, remove_uri

__all__ = ["Cell", "run_cell", "summarise", "mean_curve", "place_file"]

_SUMMARY_KEYS = (
    "last_success_rate",
    "last_road_completion",
    "last_crash_rate",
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
    storage_key: str = ""
    """The checkpoints' place under ``train.storage`` (``checkpoints/train/S/M``)."""
    code_digest: str = ""
    """What the cell's DVC stage tracks besides the VAE, hashed (:func:`taec.grid.cell_digest`):
    a finished run saved under another digest is trained again."""

    def specs(self, storage: str | None = None, repo: Path | None = None) -> list[RunSpec]:
        """One :class:`RunSpec` per seed, with the VAE's bytes (read here, on the driver,
        so that no worker reads the driver's files), the seed's checkpoint (an absolute
        path under ``checkpoint_root``, or with ``storage``, a URI, :mod:`taec.storage`:
        ``<storage>/<storage_key>/seed{k}``) and the code's provenance
        (:func:`taec.provenance.code_provenance` of ``repo``, default the working
        directory: DVC runs the stages from the repository root)."""
        name = self.label or f"{self.scenario}/{self.method}"
        vae = self.vae_path.read_bytes() if self.vae_path else None
        code = code_provenance(Path.cwd() if repo is None else repo)
        if storage is not None and not self.storage_key:
            raise ValueError(f"cell {name}: a storage needs the cell's storage_key")
        return [
            RunSpec(
                scenario=self.scenario,
                method=self.method,
                seed=s,
                iterations=self.iterations,
                checkpoint_dir=(
                    f"{storage.rstrip('/')}/{self.storage_key}/seed{s}"
                    if storage is not None
                    else str((self.checkpoint_root / f"seed{s}").resolve())
                ),
                vae=vae,
                label=f"{name}/seed{s}",
                code_digest=self.code_digest,
                provenance=code,
            )
            for s in self.seeds
        ]


def mean_curve(curves: dict[int, pd.DataFrame]) -> pd.DataFrame:
    """The cell's seed-mean curve (:func:`taec.curves.seed_mean`: every curve column, the
    std of :data:`taec.curves.BANDED`), as the report averages seeds too."""
    return seed_mean(curves)


def summarise(results: list[RunResult]) -> dict[str, Any]:
    """Mean and std over seeds of the last and best evaluation figures, and every seed's
    metrics."""
    out: dict[str, Any] = {"seeds": [r.spec.seed for r in results]}
    for key in _SUMMARY_KEYS:
        v = np.array([r.metrics[key] for r in results], dtype=np.float64)
        out[f"{key}_mean"] = round(float(v.mean()), 4)
        out[f"{key}_std"] = round(float(v.std()), 4)
    # each seed's figures; its provenance (strings) stays in the run's own metrics.json,
    # and the cell names its commits once
    out["per_seed"] = {
        f"seed{r.spec.seed}": {k: v for k, v in r.metrics.items() if k != "provenance"}
        for r in results
    }
    commits = {(r.metrics.get("provenance") or {}).get("commit") for r in results}
    out["commits"] = sorted(c for c in commits if c)
    return out


def _plot(curves: dict[int, pd.DataFrame], mean: pd.DataFrame, title: str, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), constrained_layout=True)
    for ax, col, label in zip(
        axes,
        ("success_rate", "road_completion"),
        ("success rate [share of episodes]", "road completion [share of route]"),
        strict=True,
    ):
        for seed, c in curves.items():
            ax.plot(c["iteration"], c[col], lw=0.8, alpha=0.5, label=f"seed {seed}")
        ax.plot(mean["iteration"], mean[col], lw=2.0, color="k", label="mean")
        ax.set_xlabel("iterations [gradient steps]")
        ax.set_ylabel(label)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    save_figure(fig, path)


def _read(src: bytes | Path | str) -> bytes:
    if isinstance(src, bytes):
        return src
    if isinstance(src, str):
        raise TypeError(f"{src}: small files come back as bytes, not from storage")
    return src.read_bytes()


def place_file(src: bytes | Path | str, dest: Path) -> None:
    """Write a file a run shipped as bytes, fetch one it left at a storage URI, or
    hard-link (else copy) one it left on a disk this machine shares; the original stays
    until the run's checkpoint is removed."""
    if isinstance(src, bytes):
        dest.write_bytes(src)
        return
    if isinstance(src, str):
        fetch_file(src, dest)
        return
    if not src.is_file():
        raise FileNotFoundError(
            f"{src}: a run's file is not on this machine's disk. Its worker wrote it"
            " elsewhere: set train.storage to a URI every node reaches, share the data"
            " root with the cluster, or record less (recording.train_every_episodes)"
        )
    try:
        os.link(src, dest)
    except OSError:  # another filesystem, or no hard links
        shutil.copy2(src, dest)


def run_cell(cell: Cell, params: Params, address: str = "local") -> list[RunResult]:
    """Train every seed of ``cell``, write its outputs; return the results in seed order.

    ``address``: ``"local"``, or a Ray cluster's (``RAY_ADDRESS``), which runs the seeds
    there whatever ``train.executor`` says.
    """
    specs = cell.specs(params.train.storage)
    named_cluster = address != "local"  # RAY_ADDRESS: that cluster, whatever the params say
    # runs the grid stage trained already: their saved results, read here (no process each)
    ready = {
        i: r
        for i, s in enumerate(specs)
        if (r := finished_result(s, params, cell.run_dir / f"seed{s.seed}")) is not None
    }
    if ready:
        print(
            f"{cell.label or f'{cell.scenario}/{cell.method}'}: {len(ready)} of"
            f" {len(specs)} seeds trained already (grid stage, or unchanged)",
            flush=True,
        )
    ran = run_jobs(
        train_run,
        [s for i, s in enumerate(specs) if i not in ready],
        params,
        executor="ray" if named_cluster else params.train.executor,
        cpus_per_job=params.train.cpus_per_run,
        address=address,
        max_retries=params.train.max_retries,
        on_result=lambda r: print(
            f"{r.spec.name}: success {r.metrics['last_success_rate']:.0%}, completion "
            f"{r.metrics['last_road_completion']:.2f} at iteration {r.metrics['last_iteration']}"
            + (f" (resumed at {r.resumed_from_iteration})" if r.resumed_from_iteration else ""),
            flush=True,
        ),
    )
    fresh = iter(ran)
    results = [ready[i] if i in ready else next(fresh) for i in range(len(specs))]
    curves = {r.spec.seed: pd.read_csv(io.BytesIO(_read(r.files["curve.csv"]))) for r in results}
    with staged_dir(cell.run_dir) as tmp:
        for r in results:
            seed_dir = tmp / f"seed{r.spec.seed}"
            seed_dir.mkdir()
            for name, src in r.files.items():
                (seed_dir / name).parent.mkdir(parents=True, exist_ok=True)
                place_file(src, seed_dir / name)
    mean = mean_curve(curves)
    with staged_dir(cell.summary_dir) as tmp:
        write_json(summarise(results), tmp / "metrics.json")
        write_csv(mean, tmp / "curve.csv")
        _plot(curves, mean, cell.label or f"{cell.scenario} / {cell.method}", tmp / "curve.png")
    for spec in specs:
        for where in (spec.checkpoint_dir, spec.recordings_location):
            if is_uri(where):
                remove_uri(where)
            else:
                remove_checkpoint(Path(where))
    rates = [r.metrics["last_success_rate"] for r in results]
    print(
        f"{cell.label or f'{cell.scenario}/{cell.method}'}: last success per seed {rates}"
        f" -> {cell.run_dir}",
        flush=True,
    )
    return results
