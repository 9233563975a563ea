"""Allocator settings for long runs (glibc only; elsewhere nothing happens).

glibc's malloc serves a request above its *mmap threshold* with a fresh mapping that goes back to the system when
it is freed, and anything smaller from its heaps, which keep freed memory for reuse.  The threshold starts at
128 KiB but rises to the size of every large block freed (up to 32 MiB), so after the first steps of a run the
per-step arrays of a few MiB (N-sized temporaries, neighbour lists) come from the heaps and their memory is never
returned: the resident size stays near the largest step's.  :func:`tune_allocator` fixes the threshold (which also
disables the rise), so large arrays are always mapped and unmapped.

Measured on the Sedov blast (64^3, 2 threads, before the other memory savings of benchmarks/README.md): peak
resident memory 567-576 MiB untuned, 525 MiB with the 4 MiB threshold at the same run time (within the machine's
noise), 481 MiB with a 256 KiB threshold but 1.45x slower (page faults on every new array).
``EUNHA_MALLOC_TUNING=0`` leaves the allocator alone.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["MMAP_THRESHOLD", "release_free_memory", "tune_allocator"]

#: bytes above which glibc maps a block on its own (M_MMAP_THRESHOLD): 512k float64 values.  Lower thresholds
#: cost page faults on every new array (256 KiB: the Sedov blast below 1.45x slower); the N-sized per-step arrays
#: of a run up to ~5e5 particles stay in the reused heap
MMAP_THRESHOLD = 4 * 1024 * 1024
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False
_libc = None


def tune_allocator() -> bool:
    """Fix glibc's mmap threshold at :data:`MMAP_THRESHOLD` (once per process).  Returns whether it was set."""
    global _done
    if _done:
        return True
    if os.environ.get("EUNHA_MALLOC_TUNING", "1") == "0":
        return False
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
        libc.malloc_trim.argtypes = [ctypes.c_size_t]
    except (OSError, AttributeError):
        return False
    global _libc
    _libc = libc
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1 and mallopt(_M_TRIM_THRESHOLD, 2 * MMAP_THRESHOLD) == 1
    _done = ok
    return ok


def release_free_memory() -> None:
    """Give the free memory of glibc's heaps back to the system (``malloc_trim(0)``), before a step's largest
    allocations (the neighbour searches of a step in which most of the gas is active), so that memory freed
    earlier and kept for reuse does not add to the peak.  Nothing without :func:`tune_allocator`."""
    if _libc is not None:
        _libc.malloc_trim(0)
