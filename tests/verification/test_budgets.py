"""The budgets of ``fields.nc`` close: for the mass, the momentum and the total energy of an
open, injected run, read from the file alone,

    q(t) - q(0) = injected_q - outflow_q + boundary_q_in + liquid_wall_q

(docs/theory.md, "Budgets"). Each case runs through the command line in a fresh process,
shortened so that it takes seconds:

* ``spray-jet-2d`` on 32 x 16 cells: walls (x_low, reflecting parcels) and outflow sides,
  ambient gas drawn in by the spray, SSP-RK2, Strang splitting, inviscid;
* ``cone-spray-duct-1d``: an inflow and an outflow side, parcels leaving the duct;
* ``cone-spray-duct-1d`` shortened to 2 cm with a wall at its end where the parcels
  stick, with SSP-RK3, laminar transport and Lie splitting: every other integrator weight,
  the diffusive fluxes at the sides and a liquid wall term.

Tolerance. The terms are sums of the very numbers the update adds to the cells, so what
is left is the round-off of adding them up, cell by cell and step by step: it grows with
the number of steps. Measured (``max |residual|`` over the outputs, relative to the
scales below): mass 1.7e-16, 3.0e-16 and 4.3e-14; momentum 1.8e-15 (x and y), 3.1e-16 and
1.9e-14; energy 5.1e-16, 2.2e-16 and 4.1e-14 in the three runs (the third takes the most
steps). ``RELATIVE = 1e-12`` leaves a factor above 20 and still fails on a missing or
mis-weighted term: the terms are above ``1e3 RELATIVE`` of their scale (checked), and
weighting SSP-RK2's stages (1, 0) instead of (1/2, 1/2) left a mass residual of 6.4e-6
in the ``cone-spray-duct-1d`` run.

Scales: the mass and energy budgets are measured against the largest total; momentum
against ``total_mass(0) c(0)`` (``c`` the mean sound speed of the first output), because
the net momentum of a quiescent chamber is near zero while the pressure impulses that the
sides add and take are of the order of ``rho c^2`` per face: their round-off scales with
that, not with the net momentum.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import CASES, shipped_case

from spraysolver.run.driver import run_simulation
from spraysolver.run.handler import Interrupted
from spraysolver.simulation import Simulation

RELATIVE = 1e-12
"""Residual allowed, relative to the budget's scale (module docstring)."""

GAMMA_AIR = 1.4
"""Ratio of specific heats for the sound-speed scale (the scale only, not a budget term)."""

RUNS = {
    "spray-jet-2d": ("spray-jet-2d", ["mesh.nx=32", "mesh.ny=16", "time.end=3e-4"]),
    "cone-spray-duct-1d": ("cone-spray-duct-1d", ["time.end=4e-4"]),
    "walled-duct-1d": (
        "cone-spray-duct-1d",
        [
            "time.end=4e-4",
            "mesh.x=[0.0, 0.02]",
            "mesh.nx=32",
            'boundary.x_high="wall"',
            'spray.walls="stick"',
            'time.integrator="ssp-rk3"',
            'gas.transport="laminar"',
            'coupling.splitting="lie"',
        ],
    ),
}

BUDGETS = {  # quantity: (total, injected, outflow, boundary, liquid wall)
    "mass": ("total_mass", "injected_mass", "outflow_mass", "boundary_mass_in", None),
    "momentum_x": (
        "momentum_x",
        "injected_momentum_x",
        "outflow_momentum_x",
        "boundary_momentum_x_in",
        "liquid_wall_momentum_x",
    ),
    "momentum_y": (
        "momentum_y",
        "injected_momentum_y",
        "outflow_momentum_y",
        "boundary_momentum_y_in",
        "liquid_wall_momentum_y",
    ),
    "energy": (
        "total_energy",
        "injected_energy",
        "outflow_energy",
        "boundary_energy_in",
        "liquid_wall_energy",
    ),
}


@pytest.fixture(scope="module", params=sorted(RUNS))
def run(request, tmp_path_factory) -> tuple[str, xr.Dataset]:
    """``(name, fields.nc)`` of one run of ``RUNS`` through the command line."""
    case, overrides = RUNS[request.param]
    out = tmp_path_factory.mktemp("budgets") / request.param
    sets = [arg for key in overrides for arg in ("--set", key)]
    command = [sys.executable, "-m", "spraysolver", "run", str(CASES / case), "--out", str(out)]
    subprocess.run(
        [*command, "--quiet", *sets], check=True, capture_output=True, env=os.environ.copy()
    )
    with xr.open_dataset(Path(out) / "fields.nc") as ds:
        yield request.param, ds.load()


def residual(ds: xr.Dataset, quantity: str) -> np.ndarray:
    """``q(t) - q(0) - (injected - outflow + boundary + liquid wall)`` at every output."""
    total, *terms = BUDGETS[quantity]
    signs = (1.0, -1.0, 1.0, 1.0)
    change = ds[total].values - ds[total].values[0]
    explained = sum(sign * ds[name].values for sign, name in zip(signs, terms, strict=True) if name)
    return change - explained


