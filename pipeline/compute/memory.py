"""A computing process's allocator: the arrays a tile frees are reused by the next tile.

A tile's large arrays (the kernel's end states and the stored continuation states, 186² × 12
float64 = 3.3 MB each at the seed-10M map's tiles, and their mirror) are above glibc's threshold
for fresh memory maps, and dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536 (to
hand memory back to the system), which also fixes that threshold instead of letting it grow. So
every such array was a new mapping, page-faulted in as the kernel filled it and unmapped when it
was freed: about 0.5 ms a tile to unmap the states alone, and more in faults inside the kernel's
time (scripts/bench_tile_overhead.py; issue 21). `keep_freed_memory` serves allocations up to
32 MiB from the heap and keeps up to 64 MiB of it free for reuse: glibc's own ceiling for its
growing threshold, and twice it for trimming, as glibc's rule has it.
"""

from __future__ import annotations

import ctypes
import functools
import logging

__all__ = ["MMAP_THRESHOLD", "TRIM_THRESHOLD", "keep_freed_memory"]

logger = logging.getLogger(__name__)

MMAP_THRESHOLD = 32 << 20  # bytes: allocations above it get their own memory map
TRIM_THRESHOLD = 64 << 20  # bytes: free memory at the heap's top above it goes back
# mallopt's parameter numbers (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


@functools.cache
def keep_freed_memory() -> bool:
    """Set this process's allocator for tile work, once; whether it could (glibc only)."""
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the C library the process already runs on
    except (OSError, AttributeError):  # not glibc (macOS): its allocator stays as it is
        return False
    done = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    done &= mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
    if not done:
        logger.debug("mallopt refused the tile allocator's settings")
    return done
