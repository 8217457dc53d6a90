"""How many threads a run's kernels use, and how many cores this process may use.

The parallel kernels (the gas stage, the parcel step, the parcel sort) run on numba's
threading layer. Their work is split into pieces of a fixed size that does not depend on
the number of threads (rows bands of the mesh, chunks of parcels), and every sum over
pieces is taken in piece order, so a run's results are bit-identical for any thread count.

* ``usable_cores()``: the cores in this process's CPU affinity mask (``taskset``, a batch
  scheduler's cgroup cpuset), and no more than numba's thread pool (``NUMBA_NUM_THREADS``,
  by default the machine's CPU count).
* ``set_threads(n)``: the threads of the following kernel calls in this process; ``None``
  means ``usable_cores()``. More threads than cores are allowed up to ``NUMBA_NUM_THREADS``
  (they give the same results, more slowly).
* ``threads_for(pieces)``: fewer threads for a call with little work. Starting a parallel
  region costs 10-40 us on two threads of an idle machine, and up to a scheduler time slice
  (a few ms) when another process holds a core, so a kernel call with less work than
  ``pieces`` threads can share well runs on fewer (the result is the same).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import numba


def thread_limit() -> int:
    """The most threads a kernel can use in this process: numba's pool size
    (``NUMBA_NUM_THREADS``, fixed when numba is imported)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def usable_cores() -> int:
    """Cores this process may use: its CPU affinity mask, capped by ``thread_limit()``."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(int(cores or 1), thread_limit()))


def set_threads(n: int | None = None) -> int:
    """Use ``n`` threads (``None``: ``usable_cores()``) in the kernels called from now on;
    returns the number set. ``ValueError`` if ``n`` is not in ``1..thread_limit()``."""
    n = usable_cores() if n is None else int(n)
    limit = thread_limit()
    if not 1 <= n <= limit:
        raise ValueError(
            f"threads must be between 1 and {limit} (NUMBA_NUM_THREADS), not {n}"
        )
    numba.set_num_threads(n)
    return n


def threads() -> int:
    """The threads the kernels of this process use now."""
    return int(numba.get_num_threads())


@contextmanager
def threads_for(pieces: int) -> Iterator[int]:
    """Run the kernels of the block on ``min(threads(), pieces)`` threads (at least one);
    yields that number and restores the thread count after. ``pieces`` is how many
    threads the work can keep busy (e.g. cells / ``MIN_CELLS_PER_THREAD``)."""
    before = threads()
    n = max(1, min(before, int(pieces)))
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(before)
