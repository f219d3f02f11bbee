"""Keep freed memory in the process instead of handing it back to the kernel (glibc).

glibc's malloc serves a block above its mmap threshold (128 KiB at first, adapting up to
32 MiB) with its own ``mmap`` and unmaps it on ``free``, and it trims the heap's free top
beyond its trim threshold. A SAC gradient step allocates and frees tens of MiB of tensors
(the float batch of 64 BEVs alone is 5 MiB), so every step touched fresh pages again: a
1500-iteration highway TaEc-RL run took 1.4-6.9M minor page faults, and up to 12 % of its
time went to the kernel. With the thresholds raised it took 0.12M and ran 6-14 % faster,
with the same curve and metrics to the byte (``docs/measured/speed_10k/``).

Why by hand: glibc exposes this only as ``mallopt`` (or the ``GLIBC_TUNABLES`` variable,
which must be set before the process starts, so a stage or a Ray worker could not set it
for itself). Swapping in jemalloc or tcmalloc would need a system library and
``LD_PRELOAD`` at launch.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["keep_freed_memory"]

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3  # glibc's malloc.h
MMAP_THRESHOLD_BYTES = 32 << 20  # glibc's ceiling for it on 64-bit systems
TRIM_THRESHOLD_BYTES = 256 << 20
TOP_PAD_BYTES = 64 << 20


@functools.cache  # once a process: find_library runs ldconfig, and the setting holds
def keep_freed_memory() -> bool:
    """Raise glibc's mmap threshold to 32 MiB, its trim threshold to 256 MiB and its top
    pad to 64 MiB for this process. Returns True when glibc took all three, False where
    there is no glibc ``mallopt`` (macOS, musl): nothing changes there. Results do not
    depend on it; only where freed memory goes does."""
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    settings = (
        (_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
        (_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
        (_M_TOP_PAD, TOP_PAD_BYTES),
    )
    return all(mallopt(option, value) == 1 for option, value in settings)
