"""The run loop: drive a ``Simulation`` from output time to output time, calling its handlers.

``Simulation`` holds the state and takes steps; this module decides when to stop, and tells
the handlers (``run.handlers``, ``run.display``) what happened, at these points, in this
order of the handler list:

``open``     before anything can fail (the run record says ``running``);
``start``    the output files are opened (and, for a fresh run, the first output written);
``step``     after every step;
``output``   after the step that reached an output time;
``stop``     once, when the run ends: ``run.status`` is ``completed``, ``interrupted`` or
             ``failed``, with ``run.reason`` and the exception in ``run.error``;
``close``    always, after ``stop`` of an interrupted or failed run, before that of a
             completed one.

SIGINT, SIGTERM and SIGHUP during the loop only set a flag (``_StopOnSignal``); the step
loop raises ``Interrupted`` at the end of the current step. The first step (numba's
compilation or cache load) runs in a worker thread watched by the main thread
(``_first_step``): a signal before it has finished raises ``startup.StartupSignal`` at once
(no checkpoint: there is nothing new to keep).
"""

from __future__ import annotations

import signal
import threading
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from spraysolver import checkpoint, restore_checks, startup
from spraysolver.run.display import ProgressDisplay
from spraysolver.run.handler import Handler, Interrupted, Run
from spraysolver.run.handlers import Checkpoints, FailureDump, OnOutput, OutputFiles, RunRecord
from spraysolver.simulation import TIME_TOLERANCE, RunFailure, Simulation


class _StopOnSignal:
    """Within the block, SIGINT, SIGTERM and SIGHUP only record the signal (the step loop
    stops at the end of the current step); the previous handlers are restored on exit.
    Outside the main thread (no signal handlers there) it records nothing."""

    SIGNALS = startup.SIGNALS

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name if self.signal else ""

    def _record(self, signum: int, _frame) -> None:
        self.signal = signum

    def __enter__(self) -> _StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._record)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def pass_on(self) -> None:
        """Deliver a signal that arrived after the last step (the run completed anyway) to
        the handler that was in place before the block, when that handler is the caller's
        own (a campaign stopping between its runs); Python's defaults are not called, since
        the run they would stop has already finished."""
        previous = self._previous.get(self.signal) if self.signal is not None else None
        defaults = (signal.default_int_handler, signal.SIG_DFL, signal.SIG_IGN, None)
        if callable(previous) and previous not in defaults:
            previous(self.signal, None)


@dataclass
class RunResult:
    """What a finished run reports."""

    steps: int
    time: float
    wall_time: float
    outputs: int


