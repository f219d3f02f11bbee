"""Turn finished episodes into files: MCAP and Rerun, atomically, plus the index.

:class:`RecordingWriter` owns one run's ``recordings/`` directory. Each episode is
written to a temporary name and renamed when complete, so a crash never leaves a half
file under a final name; the index is rewritten (atomically) by :meth:`flush_index`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from taec.io import atomic_path
from taec.recording.episode import EpisodeLog
from taec.recording.index import INDEX_NAME, index_row, write_index
from taec.recording.mcap import write_mcap
from taec.recording.rerun import write_blueprint, write_rrd

__all__ = ["FORMATS", "BLUEPRINT_NAME", "RecordingWriter", "write_episode"]

FORMATS = ("mcap", "rrd")
BLUEPRINT_NAME = "taec.rbl"
"""The Rerun blueprint of a recordings directory, for files that do not embed one."""


def write_episode(
    log: EpisodeLog, directory: Path, formats: Sequence[str] = FORMATS
) -> dict[str, tuple[str, int]]:
    """Write ``log`` as ``{episode_id}.mcap`` / ``.rrd`` in ``directory``.

    Returns ``{format: (file name, bytes)}``.
    """
    out: dict[str, tuple[str, int]] = {}
    for fmt in formats:
        final = directory / f"{log.episode_id}.{fmt}"
        with atomic_path(final) as tmp:
            if fmt == "mcap":
                write_mcap(log, tmp)
            else:  # training episodes are many and short: the blueprint lives beside them
                write_rrd(log, tmp, embed_blueprint=log.meta.get("kind") != "train")
        out[fmt] = (final.name, final.stat().st_size)
    return out


class RecordingWriter:
    """Writes a run's episodes into ``directory`` and keeps its index.

    Args:
        directory: the run's ``recordings/`` directory (created).
        formats: which of :data:`FORMATS` to write.
        keep_until_iteration: on resume, the checkpoint's iteration: index rows (and
            files) of episodes that started after it are dropped, since the resumed
            run records them again.
    """

    def __init__(
        self,
        directory: str | Path,
        formats: Sequence[str] = FORMATS,
        keep_until_iteration: int | None = None,
    ) -> None:
        unknown = set(formats) - set(FORMATS)
        if unknown:
            raise ValueError(f"unknown recording formats {sorted(unknown)}; accepted: {FORMATS}")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.formats = tuple(formats)
        self.rows: list[dict[str, Any]] = []
        index = self.directory / INDEX_NAME
        if keep_until_iteration is not None and index.exists():
            df = pd.read_parquet(index)
            keep = df["iteration"] <= keep_until_iteration
            # An evaluation at the checkpoint's iteration ran before the checkpoint.
            self.rows = df[keep].to_dict("records")
        self._prune()
        if "rrd" in self.formats:
            with atomic_path(self.directory / BLUEPRINT_NAME) as tmp:
                write_blueprint(tmp)

    def _prune(self) -> None:
        """Delete files no index row names (left by a killed or resumed segment)."""
        named = {r[f] for r in self.rows for f in self.formats if r.get(f)}
        for p in self.directory.iterdir():
            if p.name not in (INDEX_NAME, BLUEPRINT_NAME) and p.name not in named:
                p.unlink()

    def __call__(self, log: EpisodeLog) -> None:
        """Write one finished episode and add its index row."""
        files = write_episode(log, self.directory, self.formats)
        self.rows.append(index_row(log.episode_id, log.meta, log.outcome, files))

    def flush_index(self) -> None:
        """Rewrite ``index.parquet`` with every row so far."""
        write_index(self.rows, self.directory / INDEX_NAME)
