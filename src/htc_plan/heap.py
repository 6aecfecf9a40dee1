"""The command's heap: glibc's malloc told to keep what the process has already touched.

A plan allocates and frees arrays of several MB each solver iteration (the Newton step's
Jacobian products, the trial points). glibc gives the top of its heap back to the system once
more than its trim threshold is free there, and the next iteration's arrays then fault their
pages in again: on the ten-minute sequence ~100,000 minor page faults, ~0.15 s of a 1.4 s
command, by how long each array happens to live (benchmarks/RESULTS.md). A top pad of 256 MB
(address space reserved with each growth of the heap, not memory until written) keeps them.
Only the htc-plan command asks for it (a library does not set its host's allocator); elsewhere
than glibc it does nothing.
"""

from __future__ import annotations

import ctypes

M_TOP_PAD = -2  # glibc's malloc.h
TOP_PAD_BYTES = 256 * 2**20


def keep_heap() -> bool:
    """Set glibc's M_TOP_PAD for this process; True where it took (glibc), False elsewhere."""
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own symbols: the C library's among them
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    return mallopt(M_TOP_PAD, TOP_PAD_BYTES) == 1