def scale(ds: xr.Dataset, quantity: str) -> float:
    """What the residual of ``quantity`` is measured against (module docstring)."""
    if quantity.startswith("momentum"):
        p, rho = ds["p"].isel(time=0).values, ds["rho"].isel(time=0).values
        sound = float(np.mean(np.sqrt(GAMMA_AIR * p / rho)))
        return float(ds["total_mass"].values[0]) * sound
    return float(np.max(np.abs(ds[BUDGETS[quantity][0]].values)))


def test_every_budget_term_is_written(run):
    name, ds = run
    for quantity, names in BUDGETS.items():
        if quantity == "momentum_y" and ds.attrs["dim"] == 1:
            assert not any(n in ds for n in names if n), names
            continue
        for n in names:
            if n:
                assert n in ds, n
                assert ds[n].attrs["units"].endswith("m-1" if ds.attrs["dim"] == 2 else "m-2")
                assert ds[n].attrs["long_name"]
    if name == "walled-duct-1d":  # the stick wall stopped parcels: the term is exercised
        assert ds["liquid_wall_momentum_x"].values[-1] < 0.0
        assert ds["liquid_wall_energy"].values[-1] < 0.0
    else:
        assert ds["outflow_mass"].values[-1] > 0.0 or ds["boundary_mass_in"].values[-1] != 0.0


@pytest.mark.parametrize("quantity", sorted(BUDGETS))
def test_budget_closes_to_round_off(run, quantity):
    name, ds = run
    if BUDGETS[quantity][0] not in ds:
        pytest.skip(f"no {quantity} in {ds.attrs['dim']}D")
    largest = max(float(np.max(np.abs(ds[n].values))) for n in BUDGETS[quantity][1:] if n)
    assert largest > 1e3 * RELATIVE * scale(ds, quantity)  # the terms are not all round-off
    worst = float(np.max(np.abs(residual(ds, quantity)))) / scale(ds, quantity)
    assert worst < RELATIVE, f"{name}: {quantity} budget off by {worst:.3g} of its scale"


def test_a_resumed_run_continues_its_budgets(tmp_path):
    """An interrupted open, injected run resumed from its checkpoint writes the budget
    terms (and everything else) of the uninterrupted run, bit for bit: the checkpoint
    carries the accumulators."""
    case, overrides = RUNS["cone-spray-duct-1d"]
    overrides = [*overrides, "output.interval=1e-4"]
    whole = tmp_path / "whole"
    run_simulation(Simulation(shipped_case(case, *overrides)), whole)
    calls = []

    def interrupt_after_two_outputs(sim):
        calls.append(sim.time)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # handled: the run stops after one step

    parts = tmp_path / "parts"
    with pytest.raises(Interrupted):
        run_simulation(
            Simulation(shipped_case(case, *overrides)), parts, on_output=interrupt_after_two_outputs
        )
    run_simulation(Simulation(shipped_case(case, *overrides)), parts, resume=True)
    with xr.open_dataset(whole / "fields.nc") as want, xr.open_dataset(parts / "fields.nc") as got:
        assert "boundary_mass_in" in got and float(got["boundary_mass_in"][-1]) != 0.0
        xr.testing.assert_identical(got.load(), want.load())


SHIPPED = sorted(path.parent.name for path in CASES.glob("*/case.toml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_case_closes_its_budgets_from_its_file(name, tmp_path):
    # each shipped case for a fortieth of its time (two outputs): open or periodic, with or
    # without spray, every budget it writes closes to round-off (for a periodic case
    # without spray the terms are absent and the totals themselves are conserved)
    end = tomllib.loads((CASES / name / "case.toml").read_text(encoding="utf-8"))["time"]["end"]
    overrides = [f"time.end={end / 40!r}", f"output.interval={end / 80!r}"]
    out = tmp_path / "out"
    run_simulation(Simulation(shipped_case(name, *overrides, "output.checkpoint_every=0")), out)
    with xr.open_dataset(out / "fields.nc") as ds:
        ds.load()
    checked = 0
    for quantity, names in BUDGETS.items():
        if names[0] not in ds:
            continue
        worst = float(np.max(np.abs(residual_present(ds, quantity)))) / scale(ds, quantity)
        assert worst < RELATIVE, f"{name}: {quantity} budget off by {worst:.3g} of its scale"
        checked += 1
    assert checked >= 3  # mass, x momentum, energy at least


def residual_present(ds: xr.Dataset, quantity: str) -> np.ndarray:
    """``residual`` with the terms a case does not write (no spray, no open side) zero."""
    total, *terms = BUDGETS[quantity]
    signs = (1.0, -1.0, 1.0, 1.0)
    change = ds[total].values - ds[total].values[0]
    explained = sum(
        sign * ds[name].values
        for sign, name in zip(signs, terms, strict=True)
        if name and name in ds
    )
    return change - explained
