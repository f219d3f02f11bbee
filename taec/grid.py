"""The experiment grid: every run of every ``train`` and ``ablation`` cell, at once.

DVC runs one stage at a time, so cell by cell the 81 runs of the published protocol would
take 27 waves of at most 3 seeds. The ``grid`` stage (``stages/grid.py``) instead trains
every run whose cell is out of date in one fan-out, ``train.workers`` at once on this
machine or as many as a Ray cluster's CPUs hold. Each run leaves its finished result
beside its checkpoint (:mod:`taec.methods.finished`); the cells then run as before and
collect those results, so DVC still caches per cell and a cell's outputs are the bytes a
run of its own would write.

A run is out of date when its *key* (:func:`taec.methods.run.run_key`: what the run
reads, its params, VAE and code) is neither saved beside its checkpoint nor the key its
cell's output was trained under (``timing.json``'s ``run_key``). Every cell depends on
its manifest, ``data/grid/<stage>.json`` (its runs' keys), which changes when, and only
when, one of its runs is trained again; it also orders the grid before the cells.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml
from tqdm import tqdm

from taec.executor import run_jobs
from taec.io import write_json
from taec.layout import DataLayout
from taec.methods.experiment import Cell
from taec.methods.finished import FINISHED, output_key
from taec.methods.registry import method_spec
from taec.methods.run import RunResult, RunSpec, run_key, train_run
from taec.params import Params
from taec.storage import is_uri

__all__ = [
    "GridCell",
    "GridRun",
    "cell_digest",
    "grid_cells",
    "train_cell",
    "ablation_cell",
    "grid_runs",
    "run_grid",
    "write_manifests",
    "most_in_flight",
]

_INTERPOLATION = re.compile(r"\$\{([^}]+)\}")


@dataclass(frozen=True)
class GridCell:
    """One ``train`` or ``ablation`` cell: its DVC stage name and its :class:`Cell`."""

    kind: Literal["train", "ablation"]
    stage: str
    """The DVC stage, ``train@highway-taec`` or ``ablation@10-5``."""
    cell: Cell

    def manifest(self, layout: DataLayout) -> Path:
        """``data/grid/<stage>.json``: the keys of the cell's trained runs."""
        return layout.grid_manifest(self.stage)


@dataclass(frozen=True)
class GridRun:
    """One seed of one cell, with its run key and its state in the grid."""

    cell: GridCell
    spec: RunSpec
    key: str
    state: Literal["done", "finished", "partial", "todo"]
    """``done``: in the cell's outputs under this key; ``finished``: trained, waiting
    for its cell to collect it; ``partial``: a checkpoint to resume; ``todo``: not
    started."""
    resume_iteration: int = 0

    @property
    def name(self) -> str:
        """``train/highway/taec/seed0`` or ``ablation/T10_z5/seed0``."""
        c = self.cell.cell
        if self.cell.kind == "train":
            return f"train/{c.scenario}/{c.method}/seed{self.spec.seed}"
        return f"ablation/{c.run_dir.name}/seed{self.spec.seed}"


def lookup(doc: dict[str, Any], dotted: str) -> Any:
    """The value at a dotted key (``methods.sac.lr``) of a nested params mapping."""
    node: Any = doc
    for part in dotted.split("."):
        node = node[part]
    return node


def resolve(text: str, item: dict[str, Any], params: dict[str, Any]) -> str:
    """``text`` with DVC's ``${item.x}`` and ``${a.b}`` interpolations filled in."""

    def value(m: re.Match[str]) -> str:
        ref = m.group(1).strip()
        if ref.startswith("item."):
            return str(item[ref.removeprefix("item.")])
        return str(lookup(params, ref))

    return _INTERPOLATION.sub(value, text)


