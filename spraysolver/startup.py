"""Signals from the first line of the command line to the run loop: SIGINT, SIGTERM and
SIGHUP answered at once, in one line, before any heavy import.

``handlers`` (entered first thing by ``cli.main``) makes the first of these signals raise
``StartupSignal`` wherever the main thread is: importing numba, loading the case, building
the simulation, opening the output files. The run loop then installs its own handlers
(``run.driver``): from the first completed step on, a signal ends the current step and
writes a checkpoint. The first step, during which numba compiles or loads the kernels from
its cache (tens of seconds with an empty cache, in long stretches of LLVM code that no
Python signal handler can interrupt), runs in a worker thread while the main thread
watches for a signal; a signal before that step has finished raises ``StartupSignal`` in
the main thread and the compiling thread is abandoned (``FIRST_STEP_THREAD``; the command
line then ends the process without waiting for it). Nothing is lost either way: a fresh
run has nothing to continue yet (an ``--overwrite`` puts the previous run back), a resumed
run keeps the checkpoint it started from.

SIGHUP (the terminal closed) is treated like SIGTERM: exit status 143 (``exit_status``).
``stage`` writes the stage the process reached to the file named by
``$SPRAYSOLVER_STAGE_FILE`` (tests use it to signal a process at a given stage).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that stop a run (SIGHUP like SIGTERM)."""

FIRST_STEP_THREAD = "spraysolver-first-step"
"""The name of the thread that takes a run's first step (``run.driver``)."""

STAGE_ENV = "SPRAYSOLVER_STAGE_FILE"

_received: list[int] = []
"""The signals that raised ``StartupSignal`` so far (later ones are only recorded)."""


class StartupSignal(BaseException):
    """A signal before a run's first step finished (``signal`` is its number). Like
    ``KeyboardInterrupt`` it is not an ``Exception``, so no error handling swallows it."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name} while starting")
        self.signal = signum
        _received.append(signum)


def _raise(signum: int, _frame: object) -> None:
    if not _received:  # the first one only, so that the clean-up is not cut short
        raise StartupSignal(signum)
    _received.append(signum)


@contextmanager
def handlers() -> Iterator[None]:
    """Within the block the first SIGINT, SIGTERM or SIGHUP raises ``StartupSignal`` (main
    thread only); the previous handlers are back afterwards (``cli.main`` called in
    process, as the tests do, leaves the caller's handlers as they were)."""
    previous = {}
    if threading.current_thread() is threading.main_thread():
        _received.clear()
        previous = {sig: signal.signal(sig, _raise) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def received() -> int | None:
    """The first signal that raised ``StartupSignal``, if any."""
    return _received[0] if _received else None


def exit_status(signum: int) -> int:
    """The exit status of a process stopped by ``signum``: 128 + the signal number, SIGHUP
    counted as SIGTERM (143)."""
    return 128 + (signal.SIGTERM if signum == signal.SIGHUP else signum)


def compiling() -> bool:
    """Whether an abandoned first step is still running (``FIRST_STEP_THREAD``)."""
    return any(t.name == FIRST_STEP_THREAD and t.is_alive() for t in threading.enumerate())


def stage(name: str) -> None:
    """Append ``name`` to ``$SPRAYSOLVER_STAGE_FILE``, if set (see the module docstring)."""
    path = os.environ.get(STAGE_ENV)
    if path:
        with open(path, "a", encoding="utf-8") as handle:
            handle.write(name + "\n")
