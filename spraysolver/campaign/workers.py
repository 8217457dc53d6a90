"""How many runs a campaign may run at a time: ``--workers`` bounded by the cores and the
memory of the machine.

Every worker is a process of its own (a pool worker or a dask worker) holding Python,
numba and llvmlite (about ``WORKER_BYTES``, measured as 236 MB resident on the development
VM) and one run's state: its mesh (``case.rules.BYTES_PER_CELL`` per cell) and its parcels
(twice ``BYTES_PER_PARCEL`` each, for the sort's scratch), as the case checks count them.
Workers beyond the cores of this process's CPU affinity mask only wait for a core, and
workers whose memory exceeds the machine's get killed by the out-of-memory killer, so
``bound_workers`` lowers ``--workers`` to what both allow and says so in one line.
"""

from __future__ import annotations

import os

from spraysolver.campaign.jobs import Job
from spraysolver.case.load import load_case
from spraysolver.case.rules import BYTES_PER_CELL
from spraysolver.case.schema import Case
from spraysolver.spray.models import BYTES_PER_PARCEL

WORKER_BYTES = 256 * 2**20
"""Memory of a worker process before its run's state (B): 236 MB measured, rounded up."""


def run_bytes(case: Case) -> int:
    """Memory of one run's state (B): its cells and parcels (module docstring)."""
    cells = case.mesh.nx * (case.mesh.ny or 1)
    parcels = 0.0
    if case.spray is not None:
        per_source = case.parcels.scaling_rule().n_parcels(case.mesh.nx, case.mesh.dim)
        parcels = per_source * (len(case.spray.cloud) + len(case.spray.injector))
    return int(cells * BYTES_PER_CELL + parcels * 2 * BYTES_PER_PARCEL)


def affinity_cores() -> int:
    """The cores in this process's CPU affinity mask (``taskset``, a cgroup cpuset)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def bound_workers(requested: int, jobs: list[Job]) -> tuple[int, str]:
    """``requested`` workers lowered to the cores of the affinity mask, the runs to do and
    the machine's memory at ``WORKER_BYTES`` plus the largest run's state each; returns the
    number and, if it was lowered by cores or memory, a one-line note saying why."""
    cores = affinity_cores()
    memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    sizes: dict[tuple[str, str, int], int] = {}
    for job in jobs:
        key = (job.group, job.rule, job.nx)
        if key not in sizes:
            sizes[key] = run_bytes(load_case(job.case_dir, list(job.overrides)))
    per_worker = WORKER_BYTES + max(sizes.values(), default=0)
    by_memory = max(1, memory // per_worker)
    allowed = min(requested, cores, by_memory)
    if allowed == requested or allowed >= len(jobs):
        return min(requested, max(len(jobs), 1)), ""
    note = (
        f"--workers {requested} lowered to {allowed}: this process may use {cores} cores (its "
        f"CPU affinity mask) and the machine's {memory / 2**30:.3g} GiB hold {by_memory} "
        f"workers at about {per_worker / 2**30:.3g} GiB each"
    )
    return allowed, note
