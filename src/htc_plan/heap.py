"""The command's heap: glibc's malloc told to keep what the process has already touched.

A plan allocates and frees arrays of several MB each solver iteration (the Newton step's
Jacobian products, the trial points). glibc gives the top of its heap back to the system once
more than its trim threshold is free there, and the next iteration's arrays then fault their
pages in again: on the ten-minute sequence ~100,000 minor page faults, ~0.15 s of a 1.4 s
command, by how long each array happens to live (benchmarks/RESULTS.md). Fixed thresholds keep
them: blocks up to 32 MB come from the heap (each larger one is its own mapping, faulted in anew
each time), and up to 256 MB free at its top stays there. (Setting either turns off glibc's
own adjustment of both, so both are set.)
Only the htc-plan command asks for it (a library does not set its host's allocator); elsewhere
than glibc it does nothing.
"""

from __future__ import annotations

import ctypes

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
TRIM_BYTES = 256 * 2**20  # free memory at the heap's top kept up to this much
MMAP_BYTES = 32 * 2**20  # blocks up to this size from the heap, not each its own mapping (glibc's most)


def keep_heap() -> bool:
    """Set glibc's trim and mmap thresholds for this process; True where both took (glibc),
    False elsewhere."""
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own symbols: the C library's among them
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(M_TRIM_THRESHOLD, TRIM_BYTES) == 1 and mallopt(M_MMAP_THRESHOLD, MMAP_BYTES) == 1
