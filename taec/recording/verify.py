"""Read recordings back and check them: both formats, with their own readers.

* MCAP: :func:`mcap.reader.make_reader` with CRC validation; every message is decoded
  (protobuf Foxglove schemas through mcap-protobuf-support, JSON with :mod:`json`).
* Rerun: :class:`rerun.chunk.RrdReader` reads every chunk, and a file without the
  footer ``save`` always writes counts as truncated; :func:`rrd_verify_cli` runs
  ``rerun rrd verify`` and checks its printed verdict, since a garbage file verifies as
  "0 files verified" with exit code 0.

A truncated or corrupted file raises :class:`RecordingError`.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.decoder import DecoderFactory as McapDecoderFactory

__all__ = [
    "RecordingError",
    "McapSummary",
    "RrdSummary",
    "read_mcap",
    "read_rrd",
    "rrd_verify_cli",
    "rerun_executable",
    "read_blueprint",
]


class RecordingError(ValueError):
    """A recording that cannot be read back whole."""


@dataclass
class McapSummary:
    """What an MCAP recording holds."""

    messages: Counter[str] = field(default_factory=Counter)
    """Messages per topic."""
    schemas: dict[str, str] = field(default_factory=dict)
    """Schema name per topic."""
    vehicles_per_step: list[int] = field(default_factory=list)
    """Cubes per ``/scene`` message (the ego's included), in order."""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    """MCAP metadata records by name (``run``, ``outcome``)."""


class _JsonDecoderFactory(McapDecoderFactory):
    """mcap decoder factory for JSON messages (mcap ships none)."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Any:
        return json.loads if message_encoding == "json" else None


def read_mcap(path: str | Path) -> McapSummary:
    """Read and decode every message of an MCAP file, validating CRCs."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = McapSummary()
    factories: list[McapDecoderFactory] = [DecoderFactory(), _JsonDecoderFactory()]
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=factories)
            for schema, channel, _, decoded in reader.iter_decoded_messages():
                out.messages[channel.topic] += 1
                out.schemas[channel.topic] = schema.name if schema else ""
                if channel.topic == "/scene":
                    out.vehicles_per_step.append(sum(len(e.cubes) for e in decoded.entities))
            f.seek(0)
            for record in make_reader(f, validate_crcs=True).iter_metadata():
                out.metadata[record.name] = dict(record.metadata)
    except (McapError, EOFError, OSError, ValueError, KeyError) as e:
        raise RecordingError(f"{path}: unreadable MCAP ({type(e).__name__}: {e})") from e
    return out


@dataclass
class RrdSummary:
    """What a Rerun recording holds."""

    recording_id: str
    application_id: str
    rows: Counter[str] = field(default_factory=Counter)
    """Rows (logged time points) per entity path."""
    steps: dict[str, set[int]] = field(default_factory=dict)
    """The ``step`` values logged per entity."""
    properties: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Recording properties (``run``, ``outcome``)."""


def read_rrd(path: str | Path) -> RrdSummary:
    """Read every chunk of a ``.rrd`` file with :class:`rerun.chunk.RrdReader`."""
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = RrdReader(str(path))
        # We always write the footer (``RecordingStream.save`` default), so a file
        # without one was cut short, even when every chunk before the cut decodes.
        for w in caught:
            if "no footer" in str(w.message):
                raise RecordingError(f"{path}: truncated RRD (no footer/manifest)")
        stores = reader.recordings()
        if len(stores) != 1:
            raise RecordingError(f"{path}: expected one recording, found {len(stores)}")
        entry = stores[0]
        out = RrdSummary(entry.recording_id, entry.application_id)
        for chunk in reader.stream(store=entry):
            entity = str(chunk.entity_path)
            batch = chunk.to_record_batch()
            if entity.startswith("/__properties/"):
                row = batch.to_pylist()[0]
                name = entity.removeprefix("/__properties/")
                out.properties[name] = {
                    k: (v[0] if isinstance(v, list) and len(v) == 1 else v)
                    for k, v in row.items()
                    if not k.startswith("rerun.")
                }
                continue
            out.rows[entity] += chunk.num_rows
            if "step" in batch.schema.names:
                out.steps.setdefault(entity, set()).update(batch.column("step").to_pylist())
    except RecordingError:
        raise
    except Exception as e:  # the reader raises plain exceptions (ValueError, OSError, ...)
        raise RecordingError(f"{path}: unreadable RRD ({type(e).__name__}: {e})") from e
    return out


def read_blueprint(path: str | Path) -> dict[str, dict[str, Any]]:
    """The blueprint of a ``.rbl`` file, or the one a ``.rrd`` file embeds.

    Returns ``{entity path: {component: value}}`` with each component's last value
    (``/view/<id>`` entities hold ``ViewBlueprint:*``, ``/view/<id>/EyeControls3D`` the
    3-D eye, ``/container/<id>`` the containers). Raises :class:`RecordingError` when the
    file holds no blueprint.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    stores = reader.blueprints()
    if not stores:
        raise RecordingError(f"{path}: no blueprint")
    out: dict[str, dict[str, Any]] = {}
    for chunk in reader.stream(store=stores[-1]):
        batch = chunk.to_record_batch()
        comps = out.setdefault(str(chunk.entity_path), {})
        for name in batch.schema.names:
            if ":" in name and not name.startswith("rerun."):
                values = [v for v in batch.column(name).to_pylist() if v is not None]
                if values:
                    last = values[-1]
                    comps[name] = last[0] if isinstance(last, list) and len(last) == 1 else last
    return out


def rrd_content(path: str | Path) -> list[tuple[str, str]]:
    """Every chunk of a ``.rrd`` file as ``(entity path, its columns' values)``, sorted,
    without Rerun's row ids.

    Two writes of the same episode give equal content but not equal bytes: Rerun stamps
    each row and chunk with a time-based unique id (``RowId``/``ChunkId``) and the file
    with its start time, and the Python SDK (0.46) has no way to fix them. The wall-clock
    ``log_time`` and ``log_tick`` timelines, which it can switch off, are off
    (:func:`taec.recording.rerun.write_rrd`). So this, not the bytes, is what two runs of
    one seed must agree on.
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    out = []
    for store in reader.recordings():
        for chunk in reader.stream(store=store):
            batch = chunk.to_record_batch()
            cols = sorted(
                (name, batch.column(name).to_pylist())
                for name in batch.schema.names
                if "rowid" not in name.lower().replace("_", "")
            )
            out.append((str(chunk.entity_path), repr(cols)))
    return sorted(out)


def rerun_executable() -> str | None:
    """The ``rerun`` command of this Python's environment (or on PATH), if any."""
    beside = Path(sys.executable).parent / "rerun"
    return str(beside) if beside.exists() else shutil.which("rerun")


def rrd_verify_cli(path: str | Path) -> str:
    """Run ``rerun rrd verify`` on ``path``; return its output, raise unless it verified."""
    exe = rerun_executable()
    if exe is None:
        raise RecordingError("the `rerun` command is not on PATH (it ships with rerun-sdk)")
    proc = subprocess.run(
        [exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120
    )
    text = (proc.stdout + proc.stderr).strip()
    # `rrd verify` accepts a file cut just before its footer; read_rrd catches that.
    if proc.returncode != 0 or "1 file verified without error" not in text:
        raise RecordingError(f"{path}: rerun rrd verify failed: {text.splitlines()[-1:]}")
    return text
