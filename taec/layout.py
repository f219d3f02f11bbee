"""Where every stage output lives under one data root: the pipeline's data contract.

``DataLayout(root)`` names each path once; the stages, the report, the benchmarks and the
campaign driver ask it instead of joining strings, so that the layout ``dvc.yaml``
declares (``data/raw``, ``data/library/T{T}``, ``data/vae/T{T}_z{z}``, ...) is spelled out
in exactly two places: ``dvc.yaml`` and here (``tests/test_layout.py`` checks that the two
agree). :func:`stage_parser` gives every stage the same two options, ``--params`` and
``--data`` (the root).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DataLayout", "stage_parser"]


@dataclass(frozen=True)
class DataLayout:
    """The paths of every stage output under ``root`` (``data/`` in the repository)."""

    root: Path

    @property
    def raw(self) -> Path:
        """``generate``'s directory: ``trajectories.parquet``, ``end_nodes.parquet``."""
        return self.root / "raw"

    @property
    def raw_trajectories(self) -> Path:
        """The raw trajectories the library stages slice."""
        return self.raw / "trajectories.parquet"

    def library(self, horizon: int) -> Path:
        """``library@T``'s directory (``skills.parquet``, ``metrics.json``, figures)."""
        return self.root / "library" / f"T{horizon}"

    def vae(self, horizon: int, latent: int) -> Path:
        """``vae@T-z``'s directory (``model.pt``, ``metrics.json``, figures)."""
        return self.root / "vae" / f"T{horizon}_z{latent}"

    def vae_model(self, horizon: int, latent: int) -> Path:
        """The trained skill VAE of ``vae@T-z``."""
        return self.vae(horizon, latent) / "model.pt"

    def scenario(self, name: str) -> Path:
        """``scenario@NAME``'s directory (``summary.json``, BEV figure, recordings)."""
        return self.root / "scenarios" / name

    def runs(self, scenario: str, method: str) -> Path:
        """A train cell's runs: ``seed{k}/`` per seed."""
        return self.root / "runs" / scenario / method

    def ablation(self, horizon: int, latent: int) -> Path:
        """An ablation cell's runs: ``seed{k}/`` per seed."""
        return self.root / "ablation" / f"T{horizon}_z{latent}"

    def train_summary(self, scenario: str, method: str) -> Path:
        """A train cell's seed summary (metrics, seed-mean curve, PNG)."""
        return self.root / "summary" / "train" / scenario / method

    def ablation_summary(self, horizon: int, latent: int) -> Path:
        """An ablation cell's seed summary."""
        return self.root / "summary" / "ablation" / f"T{horizon}_z{latent}"

    def train_checkpoints(self, scenario: str, method: str) -> Path:
        """A train cell's checkpoints, ``seed{k}/`` per seed (deleted once it ends)."""
        return self.root / "checkpoints" / "train" / scenario / method

    def ablation_checkpoints(self, horizon: int, latent: int) -> Path:
        """An ablation cell's checkpoints."""
        return self.root / "checkpoints" / "ablation" / f"T{horizon}_z{latent}"

    def vae_checkpoint(self, horizon: int, latent: int) -> Path:
        """``vae@T-z``'s checkpoint file (deleted once the model is written)."""
        return self.root / "checkpoints" / "vae" / f"T{horizon}_z{latent}.pt"

    @property
    def grid(self) -> Path:
        """``data/grid/``: the grid stage's manifests, one per cell."""
        return self.root / "grid"

    def grid_manifest(self, stage: str) -> Path:
        """``data/grid/<stage>.json`` (``train@highway-taec.json``): a cell's run keys."""
        return self.grid / f"{stage}.json"

    @property
    def report(self) -> Path:
        """The aggregate stage's directory (``REPORT.md``, tables, figures, plots)."""
        return self.root / "report"


def stage_parser(doc: str | None) -> argparse.ArgumentParser:
    """An argument parser with the options every stage takes: ``--params`` (the params
    file, default ``params.yaml``) and ``--data`` (the :class:`DataLayout` root, default
    ``data``). Its description is the first line of ``doc`` (the stage's docstring)."""
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0])
    ap.add_argument("--params", default="params.yaml", help="the params file to validate and use")
    ap.add_argument("--data", default=Path("data"), type=Path, help="root of the data layout")
    return ap
