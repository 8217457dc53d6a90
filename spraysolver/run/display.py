"""What a run shows while it goes: a progress bar on a terminal, and a notice while the
numba kernels compile (a ``run.handler.Handler``)."""

from __future__ import annotations

import sys
import threading

from spraysolver.run.handler import Handler, Run


class ProgressDisplay(Handler):
    """The ``_Progress`` display of a run when ``enabled`` (``spraysolver run`` without
    ``--quiet``); nothing otherwise."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled

    def open(self, run: Run) -> None:
        sim = run.simulation
        self.bar = _Progress(sim.case.time.end, self.enabled, sim.time, _models(sim.case))

    def step(self, run: Run) -> None:
        self.bar.update(run.simulation.time)

    def close(self, run: Run) -> None:
        self.bar.close()


def _models(case) -> str:
    """The models whose kernels this run compiles, for the compile notice."""
    gas = case.gas
    text = f"the {gas.flux} / {gas.reconstruction} gas step"
    if case.spray is not None:
        spray = case.spray
        text += f" and the {spray.drag} / {spray.heat} / {spray.evaporation} droplets"
    return text


COMPILE_NOTICE_AFTER = 2.0
"""Seconds the first step may take before the run says that it is compiling kernels (a warm
start loads them from numba's cache in well under a second)."""


class _Progress:
    """What a run shows while it goes: a tqdm bar over simulated seconds on an interactive
    terminal, and on any stderr one line if the first step (which compiles the numba
    kernels, or loads them from the cache) takes longer than ``COMPILE_NOTICE_AFTER``."""

    def __init__(self, total: float, enabled: bool, start: float, models: str) -> None:
        self._bar = None
        self._timer: threading.Timer | None = None
        self._first = True
        if not enabled:
            return
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                initial=start,
                desc="first step (loading or compiling kernels)",
                bar_format="{desc} {percentage:3.0f}%|{bar}| t = {n:.4g} of {total:.4g} s "
                "[{elapsed} elapsed, {remaining} left]",
                leave=False,
            )
        message = (
            f"spraysolver: compiling the numba kernels for {models} (first run after an "
            "install or an edit of the code: about 20 s for the gas alone, 40 s with "
            "droplets, on 2 cores; cached afterwards)"
        )
        self._timer = threading.Timer(COMPILE_NOTICE_AFTER, self._notice, (message,))
        self._timer.daemon = True
        self._timer.start()

    def _notice(self, message: str) -> None:
        if self._bar is not None:
            self._bar.write(message, file=sys.stderr)
            self._bar.set_description("compiling kernels")
        else:
            print(message, file=sys.stderr, flush=True)

    def update(self, time: float) -> None:
        """Called after every step with the simulated time reached."""
        if self._first:
            self._first = False
            if self._timer is not None:
                self._timer.cancel()
            if self._bar is not None:
                self._bar.set_description("simulated", refresh=False)
        if self._bar is not None:
            self._bar.update(time - self._bar.n)

    def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        if self._bar is not None:
            self._bar.close()
