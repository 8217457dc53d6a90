"""Running a campaign: the list of runs, the executors, resuming, and the gathered metrics.

Every run is a pure function of (base case, overrides, seed): ``run_job`` loads the case
with ``spraysolver.config.load_case`` and runs ``Simulation(case).run`` into its own
directory, so the results do not depend on the executor, the number of workers or the order
in which runs finish (the gathering step reads the files in a fixed order).

Layout of ``DIR``::

    DIR/runs/<rule>/nx<NX>/seed<S>/{fields.nc, run.json}
    DIR/reference/<name>/nx<NX>/seed<S>/{fields.nc, run.json}
    DIR/campaign.nc

A run counts as done, and is not run again, when its ``run.json`` says ``completed`` and its
``fields.nc`` opens and holds the very case the campaign asks for (its ``case_toml``
attribute equals the resolved case), so a killed campaign resumes where it stopped and an
edited campaign file reruns exactly the runs it changed.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import sys
import time as wallclock
from collections.abc import Callable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from spraysolver.campaign.schema import Campaign, ParcelRule, run_overrides, seed_list
from spraysolver.config import load_case, toml_value
from spraysolver.output import FIELDS_FILE, OUTPUT_FILES, RUN_FILE, write_run_json

CAMPAIGN_NC = "campaign.nc"


@dataclass(frozen=True)
class Job:
    """One run of a campaign: where it goes and the ``--set`` overrides that define it."""

    group: str
    """``runs`` or ``reference``."""
    rule: str
    nx: int
    seed: int
    case_dir: str
    overrides: tuple[str, ...]
    out_dir: str

    @property
    def label(self) -> str:
        """``runs/<rule>/nx<NX>/seed<S>``, the directory relative to the campaign output."""
        return f"{self.group}/{self.rule}/nx{self.nx}/seed{self.seed}"


@dataclass(frozen=True)
class JobResult:
    """What became of a run: ``completed``, ``skipped`` (done before) or ``failed``."""

    label: str
    status: str
    reason: str = ""
    wall_time_s: float = 0.0


def jobs_of(campaign: Campaign, case_dir: Path, out: Path) -> list[Job]:
    """Every run of the campaign, reference runs first (the metrics need them all)."""
    base = load_case(case_dir, [f"{k}={toml_value(v)}" for k, v in campaign.set.items()])
    mesh = base.mesh
    ref = campaign.reference

    def make(group: str, rule: ParcelRule, nx: int, seed: int) -> Job:
        sets = run_overrides(campaign, rule, nx, seed, mesh.dim, mesh.nx, mesh.ny)
        where = out / group / rule.name / f"nx{nx}" / f"seed{seed}"
        return Job(group, rule.name, nx, seed, str(case_dir), tuple(sets), str(where))

    jobs = [make("reference", ref, ref.nx, s) for s in seed_list(ref)]
    for rule in campaign.rule:
        for nx in rule.levels or campaign.levels:
            jobs += [make("runs", rule, nx, s) for s in seed_list(campaign)]
    return jobs


def is_done(job: Job) -> bool:
    """True when ``job`` completed before and its output holds the case it asks for."""
    import netCDF4

    out = Path(job.out_dir)
    try:
        record = json.loads((out / RUN_FILE).read_text(encoding="utf-8"))
        if record.get("status") != "completed":
            return False
        with netCDF4.Dataset(out / FIELDS_FILE) as ds:
            stored = ds.getncattr("case_toml")
            last = float(ds["time"][-1])
    except (OSError, ValueError, KeyError, AttributeError, IndexError):
        return False
    case = load_case(job.case_dir, list(job.overrides))
    return stored == case.to_toml() and last == case.time.end


def run_job(job: Job) -> JobResult:
    """Run one job in this process (the worker function of every executor).

    Outputs of an earlier, unfinished attempt are removed first. A failure of any kind is
    returned, not raised, and ``run.json`` says ``failed`` with the reason.
    """
    from spraysolver.simulation import RunFailure, Simulation

    out = Path(job.out_dir)
    t0 = wallclock.perf_counter()
    for name in OUTPUT_FILES:
        if (out / name).is_file():
            (out / name).unlink()
    try:
        case = load_case(job.case_dir, list(job.overrides))
        Simulation(case).run(out, case_dir=Path(job.case_dir))
    except RunFailure as failure:  # run.json already says failed, with the reason
        return JobResult(job.label, "failed", str(failure), wallclock.perf_counter() - t0)
    except Exception as err:  # noqa: BLE001 - any error of one run must not stop the others
        reason = f"{type(err).__name__}: {err}"
        out.mkdir(parents=True, exist_ok=True)
        write_run_json(out, {"status": "failed", "reason": reason, "overrides": job.overrides})
        return JobResult(job.label, "failed", reason, wallclock.perf_counter() - t0)
    return JobResult(job.label, "completed", "", wallclock.perf_counter() - t0)


def default_workers() -> int:
    """CPUs this process may use: each run is one single-threaded process."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def execute(
    jobs: list[Job],
    workers: int = 1,
    scheduler: str | None = None,
    local_cluster: bool = False,
) -> Iterator[JobResult]:
    """Run ``jobs`` and yield each result as it finishes.

    One worker and no dask: in this process, in order. Several workers: a
    ``ProcessPoolExecutor`` with the ``spawn`` start method (no state inherited from this
    process, no fork after numba's threads). ``scheduler`` (an address such as
    ``tcp://host:8786``) or ``local_cluster``: ``dask.distributed``, one single-threaded
    worker process per run slot; the workers must see the same file system.
    """
    if scheduler is not None or local_cluster:
        yield from _dask(jobs, workers, scheduler)
    elif workers <= 1:
        for job in jobs:
            yield run_job(job)
    else:
        yield from _pool(jobs, workers)