def drive(
    simulation: Simulation,
    out_dir: Path,
    handlers: list[Handler],
    case_dir: Path | None = None,
    resume: bool = False,
    trust_checkpoint: bool = False,
) -> RunResult:
    """Run ``simulation`` to ``time.end`` in ``out_dir``, calling ``handlers`` in list order.

    With ``resume`` the run continues from ``out_dir``'s checkpoint
    (``checkpoint.CheckpointError`` if there is none for this case, or if it is not signed
    with this user's key and not ``trust_checkpoint``, or its values make no sense:
    ``restore_checks``). A failure ends the run
    with status ``failed`` and raises ``RunFailure`` with the reason; SIGINT and SIGTERM end
    the current step, the status is ``interrupted`` and ``Interrupted`` is raised.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sim, case = simulation, simulation.case
    run = Run(sim, out_dir, case_dir, resume)
    previous_wall = 0.0
    if resume:
        case_toml = case.to_toml()
        state, run.done = checkpoint.load(out_dir, case_toml, trust_checkpoint)
        initial_parcels = sim.spray.parcels.n if sim.spray is not None else 0
        previous_wall = sim.restore(state)
        restore_checks.check_restored(sim, run.done, initial_parcels, previous_wall)
        checkpoint.verify_outputs(out_dir, case_toml, case.seed, run.done)
    run.started = wallclock.perf_counter()
    run.t0 = run.started - previous_wall
    for handler in handlers:
        handler.open(run)
    end, interval = case.time.end, case.output_interval
    signals = _StopOnSignal()

    def after_step() -> None:
        if run.startup_s is None:
            run.startup_s = round(wallclock.perf_counter() - run.started, 6)
        for handler in handlers:
            handler.step(run)
        if signals.signal is not None:
            message = f"stopped by {signals.name} at t = {sim.time:.6g} s"
            raise Interrupted(message, signals.signal)

    try:
        for handler in handlers:
            handler.start(run)
        with signals:
            while sim.time < end:
                target = min(run.done.next_output * interval, end)
                if end - target < TIME_TOLERANCE * interval:
                    target = end
                if run.startup_s is None:
                    _first_step(partial(sim.advance_to, target, on_step=after_step), signals, run)
                else:
                    sim.advance_to(target, on_step=after_step)
                for handler in handlers:
                    handler.output(run)
    except Interrupted as stop:
        if problem := _stop(run, handlers, "interrupted", str(stop), stop):
            raise RunFailure(f"{stop}, but {problem}") from stop
        raise
    except (KeyboardInterrupt, startup.StartupSignal) as stop:  # before the first step ended
        name = signal.Signals(getattr(stop, "signal", signal.SIGINT)).name
        reason = f"{name} while starting, before the first checkpoint"
        _stop(run, handlers, "interrupted", reason, stop)  # nothing to keep: a problem is moot
        raise
    except (RunFailure, OSError, MemoryError) as failure:
        reason = (
            str(failure)
            if isinstance(failure, RunFailure)
            else "out of memory"
            if isinstance(failure, MemoryError)
            else f"output error: {failure}"
        )
        if problem := _stop(run, handlers, "failed", reason, failure):
            run.reason += f"; {problem}"
        raise RunFailure(run.reason) from failure
    finally:
        for handler in handlers:
            handler.close(run)
    run.wall = run.elapsed()
    if problem := _stop(run, handlers, "completed", "", None):
        raise RunFailure(f"the run reached t = {sim.time:.6g} s, but {problem}")
    signals.pass_on()  # a signal after the last step stops a campaign between its runs
    return RunResult(sim.steps, sim.time, run.wall, run.done.field_records)


def _first_step(advance: Callable[[], None], signals: _StopOnSignal, run: Run) -> None:
    """Call ``advance`` (the steps to the first output) in a worker thread while this, the
    main thread, watches for a signal: one before the first step has finished raises
    ``startup.StartupSignal`` here at once, leaving the worker to finish its step and stop
    (its ``on_step`` raises ``Interrupted``, which nobody reads); later ones stop the run at
    the end of the step as usual. Outside the main thread ``advance`` is called directly."""
    if threading.current_thread() is not threading.main_thread():
        advance()
        return
    outcome: list[BaseException | None] = []

    def target() -> None:
        try:
            advance()
        except BaseException as err:  # noqa: BLE001 - handed to the main thread below
            outcome.append(err)
        else:
            outcome.append(None)

    worker = threading.Thread(target=target, name=startup.FIRST_STEP_THREAD, daemon=True)
    startup.stage("compile")
    worker.start()
    while worker.is_alive():
        worker.join(WATCH_S)
        if signals.signal is not None and run.startup_s is None and worker.is_alive():
            raise startup.StartupSignal(signals.signal)
    if outcome[0] is not None:
        raise outcome[0]


WATCH_S = 0.05
"""How often the main thread looks for a signal while the first step runs (s)."""


def _stop(
    run: Run, handlers: list[Handler], status: str, reason: str, error: BaseException | None
) -> str:
    """Tell every handler how the run ended; returns what they could not write (a checkpoint
    or ``run.json`` in a directory gone or made read-only), ``""`` if nothing, so that the
    real cause of a failure is reported, not hidden by the failure of its record."""
    run.status, run.reason, run.error = status, reason, error
    problems = []
    for handler in handlers:
        try:
            handler.stop(run)
        except OSError as err:
            problems.append(str(err))
    if problems and not run.out_dir.is_dir():
        problems.append(f"the output directory {run.out_dir} is gone (renamed or deleted)")
    return "; ".join(problems)


def run_simulation(
    simulation: Simulation,
    out_dir: Path,
    progress: bool = False,
    case_dir: Path | None = None,
    on_output: Callable[[Simulation], None] | None = None,
    resume: bool = False,
    trust_checkpoint: bool = False,
) -> RunResult:
    """Run to ``time.end`` with the standard handlers, writing ``fields.nc`` and
    ``run.json`` into ``out_dir`` (and ``parcels.nc`` and checkpoints when the case asks for
    them); ``progress`` shows a progress bar on a terminal.

    ``on_output`` is called after each output is on disk (the files are closed and
    complete then). With ``resume`` the run continues from ``out_dir``'s checkpoint. On a
    failure ``run.json`` says ``failed`` with the reason, every output already written stays
    readable, the gas state before the failing step is dumped to ``last_good.nc``, and
    ``RunFailure`` is raised. SIGINT and SIGTERM end the current step, write a checkpoint,
    mark ``run.json`` ``interrupted`` and raise ``Interrupted``.
    """
    handlers: list[Handler] = [
        ProgressDisplay(progress),
        OutputFiles(),
        Checkpoints(simulation.case.output.checkpoint_every),
        FailureDump(),
        RunRecord(),
    ]
    if on_output is not None:
        handlers.append(OnOutput(on_output))
    return drive(simulation, out_dir, handlers, case_dir, resume, trust_checkpoint)
