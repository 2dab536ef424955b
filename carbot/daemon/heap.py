"""Keep the C heap's memory for the next control cycle instead of giving it back to the kernel.

glibc's malloc returns the heap's top to the kernel once more than 128 KiB of it is free, and maps
bigger allocations fresh each time. A cycle's numpy temporaries are of that size (a scan's rays
laid into the room map: 0.3 MB), so every cycle faulted its pages in again: some 190 minor page
faults, 0.5 ms of a cycle's 7 ms on this machine (docs/daemon.md). The daemon's memory does not
grow by it: it holds its peak, which it reaches within the first cycles anyway.
"""

from __future__ import annotations

import ctypes
import logging

log = logging.getLogger(__name__)

M_TRIM_THRESHOLD = -1  # glibc's malloc.h
M_MMAP_THRESHOLD = -3
KEEP = 64 << 20        # bytes free at the heap's top before any goes back: more than the daemon ever frees
MAP_ABOVE = 32 << 20   # bytes: allocations at least this big are mapped fresh (none of a cycle's are)


def keep_heap() -> bool:
    """Set malloc's thresholds so a cycle's allocations reuse the pages of the last one. False (and
    nothing changed) where the C library is not glibc: the daemon runs as before, a little slower."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        log.debug("no mallopt in this C library: the heap is left to its defaults")
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return bool(mallopt(M_TRIM_THRESHOLD, KEEP)) and bool(mallopt(M_MMAP_THRESHOLD, MAP_ABOVE))
