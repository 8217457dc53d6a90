"""Running a campaign: the executors, resuming, and the gathered metrics.

Every run is a pure function of (base case, overrides, seed): ``run_job`` loads the case
with ``spraysolver.case.load.load_case`` and runs ``Simulation(case).run`` into its own
directory (``campaign.jobs`` says which runs and where), so the results do not depend on
the executor, the number of workers or the order in which runs finish (the gathering step
reads the files in a fixed order). The runs start most expensive first, each with the
threads ``campaign.schedule`` gives it.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time as wallclock
from collections.abc import Callable, Iterator
from dataclasses import replace
from multiprocessing.connection import wait
from pathlib import Path

from spraysolver import startup
from spraysolver.campaign import cost
from spraysolver.campaign.jobs import Job, JobResult, jobs_of, unverified
from spraysolver.campaign.schedule import Planned, Schedule
from spraysolver.campaign.schema import Campaign
from spraysolver.campaign.workers import bound_workers
from spraysolver.case.errors import BadInput, toml_value
from spraysolver.case.load import load_case
from spraysolver.case.rules import output_bytes
from spraysolver.dirlock import DirectoryLock
from spraysolver.outdir import check_disk as check_disk_space
from spraysolver.output import run_files, write_run_json
from spraysolver.run.display import duration


def run_job(job: Job, threads: int | None = None) -> JobResult:
    """Run one job in this process (the worker function of every executor), its kernels on
    ``threads`` threads (``spraysolver.threads.set_threads``; ``None`` leaves them as they are).

    Outputs of an earlier, unfinished attempt are removed first; the run directory is
    locked while the run goes (``spraysolver.dirlock``). A failure of any kind is returned,
    not raised, and ``run.json`` says ``failed`` with the reason. A run stopped by SIGINT or
    SIGTERM is returned as ``interrupted`` (its checkpoint is written; the campaign stops).
    """
    from spraysolver.run.driver import run_simulation
    from spraysolver.run.handler import Interrupted
    from spraysolver.simulation import RunFailure, Simulation
    from spraysolver.threads import set_threads

    out = Path(job.out_dir)
    t0 = wallclock.perf_counter()
    try:
        if threads is not None:
            set_threads(threads)
        out.mkdir(parents=True, exist_ok=True)
        with DirectoryLock(out, "campaign run"):
            for name in run_files(out):
                (out / name).unlink()
            case = load_case(job.case_dir, list(job.overrides))
            run_simulation(Simulation(case), out, case_dir=Path(job.case_dir))
    except (Interrupted, startup.StartupSignal) as stop:  # the latter before its first step
        return JobResult(
            job.label, "interrupted", str(stop), wallclock.perf_counter() - t0, stop.signal
        )
    except RunFailure as failure:  # run.json already says failed, with the reason
        return JobResult(job.label, "failed", str(failure), wallclock.perf_counter() - t0)
    except Exception as err:  # noqa: BLE001 - any error of one run must not stop the others
        reason = f"{type(err).__name__}: {err}"
        if not isinstance(err, BadInput):  # a locked directory is another process's
            write_run_json(out, {"status": "failed", "reason": reason, "overrides": job.overrides})
        return JobResult(job.label, "failed", reason, wallclock.perf_counter() - t0)
    return JobResult(job.label, "completed", "", wallclock.perf_counter() - t0)


class CampaignInterrupted(BaseException):
    """SIGINT or SIGTERM stopped a campaign (``signal`` is its number); the runs that had
    completed stay valid and ``campaign run`` continues from them. Like
    ``KeyboardInterrupt`` it is not an ``Exception``, so that no run's error handling
    swallows it."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signal = signum


