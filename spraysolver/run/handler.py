"""What a run's handlers share: the ``Run`` they are handed and the ``Handler`` contract
(the points at which ``run.driver`` calls them are listed there)."""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

from spraysolver import checkpoint
from spraysolver.simulation import Simulation


class Interrupted(RuntimeError):
    """A run stopped by SIGINT or SIGTERM after a checkpoint (``signal`` is its number)."""

    def __init__(self, message: str, signal: int = 0) -> None:
        super().__init__(message)
        self.signal = signal


@dataclass
class Run:
    """What the handlers of one run share: the simulation, where its files go and how far
    they got, the clock, and at the end the status and its reason."""

    simulation: Simulation
    out_dir: Path
    case_dir: Path | None
    resume: bool
    done: checkpoint.Progress = field(default_factory=checkpoint.Progress)
    """How far the output files got (continued from the checkpoint on resume)."""
    started: float = 0.0
    """``perf_counter()`` when this process's run started (s)."""
    t0: float = 0.0
    """``started`` less the wall time earlier attempts of the run used (s)."""
    startup_s: float | None = None
    """Wall time of this process's run until its first step had finished (s): numba's
    compilation or cache load and the first output, which do not scale with the work."""
    status: str = "running"
    reason: str = ""
    error: BaseException | None = None
    wall: float = 0.0
    """Wall time of the whole run, earlier attempts included (s), once it completed."""

    def elapsed(self) -> float:
        """Wall time of the run so far, earlier attempts included (s)."""
        return wallclock.perf_counter() - self.t0


class Handler:
    """Something a run calls at the points of the module docstring; every method does
    nothing unless a handler overrides it."""

    def open(self, run: Run) -> None:
        """Before the output files are opened (nothing may fail here but the handler)."""

    def start(self, run: Run) -> None:
        """The output files are opened; a fresh run writes its first output here."""

    def step(self, run: Run) -> None:
        """After every step."""

    def output(self, run: Run) -> None:
        """After the step that reached an output time."""

    def stop(self, run: Run) -> None:
        """Once, at the end: ``run.status``, ``run.reason`` and ``run.error`` say how."""

    def close(self, run: Run) -> None:
        """Always, whatever happened."""
