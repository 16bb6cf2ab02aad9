"""How the fused engine shares a sweep's variants among threads: whole BLOCKs of variants,
as many parts as there are threads, each part's compiled call (which releases the GIL) on a
thread of its own."""

from __future__ import annotations

import itertools
import os
import sys
from contextlib import nullcontext

from . import lanes

BLOCK = 16  # variants a thread steps together: their stages' chains of dependent operations
            # overlap in the processor (1.4x faster than one by one)
assert BLOCK % lanes.WIDTH == 0  # a stage's four lanes never reach into the next BLOCK


def count() -> int:
    """numba's number of threads (NUMBA_NUM_THREADS, numba.set_num_threads) where numba is
    imported, else $NUMBA_NUM_THREADS or the processors this process may run on."""
    numba = sys.modules.get("numba")
    if numba is not None and hasattr(numba, "get_num_threads"):
        return numba.get_num_threads()
    processors = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                  else os.cpu_count() or 1)
    return int(os.environ.get("NUMBA_NUM_THREADS") or processors)


def parts(variants: int) -> list[tuple[int, int]]:
    """The variants v0 .. v1-1 of each thread: whole BLOCKs, as many parts as there are
    threads (count) and blocks."""
    blocks = -(-variants // BLOCK)
    if blocks == 1:
        return [(0, variants)]
    threads = min(blocks, count())
    edges = [min(variants, BLOCK * (blocks * t // threads)) for t in range(threads + 1)]
    return list(itertools.pairwise(edges))


def pool(size: int):
    """Threads for the `size` parts of a run, or none for one part: concurrent.futures is
    imported only then (the usual run, of one part, needs none)."""
    if size < 2:
        return nullcontext()
    from concurrent.futures import ThreadPoolExecutor
    return ThreadPoolExecutor(size)