class _RaiseOnSignal:
    """Within the block, the first SIGINT, SIGTERM or SIGHUP raises ``CampaignInterrupted`` in the
    main thread (later ones are only recorded, so that the clean-up is not cut short); the
    previous handlers are restored on exit. A run in this process installs its own handlers
    (``run.driver``) while it steps and returns ``interrupted``."""

    SIGNALS = startup.SIGNALS

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, _frame) -> None:
        if self.signal is None:
            self.signal = signum
            raise CampaignInterrupted(signum)

    def __enter__(self) -> _RaiseOnSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def default_workers(threads: int | None = None) -> int:
    """Runs at a time by default: the usable cores (``spraysolver.threads.usable_cores``),
    over ``threads`` when every run has that many."""
    from spraysolver.threads import usable_cores

    return max(1, usable_cores() // (threads or 1))


def execute(
    schedule: Schedule,
    scheduler: str | None = None,
    local_cluster: bool = False,
) -> Iterator[JobResult]:
    """Run the pending runs of ``schedule`` and yield each result as it finishes.

    One worker and no dask: in this process, one after the other. Several workers: a pool
    of ``spawn`` worker processes (no state inherited from this process, no fork after
    numba's threads; ``_pool``). In both, the runs start in the schedule's order with its
    threads. ``scheduler`` (an address such as ``tcp://host:8786``) or ``local_cluster``:
    ``dask.distributed``, one single-threaded worker process per run slot, the runs
    submitted with decreasing priority in the schedule's order (the workers must see the
    same file system; dask places the runs, so each gets one thread unless the schedule
    fixes them). A run stopped by a signal raises ``CampaignInterrupted`` after it is
    yielded (in the caller's main thread, SIGINT and SIGTERM raise it wherever the campaign
    is, see ``run_campaign``).
    """
    if scheduler is not None or local_cluster:
        results = _dask(schedule, scheduler)
    elif schedule.workers <= 1:
        results = _in_process(schedule)
    else:
        results = _pool(schedule)
    for result in results:
        yield result
        if result.status == "interrupted":
            raise CampaignInterrupted(result.signal or signal.SIGTERM)


def _in_process(schedule: Schedule) -> Iterator[JobResult]:
    """Run the schedule's runs in this process, one after the other; the kernels' threads
    are put back as they were afterwards."""
    from spraysolver.threads import set_threads, threads

    before = threads()
    try:
        while (item := schedule.start(1, wallclock.monotonic())) is not None:
            result = run_job(*item)
            schedule.finish(result)
            yield result
    finally:
        set_threads(before)


POOL_ATTEMPTS = 3
"""Times a run is started on a pool worker that then dies (killed by the OS or a user)
before it is recorded as failed; only the runs that were on the dead worker are charged."""

SHUTDOWN_S = 120.0
"""How long an interrupted pool waits for its workers to checkpoint and exit before it
kills them."""


def _die_with_parent(parent: int) -> None:
    """Make this worker receive SIGTERM when its parent process dies, however it dies
    (Linux ``prctl(PR_SET_PDEATHSIG)``), and exit now if the parent is already gone."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the orphan check below still runs
        pass
    if os.getppid() != parent:
        os._exit(1)


def _worker(connection, parent: int) -> None:
    """A pool worker: run the ``(job, threads)`` sent to it, one at a time, until told to
    stop."""
    _die_with_parent(parent)
    try:
        while (item := connection.recv()) is not None:
            result = run_job(*item)
            connection.send(result)
            if result.status == "interrupted":
                break  # a signal reached this worker: it stops with its driver
    except (KeyboardInterrupt, EOFError, BrokenPipeError, ConnectionResetError):
        pass  # Ctrl-C while idle, or the driver is gone: nothing to hand back


class _Slot:
    """One worker process of the pool, its end of the pipe and the job it is running."""

    def __init__(self, context) -> None:
        self.connection, theirs = context.Pipe()
        self.process = context.Process(target=_worker, args=(theirs, os.getpid()), daemon=True)
        self.process.start()
        theirs.close()
        self.job: Job | None = None

    def stop(self, deadline: float) -> None:
        """Ask an idle worker to exit, and a busy one to checkpoint (SIGTERM) and exit;
        kill it at ``deadline``."""
        try:
            if self.job is not None and self.process.pid is not None:
                os.kill(self.process.pid, signal.SIGTERM)
            self.connection.send(None)  # read once the interrupted run has returned
        except OSError:
            pass
        self.process.join(max(0.0, deadline - wallclock.monotonic()))
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.connection.close()


def _pool(schedule: Schedule) -> Iterator[JobResult]:
    """Run the schedule's runs on ``schedule.workers`` ``spawn`` processes, each fed one
    ``(job, threads)`` at a time over its own pipe, in the schedule's order; a worker stays
    idle while the schedule has no free core for the next run. A worker that dies (its
    process sentinel fires with no result) costs only its own run an attempt: the run goes
    back among the pending runs, up to ``POOL_ATTEMPTS`` times (a run that kills its worker
    every time is then recorded as failed), a new worker takes the dead one's place, and the
    other workers carry on. Workers die with the driver (``_die_with_parent``); if the
    driver is interrupted (an exception, such as ``CampaignInterrupted``, reaches here),
    busy workers get SIGTERM, checkpoint their run and exit, idle ones are told to stop, and
    the exception goes on."""
    context = multiprocessing.get_context("spawn")
    attempts = dict.fromkeys((job.label for job in schedule.order()), 0)
    slots = [_Slot(context) for _ in range(min(schedule.workers, len(attempts)))]
    try:
        while schedule.pending or any(slot.job is not None for slot in slots):
            for n, slot in enumerate(slots):
                if slot.job is not None:
                    continue
                if not slot.process.is_alive():  # died while idle: nothing to charge
                    slot.connection.close()
                    slots[n] = slot = _Slot(context)
                idle = sum(s.job is None for s in slots)
                item = schedule.start(idle, wallclock.monotonic())
                if item is None:
                    break
                try:
                    slot.connection.send(item)
                except OSError:  # died just now; the next pass replaces it
                    schedule.requeue(item[0])
                    continue
                slot.job = item[0]
            busy = [slot for slot in slots if slot.job is not None]
            if not busy:
                continue
            ready = wait([s.connection for s in busy] + [s.process.sentinel for s in busy])
            for slot in busy:
                if slot.connection in ready or slot.process.sentinel in ready:
                    result = _receive(slot, attempts, schedule)
                    if result is not None:
                        schedule.finish(result)
                        yield result
    finally:
        deadline = wallclock.monotonic() + SHUTDOWN_S
        for slot in slots:
            slot.stop(deadline)


def _receive(slot: _Slot, attempts: dict[str, int], schedule: Schedule) -> JobResult | None:
    """The result a worker sent, or, when the worker died (its end of the pipe closed or its
    process ended with no result sent), None after putting its job back in the schedule (a
    failed result once the job used up its attempts). The job stays on the slot until one
    or the other is settled, so that no run is lost however the two wake-ups interleave."""
    job = slot.job
    try:
        if slot.connection.poll():
            result = slot.connection.recv()
            slot.job = None
            return result
    except (EOFError, OSError):
        pass  # the worker's end closed: it is gone or going
    else:
        if slot.process.sentinel not in wait([slot.process.sentinel], 0):
            return None  # nothing to read yet, and the worker still runs
    slot.process.join(SHUTDOWN_S)  # it is exiting: its end of the pipe is closed
    if slot.process.is_alive():
        slot.process.kill()
        slot.process.join()
    slot.job = None
    attempts[job.label] += 1
    if attempts[job.label] < POOL_ATTEMPTS:
        schedule.requeue(job)
        return None
    return JobResult(
        job.label,
        "failed",
        f"worker lost: its process died (exit code {slot.process.exitcode}) on each of "
        f"{POOL_ATTEMPTS} attempts",
    )


def _result(future, job: Job) -> JobResult:
    try:
        return future.result()
    except Exception as err:  # noqa: BLE001 - e.g. a worker killed by the OS
        return JobResult(job.label, "failed", f"worker lost: {type(err).__name__}: {err}")


QUIET_WORKERS = {"DASK_LOGGING__DISTRIBUTED": "critical"}
"""The environment of a LocalCluster's worker processes: their log is dask's account of its
own scheduling (a cancelled task, a worker shut down, and, when a Ctrl-C closes the
cluster, the heartbeat that found the scheduler gone, which distributed logs as an error),
not news to the user. The user gets one line per run from the campaign, and a run that
fails in a worker comes back as that run's failure with its reason."""


@contextlib.contextmanager
def _children_ignore_sigint() -> Iterator[None]:
    """Ignore SIGINT while a LocalCluster starts its processes, so that they inherit the
    ignored disposition (Python keeps an inherited SIG_IGN): a Ctrl-C at the terminal goes
    to the whole process group, and the workers would each print a KeyboardInterrupt
    traceback while this process, which handles it, closes the cluster anyway. A Ctrl-C in
    the second or two the cluster takes to start is lost; the next one stops the campaign."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _dask(schedule: Schedule, scheduler: str | None) -> Iterator[JobResult]:
    """Run the schedule on ``scheduler``, or on a LocalCluster of ``schedule.workers``
    single-threaded worker processes started here (``QUIET_WORKERS``). When the campaign
    is stopped (``CampaignInterrupted``, any exception) the runs left are cancelled and the
    cluster closed with dask's logging silenced, so that the user sees the campaign's one
    line, not dask's account of the shutdown."""
    import dask
    from distributed import Client, LocalCluster, as_completed

    client = cluster = None
    futures = {}
    log = logging.getLogger("distributed")
    level = log.level
    try:
        if scheduler is not None:
            client = Client(scheduler)
        else:
            spawn_env = dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {}
            spawn_env = {**spawn_env, **QUIET_WORKERS}
            with (
                dask.config.set({"distributed.nanny.pre-spawn-environ": spawn_env}),
                _children_ignore_sigint(),
            ):
                cluster = LocalCluster(
                    n_workers=schedule.workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
            client = Client(cluster)
        jobs = schedule.order()
        threads = schedule.threads or 1
        for n, job in enumerate(jobs):
            future = client.submit(
                run_job, job, threads, key=job.label, pure=False, priority=len(jobs) - n
            )
            futures[future] = job
        for future in as_completed(list(futures)):
            result = _result(future, futures[future])
            schedule.finish(result)
            yield result
    except BaseException:
        log.setLevel(logging.CRITICAL)
        raise
    finally:
        if futures:  # an interrupted campaign: nothing more runs on the cluster
            client.cancel(list(futures))
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        log.setLevel(level)


def run_campaign(
    campaign: Campaign,
    case_dir: Path,
    out: Path,
    campaign_text: str,
    workers: int = 1,
    scheduler: str | None = None,
    local_cluster: bool = False,
    report: Callable[[JobResult, int, int, float | None], None] | None = None,
    threads: int | str | None = None,
    note: Callable[[str], None] | None = None,
) -> list[JobResult]:
    """Run every job not already done, then write ``out/campaign.nc``; return all results.

    The runs start most expensive first, with ``threads`` threads each (``"auto"``: the
    allotment of ``campaign.schedule``; ``None``: the campaign file's ``threads``).
    ``report(result, done, total, seconds_left)`` is called once per run (skipped ones
    included; ``seconds_left`` is the estimated wall time to the end, ``None`` before the
    runs are estimated). ``workers`` is lowered to what the cores and the memory allow
    (``campaign.workers.bound_workers``, with a note on stderr; not for an external
    ``scheduler``). ``out`` is locked for the campaign's lifetime
    (``spraysolver.dirlock``): a second campaign or run there is refused. SIGINT or SIGTERM
    in the main thread raises ``CampaignInterrupted`` once the running runs have
    checkpointed and stopped; completed runs stay valid, and calling this again continues.
    An adaptive rule's levels run one after the other (``campaign.adaptive``): the runs are
    executed in passes, each pass adding the levels decided from the previous one;
    ``note(line)`` receives the adaptive rules' plans and decisions.
    """
    from spraysolver.campaign.adaptive import AdaptiveRules
    from spraysolver.campaign.gather import write_campaign_nc
    from spraysolver.campaign.schema import run_count

    threads = campaign.threads if threads is None else threads
    fixed = None if threads == "auto" else int(threads)
    out.mkdir(parents=True, exist_ok=True)
    with DirectoryLock(out, "campaign"), _RaiseOnSignal():
        base = load_case(case_dir, [f"{k}={toml_value(v)}" for k, v in campaign.set.items()])
        adaptive = AdaptiveRules(campaign, base, note or (lambda line: None))
        total = run_count(campaign)
        results: dict[str, JobResult] = {}

        def record(result: JobResult) -> None:
            results[result.label] = result
            if report is not None:
                left = None if result.status == "skipped" else result.seconds_left
                report(result, len(results), total, left)

        while True:  # one pass, and one more per decided level of an adaptive rule
            jobs = jobs_of(campaign, case_dir, out, adaptive.decided)
            new = [job for job in jobs if job.label not in results]
            done = []
            for result in _run_pending(new, out, workers, scheduler, local_cluster, fixed):
                done.append(result)
                record(result)
            for result in _unaccounted(new, done):
                record(result)
            if not adaptive.advance(jobs, results):
                break
        failed = {r.label: r.reason for r in results.values() if r.status == "failed"}
        write_campaign_nc(campaign, case_dir, out, jobs, failed, campaign_text)
    return list(results.values())


def _run_pending(
    jobs: list[Job],
    out: Path,
    workers: int,
    scheduler: str | None,
    local_cluster: bool,
    fixed: int | None,
) -> Iterator[JobResult]:
    """Yield a ``skipped`` result for each job done before, then run the others and yield
    each result as it finishes, with the estimated wall time left (``seconds_left``)."""
    from spraysolver.threads import usable_cores

    pending = []
    for job in jobs:
        why = unverified(job)
        if not why:
            yield JobResult(job.label, "skipped")
            continue
        if why.startswith("fails verification"):
            print(f"spraysolver: {job.label}: {why}; running it again", file=sys.stderr)
        pending.append(job)
    if not pending:
        return
    if scheduler is None:  # an external cluster's workers are on its own machines
        workers, note = bound_workers(workers, pending)
        if note:
            print(f"spraysolver: note: {note}", file=sys.stderr)
    check_disk(pending, out, workers)
    dask = scheduler is not None or local_cluster
    schedule = Schedule(
        plan_runs(pending, out), workers, usable_cores(), fixed or (1 if dask else None)
    )
    for result in execute(schedule, scheduler, local_cluster):
        yield replace(result, seconds_left=schedule.seconds_left(wallclock.monotonic()))


def _unaccounted(jobs: list[Job], results: list[JobResult]) -> list[JobResult]:
    """A failed result for every job the executor returned nothing for (it must return one
    per job; a run left without one would otherwise be gathered from whatever it wrote)."""
    seen = {r.label for r in results}
    return [
        JobResult(job.label, "failed", "no result from the executor (run lost)")
        for job in jobs
        if job.label not in seen
    ]


def plan_runs(jobs: list[Job], out: Path) -> list[Planned]:
    """Each run with its estimated wall time on one thread: its work from its case
    (``cost.case_work``, once per (rule, level): the seed does not change it) at the
    seconds per unit of work of the campaign's runs completed before (``cost.estimator``)."""
    timings = cost.read_timings(out)
    estimate = cost.estimator(timings)
    works: dict[tuple[str, str, int], cost.Work] = {}
    planned = []
    for job in jobs:
        key = (job.group, job.rule, job.nx)
        if key not in works:
            works[key] = cost.case_work(load_case(job.case_dir, list(job.overrides)))
        planned.append(Planned(job, estimate.seconds(works[key])))
    return planned


def check_disk(jobs: list[Job], out: Path, workers: int = 1) -> None:
    """Refuse (``BadInput``) to start runs whose outputs would not fit in the free space of
    ``out`` (``outdir.check_disk``: each run's outputs, and the copy each of the ``workers``
    running runs writes its next output to). The size does not depend on the seed, so one
    case per (rule, level) is read."""
    sizes: dict[tuple[str, str, int], int] = {}
    run_bytes = []
    for job in jobs:
        key = (job.group, job.rule, job.nx)
        if key not in sizes:
            sizes[key] = output_bytes(load_case(job.case_dir, list(job.overrides)))
        run_bytes.append(sizes[key])
    advice = "use fewer seeds or levels, a larger output.interval or another --out"
    running = min(max(workers, 1), len(jobs))
    check_disk_space(out, run_bytes, running, f"the {len(jobs)} runs to do", "", advice)


class Progress:
    """A tqdm bar on an interactive terminal, else one line per finished run on stdout;
    both show the runs done of the ``total`` (from the start) and the estimated time left."""

    def __init__(self, total: int, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", desc="campaign")
        else:
            print(f"campaign: {total} runs", file=self.stream, flush=True)

    def __call__(self, result: JobResult, done: int, total: int, left: float | None) -> None:
        """Show one finished (or skipped) run, and the estimated time ``left`` (s)."""
        eta = "" if left is None or done == total else f"about {duration(left)} left"
        if self.bar is not None:
            self.bar.set_postfix_str(eta, refresh=False)
            self.bar.update(1)
            if result.status == "failed":
                self.bar.write(f"failed {result.label}: {result.reason}")
            return
        line = f"[{done}/{total}] {result.label} {result.status}"
        if result.status == "completed":
            line += f" in {result.wall_time_s:.2f} s"
        elif result.status == "failed":
            line += f": {result.reason}"
        if eta:
            line += f"; {eta}"
        print(line, file=self.stream, flush=True)

    def note(self, line: str) -> None:
        """Show a line of the campaign's own (an adaptive rule's decision) between runs."""
        if self.bar is not None:
            self.bar.write(line)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        """Close the bar, if any."""
        if self.bar is not None:
            self.bar.close()
