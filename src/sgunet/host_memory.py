"""How the host process reuses the memory that freed tensors leave (no torch here: the CLI sets it
before torch is imported)."""
from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
MMAP_THRESHOLD = 32 << 20  # the most glibc's own dynamic threshold rises to on 64-bit machines
OPT_OUT = "SGUNET_HOST_MEMORY"  # =default leaves malloc and torch's allocator as they are


def keep_freed_host_memory() -> bool:
    """Let glibc's malloc reuse freed blocks instead of handing them back to the kernel, and back
    large tensors by transparent huge pages. Linux with glibc; elsewhere, or with the environment
    variable ``SGUNET_HOST_MEMORY=default``, a no-op. Returns whether malloc took the setting.

    glibc serves blocks above a threshold with ``mmap`` and unmaps them on ``free``; the threshold
    starts at 128 KiB and rises (to 32 MiB) as large blocks are freed, and the heap's top is
    trimmed past twice that. A model step's tensors can then be fresh pages every step, which the
    kernel faults in and zeroes: a rollout step of an 18,713-vertex plate after a 3,682-vertex one
    in the same process took 1.1M minor page faults and 5.1 s, against 3.1 s in a process that began
    with the large plate, and 3.4 s with this setting (``benchmarks/host_memory.py``). Here the
    threshold is fixed at 32 MiB and the heap is never trimmed, so blocks below it are reused;
    blocks above it still come from ``mmap`` (kept in the heap, a run near the machine's memory ran
    out of it) but with torch's ``THP_MEM_ALLOC_ENABLE=1`` in 2 MiB pages, 512 times fewer faults.
    That variable counts only if set before torch's first allocation (and in processes started from
    this one): call this before importing torch."""
    if os.environ.get(OPT_OUT) == "default" or not sys.platform.startswith("linux"):
        return False
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):  # not glibc (musl, ...): nothing to set
        return False
    os.environ.setdefault("THP_MEM_ALLOC_ENABLE", "1")
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, 2 ** 31 - 1))
