"""How many threads a run's kernels use, how many cores this process may use, and the
threads that run them.

The kernels are numba functions compiled with ``nogil=True``: called from a Python thread
they run without the interpreter lock, so several threads run kernels at once. A kernel
that can be shared takes, as its last two arguments, a range ``first, end`` of pieces of
its work (rows of the mesh, chunks of parcels), and ``run_pieces`` calls it on contiguous
ranges of pieces from a pool of threads. The pieces are fixed by the kernel (a row, a
chunk of ``CHUNK`` parcels), never by the thread count, and every piece writes its own
results (every sum over pieces is taken afterwards, in piece order), so a run's results are
bit-identical for any number of threads.

* ``usable_cores()``: the cores in this process's CPU affinity mask (``taskset``, a batch
  scheduler's cgroup cpuset), and no more than ``thread_limit()``.
* ``thread_limit()``: ``NUMBA_NUM_THREADS`` (numba's setting for its own threads, read when
  numba is imported; by default the machine's CPU count).
* ``set_threads(n)``: the threads of the following kernel calls in this process; ``None``
  means ``usable_cores()`` (the default). More threads than cores are allowed up to
  ``thread_limit()`` (they give the same results, more slowly).
* ``threads_for(pieces)``: fewer threads for work that cannot keep more busy. Handing work
  to another thread costs about 20-50 us on an idle machine, and up to a scheduler time
  slice (a few ms) when another process holds the core.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager

import numba

_chosen: list[int | None] = [None]
"""The thread count set by ``set_threads`` (``None``: ``usable_cores()``)."""
_pool: list[ThreadPoolExecutor] = []


def thread_limit() -> int:
    """The most threads the kernels may use in this process: ``NUMBA_NUM_THREADS``."""
    return int(numba.config.NUMBA_NUM_THREADS)


def thread_limit_source() -> str:
    """What sets ``thread_limit()``, for messages: ``NUMBA_NUM_THREADS`` when the user set
    it, else numba's default for it, the cores of this process's CPU affinity mask."""
    if os.environ.get("NUMBA_NUM_THREADS"):
        return "NUMBA_NUM_THREADS"
    return "the cores in this process's CPU affinity mask"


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
            f"threads must be between 1 and {limit} ({thread_limit_source()}), not {n}"
        )
    _chosen[0] = n
    return n


def threads() -> int:
    """The threads the kernels of this process use now."""
    return usable_cores() if _chosen[0] is None else _chosen[0]


@contextmanager
def threads_for(pieces: int) -> Iterator[int]:
    """Run the kernels of the block on ``min(threads(), pieces)`` threads (at least one);
    yields that number and restores the thread count after."""
    before = _chosen[0]
    n = max(1, min(threads(), int(pieces)))
    _chosen[0] = n
    try:
        yield n
    finally:
        _chosen[0] = before


LIGHT_CELLS = 65536
"""Cells a light gas kernel (a few ns per cell: the ``U0`` copy, the primitives, the sum of
the deposition windows) needs per thread before a second thread pays: handing a range to
another thread costs 40-60 us here (an empty ``run_pieces``: 1.2 us on one thread, 40 us on
two). Measured on the 2-core machine: the primitives of 128 x 64 cells take 23 us on one
thread and 91 us on two, of 256^2 193 and 222 us, of 512^2 533 and 311 us."""
LIGHT_PARCELS = 8192
"""Parcels a light parcel kernel (the boundary pass, the liquid densities, the sort's
gathers and cell search) needs per thread: the boundary part of a step costs about 17 ns per
parcel (0.29 ms for 16,384 parcels on one thread), so a second thread saves more than a
hand-off from about 6,000 parcels each."""


def light_rows(row_cells: int) -> int:
    """The ``grain`` of a light gas kernel cut into rows of ``row_cells`` cells: the rows
    that hold ``LIGHT_CELLS`` cells (rounded up)."""
    return -(-LIGHT_CELLS // row_cells)


def run_pieces(
    kernel: Callable, pieces: int, *args, tasks_per_thread: int = 1, grain: int = 1
) -> None:
    """``kernel(*args, first, end)`` over the pieces ``0 .. pieces - 1``, cut into
    contiguous ranges, on ``threads()`` threads (this one among them), but no more than
    ``pieces // grain`` (``grain``: the fewest pieces worth a thread, see ``LIGHT_CELLS``):
    each thread takes the next range not yet taken until none is left, so with
    ``tasks_per_thread`` above 1 a thread that is done early helps with the rest (for
    pieces of uneven cost). An exception in any range is raised here, after every thread
    has stopped. The pieces write their own results, so the thread count never changes
    them."""
    n = min(threads(), max(1, pieces // grain))
    if n <= 1:
        if pieces > 0:
            kernel(*args, 0, pieces)
        return
    tasks = min(pieces, n * tasks_per_thread)
    bounds = [pieces * k // tasks for k in range(tasks + 1)]
    taken = itertools.count()  # next() is atomic under the interpreter lock

    def work() -> None:
        while (k := next(taken)) < tasks:
            kernel(*args, bounds[k], bounds[k + 1])

    if not _pool:
        _pool.append(ThreadPoolExecutor(thread_limit(), thread_name_prefix="spraysolver"))
    helpers = [_pool[0].submit(work) for _ in range(n - 1)]
    try:
        work()
    finally:
        for helper in helpers:
            helper.exception()  # wait for every thread, whatever happened in this one
    for helper in helpers:
        helper.result()
