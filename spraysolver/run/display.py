"""What a run shows while it goes (a ``run.handler.Handler``): a progress bar on a terminal,
progress lines in a log (stderr that is not a terminal), and a notice when the numba kernels
compile.

The compile notice is given by ``compile_notice``: a listener of numba's ``numba:compile``
event, which numba raises only when it compiles a kernel (not when it loads one from its
cache), so the notice appears as soon as any of spraysolver's kernels starts compiling,
whether that happens while the case is built, at the first step or later (an injector's
kernels when it starts), and never on a warm run however slow the machine.
"""

from __future__ import annotations

import sys
import time as wallclock
from collections.abc import Iterator
from contextlib import contextmanager

from numba.core import event

from spraysolver.jit import is_kernel
from spraysolver.run.handler import Handler, Run

LOG_EVERY_S = 30.0
"""Longest wall time between two progress lines of a log (s)."""
LOG_FRACTION = 0.1
"""A log also gets a progress line each time the run crosses this fraction of its
simulated time."""


def models_text(case) -> str:
    """The models whose kernels a run of ``case`` compiles, for the compile notice."""
    gas = case.gas
    text = f"the {gas.flux} / {gas.reconstruction} gas step"
    if case.spray is not None:
        spray = case.spray
        text += f" and the {spray.drag} / {spray.heat} / {spray.evaporation} droplets"
    return text


class _CompileListener(event.Listener):
    """Prints ``message`` once, when the first of spraysolver's kernels starts compiling."""

    def __init__(self, message: str) -> None:
        self.message = message
        self.said = False

    def on_start(self, ev: event.Event) -> None:
        if self.said or not is_kernel(ev.data["dispatcher"]):
            return
        self.said = True
        from tqdm import tqdm

        tqdm.write(self.message, file=sys.stderr)  # above a progress bar, if one is shown
        sys.stderr.flush()

    def on_end(self, ev: event.Event) -> None:
        """Nothing: the notice is given once, at the start."""


@contextmanager
def compile_notice(case, enabled: bool = True) -> Iterator[None]:
    """Within the block, say on stderr (once) when spraysolver's kernels for ``case`` start
    compiling: the first run after an install or an edit of the code."""
    if not enabled:
        yield
        return
    notice = _CompileListener(
        f"spraysolver: compiling the numba kernels for {models_text(case)} (the first run "
        "after an install or an edit of the code: up to about 1.5 min on 2 cores; cached "
        "afterwards)"
    )
    event.register("numba:compile", notice)
    try:
        yield
    finally:
        event.unregister("numba:compile", notice)


class ProgressDisplay(Handler):
    """The progress of a run when ``enabled`` (``spraysolver run`` without ``--quiet``): a
    tqdm bar over simulated seconds on a terminal, otherwise ``LogProgress`` lines."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.bar: _Bar | None = None
        self.log: LogProgress | None = None

    def open(self, run: Run) -> None:
        if not self.enabled:
            return
        end, start = run.simulation.case.time.end, run.simulation.time
        if sys.stderr.isatty():
            self.bar = _Bar(end, start)
        else:
            self.log = LogProgress(end, start)

    def step(self, run: Run) -> None:
        sim = run.simulation
        if self.bar is not None:
            self.bar.update(sim.time)
        if self.log is not None:
            parcels = sim.spray.parcels.n if sim.spray is not None else None
            self.log.update(sim.time, sim.steps, parcels)

    def close(self, run: Run) -> None:
        if self.bar is not None:
            self.bar.close()


class _Bar:
    """A tqdm bar over simulated seconds, on the terminal."""

    def __init__(self, end: float, start: float) -> None:
        from tqdm import tqdm

        self.bar = tqdm(
            total=end,
            initial=start,
            desc="simulated",
            bar_format="{desc} {percentage:3.0f}%|{bar}| t = {n:.4g} of {total:.4g} s "
            "[{elapsed} elapsed, {remaining} left]",
            leave=False,
        )

    def update(self, time: float) -> None:
        """Called after every step with the simulated time reached."""
        self.bar.update(time - self.bar.n)

    def close(self) -> None:
        self.bar.close()


class LogProgress:
    """Progress lines for a log: one each time the run crosses a ``LOG_FRACTION`` of its
    simulated time, and one whenever ``LOG_EVERY_S`` of wall time passed since the last line
    (at the end of a step), so that a log never goes quiet for long. A line gives the
    simulated time, the steps, the parcels (runs with a spray) and the wall time left,
    extrapolated from the simulated time the run has covered since its first step."""

    def __init__(self, end: float, start: float, stream=None, clock=wallclock.monotonic):
        self.end, self.start = end, start
        self.stream = stream
        self.clock = clock
        self.mark = self._mark(start)
        self.first: tuple[float, float] | None = None  # (wall, simulated time) at step 1
        self.last_line = clock()

    def _mark(self, time: float) -> int:
        """How many ``LOG_FRACTION``s of the simulated time ``time`` has reached."""
        return int(time / self.end / LOG_FRACTION + 1e-9) if self.end > 0 else 0

    def update(self, time: float, steps: int, parcels: int | None) -> None:
        """Called after every step with the simulated time, steps and parcels reached."""
        now = self.clock()
        if self.first is None:
            self.first = (now, time)
            return
        mark = self._mark(time)
        if mark == self.mark and now - self.last_line < LOG_EVERY_S:
            return
        self.mark, self.last_line = mark, now
        text = f"spraysolver: t = {time:.4g} of {self.end:.4g} s ({100 * time / self.end:.0f} %)"
        text += f", {steps} steps"
        if parcels is not None:
            text += f", {parcels} parcels"
        wall0, time0 = self.first
        if time > time0 and time < self.end:
            left = (now - wall0) * (self.end - time) / (time - time0)
            text += f", about {duration(left)} left"
        print(text, file=self.stream or sys.stderr, flush=True)


def duration(seconds: float) -> str:
    """``42 s``, ``3 min 05 s`` or ``2 h 07 min``: a time left for the progress
    display (of a run, and of a campaign: ``campaign.runner``)."""
    s = round(seconds)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"
