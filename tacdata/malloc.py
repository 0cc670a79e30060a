"""Keep glibc from handing freed frame buffers back to the kernel after every video frame.

Decoding allocates and frees a few ~1 MB arrays per frame (RGB conversions, scaled views).
With glibc's default tuning, each free at the top of the heap can trim it (``brk``) and the
next frame faults the same pages back in, zeroed: a third of the CPU time of an analysis
went to the kernel that way. Fixing the thresholds keeps up to :data:`TRIM_THRESHOLD` bytes
of freed memory for reuse instead. Peak memory is unchanged: the pages were in use a frame
earlier.

Only on Linux with glibc, once per process, and never when the user has tuned ``malloc``
through the environment (``MALLOC_TRIM_THRESHOLD_``, ``MALLOC_MMAP_THRESHOLD_``) or set
``TACDATA_MALLOC_TUNING=0``.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "keep_freed_memory"]

#: Allocations below this size come from the heap, not from a fresh ``mmap`` each time.
MMAP_THRESHOLD = 32 * 1024 * 1024  # glibc's largest allowed value on 64-bit
#: Freed memory kept at the top of the heap before glibc returns it to the kernel.
TRIM_THRESHOLD = 256 * 1024 * 1024

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_USER_VARIABLES = ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TOP_PAD_")

_applied: bool | None = None


def keep_freed_memory() -> bool:
    """Apply the thresholds (idempotent); ``True`` when they are in effect."""
    global _applied
    if _applied is not None:
        return _applied
    _applied = False
    if (
        not sys.platform.startswith("linux")
        or os.environ.get("TACDATA_MALLOC_TUNING", "1") == "0"
        or any(v in os.environ for v in _USER_VARIABLES)
    ):
        return False
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):  # musl or another libc: leave it alone
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _applied = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )
    return _applied
