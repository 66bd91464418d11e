"""Keep freed array memory in the process instead of returning it to the system after every step.

A batched step allocates and frees the same large numpy temporaries again and again (the expert's rollout
over ``B x n`` problems: several MB per cost evaluation).  glibc's allocator serves blocks above its mmap
threshold with a fresh ``mmap`` and gives them back with ``munmap`` on free, so every step pays page faults
for memory it had a moment ago: a 1000-episode ``expert`` evaluation spent 38 s of its 186 s of CPU in
the kernel.  Raising the thresholds keeps those blocks in the heap for reuse.  It changes no number, only
where the memory comes from; on other C libraries it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""glibc's ``mallopt`` parameters (malloc.h)."""

KEEP_BYTES = 256 * 2**20
"""Blocks up to this size come from the heap and freed memory up to twice it stays there."""

_done = False


def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds once per process; whether it could (Linux with glibc)."""
    global _done
    if _done:
        return True
    if not sys.platform.startswith("linux"):
        return False
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    ok = all(
        mallopt(param, value) == 1
        for param, value in ((M_MMAP_THRESHOLD, KEEP_BYTES), (M_TRIM_THRESHOLD, 2 * KEEP_BYTES))
    )
    _done = ok
    return ok


__all__ = ["keep_freed_memory"]
