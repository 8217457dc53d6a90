"""The order in which a campaign's runs start, the threads each run gets, and the time left.

* **Order.** Longest processing time first: the pending runs start in decreasing order of
  their estimated wall time (``campaign.cost``; ties keep the file order), so the largest
  runs do not start last and leave the other cores idle at the end (Graham 1969: at most
  4/3 of the best schedule's length on identical cores).
* **Threads** (``threads = "auto"``). A run about to start deserves ``C * e / R`` of the
  ``C`` usable cores, ``e`` its estimated time and ``R`` the estimated time of every run not
  yet finished (the pending runs and what is left of the running ones): that many cores
  finish it by the time the machine is through the rest. It gets ``ceil(C e / R - SLACK)``
  threads (at least 1), so that a run within ``SLACK`` of its share stays on one thread,
  and at most the cores no running run holds. A run that takes the last idle worker, or is
  the last run, gets every free core: nothing else could use them. The big runs at the
  start thus get more threads when they dominate the work, the tail of small runs one
  each, and the threads of the running runs never add up to more than the budget (the
  usable cores, or the worker count if that is larger); a run waits for cores to free up
  when they are all taken. A fixed ``threads = N`` gives every run ``N`` threads.
* **Time left.** The estimated time of the unfinished runs over the runs at a time (at
  least what is left of the longest running run), times the ratio of measured to estimated
  wall time of the runs finished so far.

The schedule never changes a result: every run is a pure function of its case and seed, and
the gathering step reads the runs in file order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from spraysolver.campaign.jobs import Job, JobResult

SLACK = 0.15
"""Share of the cores a run may exceed on one thread: the target bound on a campaign's wall
time allows 15 % over ``max(total / cores, longest run)``."""


@dataclass(frozen=True)
class Planned:
    """A pending run and its estimated wall time on one thread (s)."""

    job: Job
    seconds: float


def allot(seconds: float, remaining: float, cores: int, free: int, last: bool) -> int:
    """Threads for a run of estimated ``seconds`` about to start (see the module text):
    ``remaining`` the estimated time of every unfinished run (this one included), ``cores``
    the usable cores, ``free`` the cores no running run holds, ``last`` whether no other
    run could use the free cores. Always in ``1 .. max(1, min(free, cores))``."""
    top = max(1, min(free, cores))
    if last:
        return top
    deserved = cores * seconds / remaining if remaining > 0 else cores
    return max(1, min(top, math.ceil(deserved - SLACK)))


class Schedule:
    """The pending runs in longest-first order and the runs going now, for an executor.

    ``threads`` is ``None`` for the automatic allotment within ``cores`` (``allot``), or the
    threads of every run. ``workers`` is the number of runs at a time."""

    def __init__(
        self, planned: list[Planned], workers: int, cores: int, threads: int | None = None
    ) -> None:
        self.pending = sorted(planned, key=lambda p: -p.seconds)
        self.workers, self.cores, self.threads = max(1, workers), max(1, cores), threads
        self.budget = max(self.cores, self.workers)
        self.running: dict[str, tuple[Planned, int, float]] = {}
        """label -> (run, threads, start time)."""
        self._measured = self._estimated = 0.0

    def order(self) -> list[Job]:
        """The pending runs in the order they start."""
        return [p.job for p in self.pending]

    def start(self, idle: int, now: float) -> tuple[Job, int] | None:
        """The next run to start on one of ``idle`` idle workers and its threads, or
        ``None`` (nothing pending, or every core of the budget taken)."""
        if not self.pending or idle < 1:
            return None
        if self.threads is not None:
            threads = self.threads
        else:
            free = self.budget - sum(n for _, n, _ in self.running.values())
            if free < 1 and self.running:
                return None
            last = idle == 1 or len(self.pending) == 1
            threads = allot(self.pending[0].seconds, self.remaining(now), self.cores, free, last)
        planned = self.pending.pop(0)
        self.running[planned.job.label] = (planned, threads, now)
        return planned.job, threads

    def finish(self, result: JobResult) -> None:
        """A run has ended, started by ``start`` or not (dask places its runs itself); its
        measured wall time corrects the estimates of the time left."""
        label = result.label
        if label in self.running:
            planned = self.running.pop(label)[0]
        else:
            planned = next(p for p in self.pending if p.job.label == label)
            self.pending.remove(planned)
        if result.wall_time_s > 0:
            self._measured += result.wall_time_s
            self._estimated += planned.seconds

    def requeue(self, job: Job) -> None:
        """Put a run whose worker died back among the pending runs, in its place."""
        planned, _, _ = self.running.pop(job.label)
        at = next(
            (n for n, p in enumerate(self.pending) if p.seconds < planned.seconds),
            len(self.pending),
        )
        self.pending.insert(at, planned)

    def remaining(self, now: float) -> float:
        """Estimated seconds of one thread's work of the unfinished runs."""
        going = sum(max(p.seconds - (now - t0), 0.0) for p, _, t0 in self.running.values())
        return sum(p.seconds for p in self.pending) + going

    def seconds_left(self, now: float) -> float:
        """Estimated wall time until every run has finished (s)."""
        correction = self._measured / self._estimated if self._estimated > 0 else 1.0
        at_a_time = min(self.workers, self.cores)
        longest = max(
            (max(p.seconds - (now - t0), 0.0) for p, _, t0 in self.running.values()), default=0.0
        )
        return correction * max(self.remaining(now) / at_a_time, longest)