POOL_ATTEMPTS = 3
"""Times a run is submitted to a process pool whose worker died (killed by the OS or a
user) before it is recorded as failed."""


def _pool(jobs: list[Job], workers: int) -> Iterator[JobResult]:
    """Run ``jobs`` on a ``spawn`` process pool. A worker that dies breaks the pool and
    every run not finished in it: those runs go to a new pool, up to ``POOL_ATTEMPTS``
    times each (a run that kills its worker every time is then recorded as failed, and
    the others complete)."""
    context = multiprocessing.get_context("spawn")
    attempts = dict.fromkeys((job.label for job in jobs), 0)
    pending = list(jobs)
    while pending:
        retry = []
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_job, job): job for job in pending}
            for future in cf.as_completed(futures):
                job = futures[future]
                if isinstance(future.exception(), BrokenProcessPool):
                    attempts[job.label] += 1
                    if attempts[job.label] < POOL_ATTEMPTS:
                        retry.append(job)
                        continue
                yield _result(future, job)
        pending = retry


def _result(future, job: Job) -> JobResult:
    try:
        return future.result()
    except Exception as err:  # noqa: BLE001 - e.g. a worker killed by the OS
        return JobResult(job.label, "failed", f"worker lost: {type(err).__name__}: {err}")


def _dask(jobs: list[Job], workers: int, scheduler: str | None) -> Iterator[JobResult]:
    from distributed import Client, LocalCluster, as_completed

    if scheduler is not None:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    try:
        futures = {client.submit(run_job, job, key=job.label, pure=False): job for job in jobs}
        for future in as_completed(list(futures)):
            yield _result(future, futures[future])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_campaign(
    campaign: Campaign,
    case_dir: Path,
    out: Path,
    campaign_text: str,
    workers: int = 1,
    scheduler: str | None = None,
    local_cluster: bool = False,
    report: Callable[[JobResult, int, int], None] | None = None,
) -> list[JobResult]:
    """Run every job not already done, then write ``out/campaign.nc``; return all results.

    ``report(result, done, total)`` is called once per run (skipped ones included).
    """
    from spraysolver.campaign.gather import write_campaign_nc

    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(campaign, case_dir, out)
    results: list[JobResult] = []
    pending = []
    for job in jobs:
        if is_done(job):
            results.append(JobResult(job.label, "skipped"))
            if report is not None:
                report(results[-1], len(results), len(jobs))
        else:
            pending.append(job)
    for result in execute(pending, workers, scheduler, local_cluster):
        results.append(result)
        if report is not None:
            report(result, len(results), len(jobs))
    failed = {r.label: r.reason for r in results if r.status == "failed"}
    write_campaign_nc(campaign, case_dir, out, jobs, failed, campaign_text)
    return results


class Progress:
    """A tqdm bar on an interactive terminal, else one line per finished run on stdout."""

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(unit="run", desc="campaign")

    def __call__(self, result: JobResult, done: int, total: int) -> None:
        """Show one finished (or skipped) run."""
        if self.bar is not None:
            self.bar.total = total
            self.bar.update(1)
            if result.status == "failed":
                self.bar.write(f"failed {result.label}: {result.reason}")
            return
        line = f"[{done}/{total}] {result.label} {result.status}"
        if result.status == "completed":
            line += f" in {result.wall_time_s:.2f} s"
        elif result.status == "failed":
            line += f": {result.reason}"
        print(line, file=self.stream, flush=True)

    def close(self) -> None:
        """Close the bar, if any."""
        if self.bar is not None:
            self.bar.close()
