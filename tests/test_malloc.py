"""taec.malloc: freed blocks stay in the process, so reallocating them costs no page faults."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from tests.helpers import REPO

# Allocate and free tensor-sized blocks as a gradient step does, then count the minor page
# faults of a second round; in a fresh process, so this test's own heap does not count.
_CHURN = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    from taec.malloc import keep_freed_memory
    if sys.argv[1] == "keep":
        assert keep_freed_memory()
    def churn():
        for _ in range(20):
            blocks = [np.ones(n << 20, dtype=np.uint8) for n in (5, 1, 3, 8, 2)]
            del blocks
    churn()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    churn()
    print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
    """
)


def _faults(mode: str) -> int:
    out = subprocess.run(
        [sys.executable, "-c", _CHURN, mode], cwd=REPO, capture_output=True, text=True, check=True
    )
    return int(out.stdout.strip())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_kept_memory_is_reused_without_page_faults() -> None:
    default, kept = _faults("default"), _faults("keep")
    # 20 rounds of 19 MiB are ~97k pages of 4 KiB: on this VM the default churn faults
    # ~56k of them in again (fewer where transparent huge pages back them); kept, the
    # second churn reuses the first's blocks
    assert kept < 1000, (kept, default)
    assert kept < default / 20 or default < 1000, (kept, default)
