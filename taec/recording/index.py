"""``recordings/index.parquet``: one row per recorded episode of a run.

Columns: ``episode_id``, ``kind`` (``eval`` / ``train``), ``iteration`` (gradient steps
when the episode started), ``episode_seed`` (-1 when the env continued its own RNG),
``episode_index`` (the n-th training episode of the run, or the n-th episode of an
evaluation), ``scenario``, ``method``, ``seed``, ``params_hash``, ``termination``, ``success``,
``road_completion``, ``return``, ``steps``, ``mcap`` and ``rrd`` (paths relative to the
index's directory; empty when that format is off), ``mcap_bytes``, ``rrd_bytes``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from taec.io import write_parquet

__all__ = ["INDEX_NAME", "INDEX_COLUMNS", "index_row", "write_index", "read_index"]

INDEX_NAME = "index.parquet"
INDEX_COLUMNS = (
    "episode_id",
    "kind",
    "iteration",
    "episode_seed",
    "episode_index",
    "scenario",
    "method",
    "seed",
    "params_hash",
    "termination",
    "success",
    "road_completion",
    "return",
    "steps",
    "mcap",
    "rrd",
    "mcap_bytes",
    "rrd_bytes",
)


def index_row(
    episode_id: str,
    meta: dict[str, Any],
    outcome: dict[str, Any],
    files: dict[str, tuple[str, int]],
) -> dict[str, Any]:
    """One index row from an episode's metadata, outcome and ``{format: (path, bytes)}``."""
    mcap, mcap_bytes = files.get("mcap", ("", 0))
    rrd, rrd_bytes = files.get("rrd", ("", 0))
    return {
        "episode_id": episode_id,
        "kind": str(meta.get("kind", "")),
        "iteration": int(meta.get("iteration", -1)),
        "episode_seed": int(meta.get("episode_seed", -1)),
        "episode_index": int(meta.get("episode_index", -1)),
        "scenario": str(meta.get("scenario", "")),
        "method": str(meta.get("method", "")),
        "seed": int(meta.get("seed", -1)),
        "params_hash": str(meta.get("params_hash", "")),
        "termination": str(outcome.get("termination") or "none"),
        "success": bool(outcome.get("success", False)),
        "road_completion": float(outcome.get("road_completion", 0.0)),
        "return": float(outcome.get("return", 0.0)),
        "steps": int(outcome.get("steps", 0)),
        "mcap": mcap,
        "rrd": rrd,
        "mcap_bytes": int(mcap_bytes),
        "rrd_bytes": int(rrd_bytes),
    }


def write_index(rows: list[dict[str, Any]], path: str | Path) -> pd.DataFrame:
    """Write ``rows`` as the index parquet at ``path`` (atomically); return the frame."""
    df = pd.DataFrame(rows, columns=list(INDEX_COLUMNS))
    write_parquet(df, path)
    return df


def read_index(path: str | Path) -> pd.DataFrame:
    """The index at ``path``: an ``index.parquet`` file or a directory holding them.

    A directory is searched recursively (a run, a cell, or all of ``data/runs``); each
    row gains ``dir``, the directory its paths are relative to.
    """
    p = Path(path)
    files = [p] if p.is_file() else sorted(p.rglob(INDEX_NAME))
    if not files:
        raise FileNotFoundError(f"no {INDEX_NAME} under {p}")
    frames = []
    for f in files:
        df = pd.read_parquet(f)
        df["dir"] = str(f.parent)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)
