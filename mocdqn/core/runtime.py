"""Process-wide settings that make training fast on a CPU.

glibc's malloc serves every block over its mmap threshold (128 KiB at first) with a fresh
``mmap`` and gives it back with ``munmap`` when freed, and trims the heap top whenever 128 KiB
lie free there. A training step allocates and frees tensors of a few MB many times (a batch of
distributions over a thousand joint atoms is 64 x 4 x 1014 floats), so every step page-faults
its memory in again from the kernel: on this project's benchmarks that is most of the time of
a projection or a softmax (``benchmarks/throughput.py`` measures it). Raising both thresholds
keeps freed blocks in the heap for reuse, as jemalloc or tcmalloc would.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

#: Blocks up to this size come from the heap and go back to it when freed (glibc's own ceiling).
MMAP_THRESHOLD = 32 * 1024 * 1024
#: Free memory at the heap's top is returned to the system only beyond this.
TRIM_THRESHOLD = 1024 * 1024 * 1024
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3

_state: dict[str, bool] = {}


def tune_allocator() -> bool:
    """Raise glibc's mmap and trim thresholds once per process; True if they are in effect.

    Does nothing (and returns False) off glibc, or with ``MOCDQN_MALLOC_TUNING=0`` in the
    environment (for measuring the difference).
    """
    if "tuned" in _state:
        return _state["tuned"]
    tuned = False
    if os.environ.get("MOCDQN_MALLOC_TUNING", "1") != "0" and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            mallopt = getattr(libc, "mallopt", None)
            if mallopt is not None:
                tuned = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
        except OSError:
            tuned = False
    _state["tuned"] = tuned
    return tuned
