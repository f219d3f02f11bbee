"""A finished run's result, kept beside its checkpoint until its cell collects it.

:func:`taec.methods.run.train_run` saves every result it returns here, in
``<checkpoint_dir>/finished/``, and returns a saved result instead of training again when
one matches. That is what lets the ``grid`` stage (:mod:`taec.grid`) train every
out-of-date run of every cell at once, and the ``train`` and ``ablation`` cells then
collect them: a cell gets the very bytes the run produced, so its outputs are those of
running the run itself. The cell deletes the checkpoint, this included, once its outputs
are in place (:func:`taec.methods.experiment.run_cell`).

Layout of ``finished/``: ``result.json`` (the key, the curve, the metrics, the resume
point, and each file's kind) and ``files/<name>`` for files the result holds as bytes.
Files the result holds as paths (recordings over the inline limit) stay in the run's
recordings directory and are named relative to it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from taec.io import staged_dir

__all__ = [
    "FINISHED",
    "finished_key",
    "save_finished",
    "load_finished",
    "output_key",
    "load_output",
]

FINISHED = "finished"
"""The sub-directory of a checkpoint directory that holds a finished result."""


def finished_key(fingerprint: str, iterations: int, code_digest: str) -> str:
    """The key a saved result must match to be reused (16 hex digits): the run's
    fingerprint (params and VAE, :func:`taec.methods.run.run_fingerprint`), its budget in
    iterations, and the digest of the code that trains it (:func:`taec.grid.code_digest`;
    ``""`` when the caller gave none)."""
    blob = json.dumps([fingerprint, int(iterations), code_digest]).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def save_finished(
    checkpoint: Path,
    recordings: Path,
    key: str,
    curve: list[dict[str, Any]],
    metrics: dict[str, Any],
    files: dict[str, bytes | Path],
    resumed_from_iteration: int,
) -> Path:
    """Write a finished result to ``checkpoint/finished/`` atomically; returns that path.

    ``files`` maps a name (``curve.csv``, ``recordings/x.mcap``) to its bytes, or to its
    path under ``recordings`` (large recordings, left where the run wrote them)."""
    kinds: dict[str, str] = {}
    with staged_dir(checkpoint / FINISHED) as tmp:
        for name, src in files.items():
            if isinstance(src, bytes):
                dest = tmp / "files" / name
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_bytes(src)
                kinds[name] = "bytes"
            else:
                kinds[name] = "recordings:" + Path(src).relative_to(recordings).as_posix()
        doc = {
            "key": key,
            "curve": curve,
            "metrics": metrics,
            "resumed_from_iteration": resumed_from_iteration,
            "files": kinds,
        }
        (tmp / "result.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return checkpoint / FINISHED


def load_finished(
    checkpoint: Path, recordings: Path, key: str
) -> tuple[list[dict[str, Any]], dict[str, Any], dict[str, bytes | Path], int] | None:
    """The result saved in ``checkpoint/finished/`` under ``key``: ``(curve, metrics,
    files, resumed_from_iteration)``, with ``files`` as :func:`save_finished` took them.
    None when there is none, it is for another key, or a file it names is missing."""
    path = checkpoint / FINISHED / "result.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if doc.get("key") != key:
        return None
    files: dict[str, bytes | Path] = {}
    for name, kind in doc["files"].items():
        if kind == "bytes":
            src = checkpoint / FINISHED / "files" / name
            if not src.is_file():
                return None
            files[name] = src.read_bytes()
        else:
            p = recordings / kind.removeprefix("recordings:")
            if not p.is_file():
                return None
            files[name] = p
    return doc["curve"], doc["metrics"], files, int(doc["resumed_from_iteration"])


def output_key(seed_dir: Path) -> str | None:
    """The run key a cell's output ``seed_dir`` (``data/runs/S/M/seed{k}``) was trained
    under, its ``timing.json``'s ``run_key``; None without one or without a curve."""
    try:
        if not (seed_dir / "curve.csv").is_file():
            return None
        key = json.loads((seed_dir / "timing.json").read_text()).get("run_key")
    except (OSError, ValueError, AttributeError):
        return None
    return key if isinstance(key, str) else None


def load_output(
    seed_dir: Path, key: str, inline_limit_bytes: int
) -> tuple[list[dict[str, Any]], dict[str, Any], dict[str, bytes | Path]] | None:
    """A cell's existing output of a run under ``key`` (:func:`output_key`), to reuse
    when DVC reruns a cell whose run did not change (module docstring of
    :mod:`taec.grid`): ``(curve, metrics, files)``, recordings as bytes while they total
    at most ``inline_limit_bytes``, else as paths; None for another key."""
    if output_key(seed_dir) != key:
        return None
    import pandas as pd

    paths = sorted(p for p in seed_dir.rglob("*") if p.is_file())
    recordings = [p for p in paths if p.relative_to(seed_dir).parts[0] == "recordings"]
    inline = sum(p.stat().st_size for p in recordings) <= inline_limit_bytes
    files: dict[str, bytes | Path] = {}
    for p in paths:
        name = p.relative_to(seed_dir).as_posix()
        files[name] = p if (p in recordings and not inline) else p.read_bytes()
    curve = pd.read_csv(seed_dir / "curve.csv").to_dict("records")
    metrics = json.loads((seed_dir / "metrics.json").read_text())
    return curve, metrics, files
