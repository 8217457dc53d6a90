"""Helpers shared by the tests: build cases from dicts, advance them without writing files,
and skip the assembly checks where the instruction set differs (fixtures: ``conftest.py``)."""

from __future__ import annotations

import copy
import platform
from pathlib import Path

import llvmlite.binding as llvm
import numpy as np
import pytest

from spraysolver.case.load import load_case, validate_case
from spraysolver.simulation import Simulation

REPO = Path(__file__).resolve().parents[1]
"""The repository root."""
CASES = REPO / "cases"
"""The shipped example cases."""
DATA = Path(__file__).resolve().parent / "data"
"""Published data the validation tests compare with (sources in each file)."""


def case_from_dict(raw: dict):
    """Validate a raw case table (as TOML would give it)."""
    return validate_case(copy.deepcopy(raw), "<test>")


def simulate(case, end: float | None = None) -> Simulation:
    """Advance a case to ``end`` (default its ``time.end``) in memory."""
    sim = Simulation(case)
    sim.advance_to(case.time.end if end is None else end)
    return sim


def shipped_case(name: str, *overrides: str):
    """A case of ``cases/`` with ``--set``-style overrides."""
    return load_case(CASES / name, list(overrides))


def interior(sim: Simulation) -> np.ndarray:
    """The interior conservative state of a simulation, shape ``(5, ny, nx)``."""
    return sim.gas.interior(sim.gas.U).copy()


def _why_not_x86_simd() -> str | None:
    """Why this host cannot run the x86-64 AVX2/FMA assembly checks, or ``None``."""
    machine = platform.machine()
    if machine.lower() not in ("x86_64", "amd64"):
        return f"the assembly checks match x86-64 mnemonics; this host is {machine}"
    features = llvm.get_host_cpu_features()
    missing = [name for name in ("avx2", "fma") if not features.get(name, False)]
    if missing:
        return f"the assembly checks expect AVX2 and FMA; this host lacks {', '.join(missing)}"
    return None


X86_SIMD = pytest.mark.skipif(_why_not_x86_simd() is not None, reason=str(_why_not_x86_simd()))
"""Mark for tests that read x86-64 AVX2/FMA assembly (``inspect_asm``): skipped, with the
reason, on other instruction sets."""
