"""What every ``spraysolver bench`` workload shares: the result record, the exit codes, the
timing rules and the machine description added to every JSON record.

Timing rules (see ``docs/performance.md``): one warm-up call first, so numba compilation or
cache loading is excluded from the throughput and reported separately; the state is reset
before every repeat so that every repeat does identical work; the median of the repeats is
the value and the min/max give the spread (``median_spread``).
"""

from __future__ import annotations

import importlib
import math
import os
import platform
import statistics
import time
from collections.abc import Callable
from functools import cache
from pathlib import Path
from types import ModuleType
from typing import NamedTuple

import numpy as np

import spraysolver

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

SIDES = ("x_low", "x_high", "y_low", "y_high")
BENCH_CASES = Path(spraysolver.__file__).resolve().parent / "bench_cases"
"""The example cases the benchmarks run, shipped with the package (package data): copies of
``cases/sod-shock-tube`` and ``cases/spray-jet-2d`` (``tests/system/test_package.py`` checks that
they are the same files)."""


class Result(NamedTuple):
    """One measured configuration: the JSON record and its one-line human summary."""

    record: dict[str, object]
    text: str


class BenchmarkError(RuntimeError):
    """A workload could not be measured (the message says why)."""


def median_spread(values: list[float]) -> dict[str, float]:
    """Median, min, max and relative spread ``(max - min) / median`` of the repeats."""
    median = statistics.median(values)
    return {
        "median": median,
        "min": min(values),
        "max": max(values),
        "spread": (max(values) - min(values)) / median if median else math.nan,
    }


def repeated_rates(
    advance: Callable[[float], None],
    U: np.ndarray,
    U0: np.ndarray,
    dt: float,
    steps: int,
    repeats: int,
    cells: int,
) -> dict[str, float]:
    """Cell-updates/s of ``repeats`` runs of ``steps`` steps, each from the state ``U0``."""
    rates = []
    for _ in range(repeats):
        np.copyto(U, U0)
        rates.append(cells * steps / time_steps(advance, dt, steps))
    return median_spread(rates)


def time_steps(advance: Callable[[float], None], dt: float, steps: int) -> float:
    """Wall seconds of ``steps`` calls of ``advance(dt)``."""
    start = time.perf_counter()
    for _ in range(steps):
        advance(dt)
    return time.perf_counter() - start


def steps_for(advance: Callable[[float], None], dt: float, seconds: float) -> int:
    """Number of steps that lasts about ``seconds``, from a short doubling probe."""
    probe = max(0.05, 0.1 * seconds)
    n = 1
    while True:
        elapsed = time_steps(advance, dt, n)
        if elapsed >= probe or n >= 1 << 20:
            return max(1, math.ceil(seconds * n / elapsed))
        n *= 2


@cache
def load_baseline(name: str) -> tuple[ModuleType | None, str]:
    """``(spraysolver.baselines.<name>, "")``, or ``(None, why it is unavailable)``."""
    try:
        return importlib.import_module(f"spraysolver.baselines.{name}"), ""
    except Exception as err:  # a broken baseline must not hide the numba figures
        return None, f"spraysolver.baselines.{name} failed to load: {type(err).__name__}: {err}"


@cache
def machine_info() -> dict[str, object]:
    """CPU model, core counts and library versions, added to every JSON record."""
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "python_version": platform.python_version(),
        "numpy_version": np.__version__,
        "numba_version": numba.__version__,
        "spraysolver_version": spraysolver.__version__,
    }


def finite(value: object) -> object:
    """JSON has no NaN or infinity: such floats become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
