"""Stage inputs checked before use: a missing or damaged upstream file costs one line.

A stage reading a truncated parquet used to end in a nine-frame pyarrow traceback, and a
model file with zeroed bytes was loaded and trained on silently (issue 17). Here each
input is read, or its container checked, up front; a problem stops the stage with exit
code 2 and one line naming the file, what is wrong and the DVC stage that rebuilds it,
before any output is touched (as :func:`taec.params.load_params_or_exit` does for
params).
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import pandas as pd

__all__ = [
    "InputError",
    "read_parquet_input",
    "zip_damage",
    "check_zip_input",
    "exit_on_input_error",
]


class InputError(Exception):
    """An unreadable stage input, reduced to one line."""


def _missing(path: Path, rebuild: str) -> InputError:
    return InputError(f"{path}: no such file (build it: {rebuild})")


def read_parquet_input(path: str | Path, rebuild: str) -> pd.DataFrame:
    """The table at ``path``; InputError naming ``rebuild`` (e.g. ``dvc repro generate``)
    when it is missing or not a readable parquet file."""
    path = Path(path)
    if not path.is_file():
        raise _missing(path, rebuild)
    try:
        return pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several types (ArrowInvalid, OSError, ...)
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"{path}: unreadable ({first}); rebuild it: {rebuild}") from e


def zip_damage(path: Path) -> str | None:
    """What is wrong with the zip container at ``path`` (torch ``model.pt``, SB3
    ``model.zip``), every member's CRC checked, e.g. ``"CRC mismatch in data/0"``; None
    when it is sound. ``path`` must exist."""
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
    except Exception as e:  # BadZipFile, zlib.error, OSError, EOFError, ...
        return str(e) or type(e).__name__
    return None if bad is None else f"CRC mismatch in {bad}"


def check_zip_input(path: str | Path, rebuild: str) -> None:
    """Check the zip container of a model file (:func:`zip_damage`). InputError naming
    ``rebuild`` when it is missing or damaged; returns None. A model with damaged weights
    would otherwise load and run."""
    path = Path(path)
    if not path.is_file():
        raise _missing(path, rebuild)
    damage = zip_damage(path)
    if damage is not None:
        raise InputError(f"{path}: damaged ({damage}); rebuild it: {rebuild}")


def exit_on_input_error(error: InputError) -> int:
    """Print ``error`` as one ``error: ...`` line on stderr; returns exit code 2."""
    print(f"error: {error}", file=sys.stderr)
    return 2