def _file_digest(path: Path) -> str:
    """sha256 of a file, or of a directory's files (names and bytes, sorted by name)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if "__pycache__" in f.parts:
            continue
        h.update(f.relative_to(path.parent).as_posix().encode() + b"\0")
        h.update(f.read_bytes() if f.is_file() else b"<missing>")
    return h.hexdigest()


def cell_digest(dvc_yaml: Path, stage: str, item: dict[str, Any], params: dict[str, Any]) -> str:
    """A digest (16 hex digits) of what a run of one cell of ``stage`` (``train`` or
    ``ablation`` in ``dvc_yaml``; ``item`` its matrix values) reads beyond its
    fingerprint (:func:`taec.methods.run.run_fingerprint`: params and VAE): the bytes of
    the stage's code deps (paths outside ``data/``) and the ``recording`` params, which
    shape its recordings. ``params`` is the validated mapping (``model_dump(mode="json")``).

    Not the stage's every tracked param: a train cell tracks ``methods.sac`` and
    ``methods.ppo`` both (a DVC matrix cannot vary them by method), so a change to
    ``methods.ppo`` reruns the SAC cells too. They then find their runs' keys unchanged
    and reuse them (:func:`taec.methods.experiment.run_cell`): only PPO trains."""
    return _CellDigests(dvc_yaml).digest(stage, item, params)


class _CellDigests:
    """:func:`cell_digest` over many cells: dvc.yaml read once, each code dep hashed once
    (the 15 train cells share their code)."""

    def __init__(self, dvc_yaml: Path) -> None:
        self.stages = yaml.safe_load(dvc_yaml.read_text())["stages"]
        self.root = dvc_yaml.parent
        self.files: dict[str, str] = {}

    def digest(self, stage: str, item: dict[str, Any], params: dict[str, Any]) -> str:
        """:func:`cell_digest` of one cell."""
        code = {}
        for dep in self.stages[stage].get("deps", []):
            path = resolve(dep, item, params)
            if not path.startswith("data/"):
                if path not in self.files:
                    self.files[path] = _file_digest(self.root / path)
                code[path] = self.files[path]
        blob = json.dumps({"recording": params.get("recording"), "code": code}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def train_cell(
    params: Params, layout: DataLayout, scenario: str, method: str, code_digest: str = ""
) -> Cell:
    """The ``train@scenario-method`` cell: every ``train.seeds``, the main VAE when the
    method reads skills."""
    t, z = params.vae.main_horizon, params.vae.main_latent_dim
    return Cell(
        scenario=scenario,
        method=method,
        seeds=tuple(params.train.seeds),
        iterations=params.train.iterations,
        run_dir=layout.runs(scenario, method),
        summary_dir=layout.train_summary(scenario, method),
        checkpoint_root=layout.train_checkpoints(scenario, method),
        storage_key=layout.train_checkpoints(scenario, method).relative_to(layout.root).as_posix(),
        vae_path=layout.vae_model(t, z) if method_spec(method).needs_vae else None,
        code_digest=code_digest,
    )


def ablation_cell(
    params: Params, layout: DataLayout, horizon: int, latent: int, code_digest: str = ""
) -> Cell:
    """The ``ablation@T-z`` cell: TaEc-RL on ``ablation.scenario`` with VAE ``T{T}_z{z}``."""
    ab = params.ablation
    return Cell(
        scenario=ab.scenario,
        method="taec",
        seeds=tuple(ab.seeds),
        iterations=ab.iterations,
        run_dir=layout.ablation(horizon, latent),
        summary_dir=layout.ablation_summary(horizon, latent),
        checkpoint_root=layout.ablation_checkpoints(horizon, latent),
        storage_key=layout.ablation_checkpoints(horizon, latent)
        .relative_to(layout.root)
        .as_posix(),
        vae_path=layout.vae_model(horizon, latent),
        label=f"ablation {ab.scenario} taec T{horizon}_z{latent}",
        code_digest=code_digest,
    )


def grid_cells(params: Params, layout: DataLayout, dvc_yaml: Path) -> list[GridCell]:
    """Every ``train`` and ``ablation`` cell of ``params``, in dvc.yaml's order, each
    with its :func:`cell_digest`."""
    doc = params.model_dump(mode="json")
    digests = _CellDigests(dvc_yaml)
    out = []
    for s in params.scenarios.names:
        for m in params.methods.names:
            digest = digests.digest("train", {"scenario": s, "method": m}, doc)
            cell = train_cell(params, layout, s, m, digest)
            out.append(GridCell("train", f"train@{s}-{m}", cell))
    for t in params.ablation.horizons:
        for z in params.ablation.latent_dims:
            digest = digests.digest("ablation", {"horizon": t, "latent": z}, doc)
            cell = ablation_cell(params, layout, t, z, digest)
            out.append(GridCell("ablation", f"ablation@{t}-{z}", cell))
    return out


def _partial_iteration(checkpoint: Path) -> int:
    try:
        return int(json.loads((checkpoint / "state.json").read_text())["iterations"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def grid_runs(cells: list[GridCell], params: Params, layout: DataLayout) -> list[GridRun]:
    """Every run of ``cells`` with its key and state (:class:`GridRun`), seeds in order.
    A cell whose VAE is not built yet raises FileNotFoundError naming it."""
    out = []
    for gc in cells:
        for spec in gc.cell.specs(params.train.storage):
            key = run_key(spec, params)
            ckpt = Path(spec.checkpoint_dir)  # a storage URI: its worker finds its state
            seed = f"seed{spec.seed}"
            finished = ckpt / FINISHED / "result.json"
            if output_key(gc.cell.run_dir / seed) == key:
                state, at = "done", spec.iterations
            elif is_uri(spec.checkpoint_dir):
                state, at = "todo", 0
            elif finished.is_file() and json.loads(finished.read_text()).get("key") == key:
                state, at = "finished", spec.iterations
            elif (at := _partial_iteration(ckpt)) > 0:
                state = "partial"
            else:
                state = "todo"
            out.append(GridRun(gc, spec, key, state, at))  # type: ignore[arg-type]
    return out


def write_manifests(cells: list[GridCell], runs: list[GridRun], layout: DataLayout) -> None:
    """Write each cell's manifest (its runs' keys by seed), atomically."""
    for gc in cells:
        keys = {f"seed{r.spec.seed}": r.key for r in runs if r.cell.stage == gc.stage}
        write_json({"stage": gc.stage, "runs": keys}, gc.manifest(layout))


class GridProgress:
    """One line over the grid: runs done, running and left, and the expected time to
    finish (from :mod:`taec.plan`'s minutes per run, at ``workers`` at once); each
    finished run prints its success at its last evaluation."""

    def __init__(
        self,
        runs: list[GridRun],
        workers: int,
        minutes: Callable[[GridRun], float],
        sees_starts: bool = True,
    ) -> None:
        self.left = {r.spec.label: r for r in runs}
        self.running: dict[str, float] = {}
        self.workers, self.minutes = max(1, workers), minutes
        self.done = 0
        self.sees_starts = sees_starts  # Ray schedules its tasks out of this process's sight
        self.bar = tqdm(total=len(runs), desc="grid", unit="run", dynamic_ncols=True)
        self._refresh()

    def _eta_min(self) -> float:
        now = time.monotonic()
        left = 0.0
        for label, r in self.left.items():
            m = self.minutes(r)
            if label in self.running:
                m = max(0.0, m - (now - self.running[label]) / 60)
            left += m
        return left / self.workers

    def _refresh(self) -> None:
        # a worker takes its next run before this thread hears the last one finished
        running = min(len(self.running), self.workers)
        waiting = len(self.left) - running
        now = f"running {running}, left {waiting}" if self.sees_starts else f"left {waiting}"
        self.bar.set_postfix_str(f"{now}, ~{self._eta_min():.0f} min to go", refresh=True)

    def started(self, spec: RunSpec) -> None:
        """Note ``spec`` as running."""
        self.running[spec.label] = time.monotonic()
        self._refresh()

    def finished(self, result: RunResult) -> None:
        """Print ``result``'s last evaluation and count it done."""
        label = result.spec.label
        t0 = self.running.pop(label, None)
        self.left.pop(label, None)
        took = f" in {(time.monotonic() - t0) / 60:.1f} min" if t0 is not None else ""
        m = result.metrics
        self.bar.write(
            f"done {label}: success {m['last_success_rate']:.2f}, completion"
            f" {m['last_road_completion']:.2f} at iteration {m['last_iteration']}{took}"
        )
        self.bar.update(1)
        self._refresh()

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


def run_grid(
    params: Params,
    layout: DataLayout,
    dvc_yaml: Path,
    address: str = "local",
    minutes: Callable[[GridRun], float] | None = None,
) -> list[RunResult]:
    """Train every out-of-date run of every cell at once (module docstring), then write
    every cell's manifest. ``address``: ``"local"``, or a
    Ray cluster's (``RAY_ADDRESS``), which runs them there whatever ``train.executor``
    says. ``minutes``: the expected minutes of a run, for the progress line's estimate.
    Returns the results of the runs it trained, in grid order."""
    cells = grid_cells(params, layout, dvc_yaml)
    runs = grid_runs(cells, params, layout)
    todo = [r for r in runs if r.state in ("todo", "partial")]
    counts = {s: sum(r.state == s for r in runs) for s in ("done", "finished", "partial", "todo")}
    print(
        f"grid: {len(runs)} runs in {len(cells)} cells; {counts['done']} done,"
        f" {counts['finished']} trained and waiting for their cell, {counts['partial']} to"
        f" resume, {counts['todo']} to start",
        flush=True,
    )
    executor = "ray" if address != "local" else params.train.executor
    workers = params.train.workers or max(1, _cores() // params.train.cpus_per_run)
    if executor == "sequential":
        workers = 1
    progress = GridProgress(todo, workers, minutes or (lambda r: 1.0), executor != "ray")
    try:
        results = run_jobs(
            train_run,
            [r.spec for r in todo],
            params,
            False,  # no bar per run: the grid's line shows them all
            executor=executor,
            cpus_per_job=params.train.cpus_per_run,
            address=address,
            max_retries=params.train.max_retries,
            workers=workers,
            on_start=progress.started,
            on_result=progress.finished,
        )
    finally:
        progress.close()
    write_manifests(cells, runs, layout)
    return results


def most_in_flight(results: list[RunResult]) -> int:
    """The most of ``results``' runs that were training at one moment, from their
    ``timing.json`` (``started_unix_s``, ``finished_unix_s``: the last segment of each)."""
    spans = [json.loads(bytes(r.files["timing.json"])) for r in results]  # type: ignore[arg-type]
    events = sorted(
        [(s["started_unix_s"], 1) for s in spans] + [(s["finished_unix_s"], -1) for s in spans]
    )
    most = now = 0
    for _, step in events:
        now += step
        most = max(most, now)
    return most


def _cores() -> int:
    return os.cpu_count() or 1
