"""Helpers shared by the tests: build cases from dicts and advance them without writing
files (fixtures: ``conftest.py``)."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from spraysolver.config import load_case, validate_case
from spraysolver.simulation import Simulation

REPO = Path(__file__).resolve().parents[1]
CASES = REPO / "cases"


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
