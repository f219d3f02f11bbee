"""Atomic output: nothing is ever left half-written under a final name.

Files are written to a temporary sibling and renamed into place (``os.replace`` is
atomic on POSIX). A stage that produces a whole directory builds it in a temporary
sibling directory and swaps it in only when everything inside is complete.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

__all__ = [
    "atomic_path",
    "write_bytes",
    "write_torch",
    "zip_with_fixed_times",
    "write_json",
    "write_parquet",
    "write_csv",
    "staged_dir",
]


def _umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(final: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``final``; rename it onto ``final`` on success."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, final)
    finally:
        tmp_path.unlink(missing_ok=True)


def write_bytes(data: bytes, final: str | Path) -> None:
    """Write ``data`` to ``final``, atomically.

    For serialisers that see the file they write: ``torch.save`` names an archive's
    records after its file, so saving straight to :func:`atomic_path`'s random temporary
    name would put that name into the bytes (a different md5 on every save). Serialise
    into memory, then write the bytes here.
    """
    with atomic_path(final) as tmp:
        tmp.write_bytes(data)


def write_torch(obj: Any, final: str | Path) -> None:
    """``torch.save(obj)`` to ``final``, atomically, through memory (:func:`write_bytes`)."""
    import torch  # here: most users of this module never save a torch object

    buf = io.BytesIO()
    torch.save(obj, buf)
    write_bytes(buf.getvalue(), final)


ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)
"""The date every entry of :func:`zip_with_fixed_times` carries (the zip format's first)."""


def zip_with_fixed_times(
    data: bytes, rewrite: Mapping[str, Callable[[bytes], bytes]] | None = None
) -> bytes:
    """Returns the zip archive ``data`` with every entry dated :data:`ZIP_EPOCH`: same
    entries, order and compression, and the same bytes, except the entries named in
    ``rewrite``, which pass through its function.

    SB3's ``model.save`` stamps some entries with the wall clock, so two saves of the
    same model differ. Hand-written because :mod:`zipfile` has no reproducible mode
    (no ``SOURCE_DATE_EPOCH``), and SB3 offers no hook for the entry dates.
    """
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(data)) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            fixed = zipfile.ZipInfo(info.filename, date_time=ZIP_EPOCH)
            fixed.compress_type = info.compress_type
            fixed.external_attr = info.external_attr
            body = src.read(info)
            if rewrite and info.filename in rewrite:
                body = rewrite[info.filename](body)
            dst.writestr(fixed, body)
    return out.getvalue()


def write_json(obj: Any, final: str | Path) -> None:
    """Write ``obj`` as indented, key-sorted JSON, atomically."""
    with atomic_path(final) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_parquet(df: pd.DataFrame, final: str | Path) -> None:
    """Write ``df`` as zstd parquet without the index, atomically (same bytes each time).

    Only text columns are dictionary-encoded. Numbers with few repeats gain nothing from
    a dictionary, and trying one costs time: for the 15M-row raw trajectories, plain
    numeric columns halve the write (7.9 s to 4.4 s here) and the file is 16 % smaller.
    """
    text = [str(c) for c in df.columns if not pd.api.types.is_numeric_dtype(df[c])]
    with atomic_path(final) as tmp:
        df.to_parquet(tmp, index=False, compression="zstd", use_dictionary=text or False)


def write_csv(df: pd.DataFrame, final: str | Path) -> None:
    """Write ``df`` as CSV without the index, atomically."""
    with atomic_path(final) as tmp:
        df.to_csv(tmp, index=False)


@contextlib.contextmanager
def staged_dir(final: str | Path) -> Iterator[Path]:
    """Yield an empty temporary directory; on success it replaces ``final`` whole.

    On any exception the temporary directory is removed and ``final`` is untouched. The
    swap is two renames (old away, new in), so ``final`` is briefly absent but never
    partial.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    os.chmod(tmp, 0o777 & ~_umask())
    old = final.with_name(f".{final.name}.old-{os.getpid()}")
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    shutil.rmtree(old, ignore_errors=True)
