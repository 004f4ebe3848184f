"""The pool of threads that `render(..., threads=N)` runs kernels on.

The kernels it runs let go of Python's lock (Numba's `nogil`): the depth buffer's bands
(`banded_depth_buffer.draw_bands`), the shading pass's rows (`shading.shade_rows`) and the shadow
maps' faces (`shadows.build_shadow_maps`). Each piece writes only its own part of the
buffers, so a frame comes out the same on any number of threads. Numba's own parallel
loops (`prange`) cannot take the shading's tuple of arrays into their body, so the
threads are Python's, one pool per thread count, kept for the process.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

_POOLS: dict[int, ThreadPoolExecutor] = {}
# a forked child has the pools' objects but not their threads: it starts its own
os.register_at_fork(after_in_child=_POOLS.clear)


def run(threads: int, work, items) -> list:
    """work(item) for every item, on `threads` threads (in this one where threads is 1),
    the results in the items' order."""
    if threads <= 1:
        return [work(item) for item in items]
    pool = _POOLS.get(threads)
    if pool is None:
        pool = _POOLS[threads] = ThreadPoolExecutor(threads, thread_name_prefix="crossrender")
    return list(pool.map(work, items))


def on_every_thread(work) -> list:
    """work() once on each thread of every pool, its results in a list: a barrier holds
    each call until all of its pool's have begun, so no thread takes two."""
    results = []
    for threads, pool in list(_POOLS.items()):
        barrier = threading.Barrier(threads, timeout=60.0)

        def held(_):
            barrier.wait()
            return work()

        results += list(pool.map(held, range(threads)))
    return results
