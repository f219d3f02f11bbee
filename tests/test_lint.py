"""The library and the stages type-check (``make lint`` runs the same command)."""

from __future__ import annotations

import subprocess
import sys

from tests.helpers import REPO


def test_mypy_passes_on_the_library_and_the_stages() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", "taec", "stages"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
