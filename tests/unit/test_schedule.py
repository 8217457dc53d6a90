"""The campaign schedule (``spraysolver.campaign.schedule``): longest runs first, and the
automatic thread allotment never puts more threads on the machine than its usable cores.

The pool's use of ``Schedule`` is simulated here with exact event times (runs take their
estimated time, a run with ``n`` threads ``n`` times less), over many random campaigns."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from spraysolver.campaign.jobs import Job, JobResult
from spraysolver.campaign.schedule import SLACK, Planned, Schedule, allot
from spraysolver.run.display import duration


def _planned(seconds: list[float]) -> list[Planned]:
    jobs = [Job("runs", "r", 16, n, "case", (), f"out/{n}") for n in range(len(seconds))]
    return [Planned(job, s) for job, s in zip(jobs, seconds, strict=True)]


def _simulate(schedule: Schedule, workers: int) -> tuple[list[tuple[float, int]], int]:
    """Run ``schedule`` on ``workers`` simulated workers; returns (start order as
    (estimate, threads), the most threads running at once)."""
    now, ends, started, peak = 0.0, [], [], 0
    while schedule.pending or ends:
        while len(ends) < workers and (item := schedule.start(workers - len(ends), now)):
            job, threads = item
            seconds = schedule.running[job.label][0].seconds
            started.append((seconds, threads))
            heapq.heappush(ends, (now + seconds / threads, job.label, seconds))
            peak = max(peak, sum(n for _, n, _ in schedule.running.values()))
        now, label, seconds = heapq.heappop(ends)
        schedule.finish(JobResult(label, "completed", wall_time_s=seconds))
    return started, peak


@pytest.mark.parametrize("seed", range(40))
def test_threads_never_exceed_the_usable_cores_and_runs_start_longest_first(seed):
    rng = np.random.default_rng(seed)
    cores = int(rng.integers(1, 9))
    workers = int(rng.integers(1, cores + 1))
    seconds = list(rng.lognormal(0.0, 2.0, int(rng.integers(1, 30))))
    started, peak = _simulate(Schedule(_planned(seconds), workers, cores), workers)
    assert peak <= cores
    assert sorted(s for s, _ in started) == sorted(seconds)  # every run once
    order = [s for s, _ in started]
    assert order == sorted(order, reverse=True)
    assert all(1 <= n <= cores for _, n in started)


def test_more_workers_than_cores_run_one_thread_each():
    started, peak = _simulate(Schedule(_planned([1.0] * 6), 4, 2), 4)
    assert peak == 4 and all(n == 1 for _, n in started[:3])


def test_a_dominant_run_gets_more_threads_and_the_tail_one_each():
    # 2 cores: a run of 70 % of the work on one thread would end at 0.7, the bound is 0.5
    started, _ = _simulate(Schedule(_planned([7.0] + [0.5] * 6), 2, 2), 2)
    assert started[0] == (7.0, 2)
    assert [n for _, n in started[1:-1]] == [1] * 5
    # a run within SLACK of its share stays on one thread
    assert allot(0.5 + SLACK / 4, 1.0, 2, 2, last=False) == 1
    assert allot(0.25, 1.0, 8, 8, last=False) == 2  # 2 of 8 cores' worth: 2 threads
    assert allot(0.25, 1.0, 8, 1, last=False) == 1  # ... but only the free ones
    assert allot(0.01, 1.0, 4, 3, last=True) == 3  # nothing else could use them


def test_one_worker_gives_every_run_all_the_cores():
    started, peak = _simulate(Schedule(_planned([3.0, 1.0, 2.0]), 1, 4), 1)
    assert started == [(3.0, 4), (2.0, 4), (1.0, 4)] and peak == 4


def test_fixed_threads_and_requeue_keep_the_order():
    schedule = Schedule(_planned([1.0, 5.0, 3.0]), 2, 2, threads=3)
    job, threads = schedule.start(2, 0.0)
    assert job.label == "runs/r/nx16/seed1" and threads == 3
    schedule.requeue(job)  # its worker died: it is again the first to start
    assert [p.seconds for p in schedule.pending] == [5.0, 3.0, 1.0]


def test_time_left_is_corrected_by_the_measured_times():
    schedule = Schedule(_planned([4.0, 4.0, 2.0]), 2, 2)
    assert schedule.seconds_left(0.0) == pytest.approx(5.0)  # 10 s of work, 2 at a time
    a, _ = schedule.start(2, 0.0)
    schedule.finish(JobResult(a.label, "completed", wall_time_s=8.0))  # twice the estimate
    assert schedule.seconds_left(8.0) == pytest.approx(2 * 6.0 / 2)
    assert [duration(s) for s in (42.4, 185, 7620)] == ["42 s", "3 min 05 s", "2 h 07 min"]
