"""Exact discrete conservation, source terms, and the 1D = 2D identity."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import case_from_dict, interior, shipped_case, simulate

from spraysolver.gas.thermo import ENERGY, MOM_X, MOM_Y, RHO, RHO_Y


def blob_case(boundary: str, flux: str = "hllc", reconstruction: str = "mc") -> dict:
    """A 2D box with a strong off-centre pressure and vapour blob (shocks, walls, mixing)."""
    side = boundary
    return {
        "mesh": {"dim": 2, "nx": 40, "ny": 30, "x": [0.0, 1.0], "y": [0.0, 0.75]},
        "time": {"end": 0.3, "cfl": 0.6},
        "gas": {"flux": flux, "reconstruction": reconstruction},
        "initial": {"type": "riemann", "axis": "x", "position": 0.3,
                    "left": {"rho": 1.0, "u": 0.5, "v": 0.2, "p": 1.0, "Y_vapor": 0.3},
                    "right": {"rho": 0.125, "u": -0.2, "v": 0.1, "p": 0.1}},
        "boundary": {"x_low": side, "x_high": side, "y_low": side, "y_high": side},
    }  # fmt: skip


def perturb(sim, seed: int = 3) -> None:
    """Make the state genuinely 2D with a reproducible smooth perturbation of density."""
    g = sim.grid
    X, Y = np.meshgrid(g.x_centres, g.y_centres)
    U = sim.gas.interior(sim.gas.U)
    factor = 1.0 + 0.3 * np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y / 0.75 + seed)
    U *= factor  # scales every conservative variable: same velocity, T and Y, more mass


def run(raw: dict):
    from spraysolver.simulation import Simulation

    case = case_from_dict(raw)
    sim = Simulation(case)
    perturb(sim)
    before = sim.gas.totals()
    scale = sim.gas.interior(np.abs(sim.gas.U)).sum(axis=(1, 2)) * sim.grid.cell_volume
    sim.advance_to(case.time.end)
    return sim, before, sim.gas.totals(), scale


# Round-off: each step adds ~nx*ny face-flux differences of size ~|U| eps; over ~100 steps
# the random-walk sum stays near 1e-14 relative. 1e-12 is the bar.
TOL = 1e-12


@pytest.mark.parametrize(("flux", "reconstruction"), [("hllc", "mc"), ("rusanov", "minmod")])
def test_periodic_box_conserves_mass_momentum_energy(flux, reconstruction):
    sim, before, after, scale = run(blob_case("periodic", flux, reconstruction))
    assert sim.steps > 50
    change = np.abs(after - before) / scale
    assert change.max() < TOL, change


def test_walled_box_conserves_mass_energy_vapour():
    sim, before, after, scale = run(blob_case("wall"))
    for k in (RHO, ENERGY, RHO_Y):  # wall pressure forces change the momentum, nothing else
        assert abs(after[k] - before[k]) / scale[k] < TOL, k
    # the momentum does change: a non-trivial check that walls push back
    assert abs(after[MOM_X] - before[MOM_X]) / scale[MOM_X] > 1e-3


def test_uniform_source_changes_totals_by_source_volume_time():
    raw = {
        "mesh": {"dim": 2, "nx": 12, "ny": 8, "x": [0.0, 0.3], "y": [0.0, 0.2]},
        "time": {"end": 0.01, "cfl": 0.5},
        "initial": {"type": "uniform", "rho": 1.2, "u": 3.0, "v": -1.0, "T": 600.0},
    }
    from spraysolver.simulation import Simulation

    case = case_from_dict(raw)
    sim = Simulation(case)
    rates = np.array([0.5, 2.0, -1.0, 3.0e4, 0.5])  # kg m-3 s-1, N m-3, W m-3, kg m-3 s-1
    sim.gas.source[...] = 0.0
    sim.gas.interior(sim.gas.source)[...] = rates[:, None, None]
    before = sim.gas.totals()
    U0 = interior(sim)
    sim.advance_to(case.time.end)
    volume = 0.3 * 0.2
    expected = before + rates * volume * case.time.end
    np.testing.assert_allclose(sim.gas.totals(), expected, rtol=1e-13, atol=0)
    # A uniform state stays uniform, and RK2 integrates a constant rate exactly:
    np.testing.assert_allclose(interior(sim), U0 + rates[:, None, None] * case.time.end, rtol=1e-13)


def test_local_source_changes_totals_exactly():
    """A source in one cell of a moving periodic flow: fluxes redistribute, totals move by S V t."""
    from spraysolver.simulation import Simulation

    case = shipped_case("density-wave-2d", "mesh.nx=16", "mesh.ny=16", "time.end=5e-4")
    sim = Simulation(case)
    rates = np.array([2.0, 1.0, -3.0, 50.0, 2.0])
    sim.gas.interior(sim.gas.source)[:, 5, 7] = rates
    before = sim.gas.totals()
    sim.advance_to(case.time.end)
    cell = sim.grid.cell_volume
    np.testing.assert_allclose(
        sim.gas.totals(), before + rates * cell * case.time.end, rtol=1e-12, atol=1e-14
    )


def sod_1d_and_2d(axis: str, y_boundary: str):
    """The Sod tube with a fixed step, run in 1D and as a 2D strip uniform across."""
    common = {"time": {"end": 0.2, "dt": 5e-4}, "gas": {"flux": "hllc", "reconstruction": "mc"}}
    left, right = {"rho": 1.0, "p": 1.0, "Y_vapor": 0.2}, {"rho": 0.125, "p": 0.1}
    one = case_from_dict(
        {
            **common,
            "mesh": {"dim": 1, "nx": 100, "x": [0.0, 1.0]},
            "initial": {"type": "riemann", "position": 0.5, "left": left, "right": right},
            "boundary": {"x_low": "outflow", "x_high": "outflow"},
        }
    )
    along, across = ("x", "y") if axis == "x" else ("y", "x")
    mesh = {"dim": 2, f"n{along}": 100, f"n{across}": 4, along: [0.0, 1.0], across: [0.0, 0.04]}
    two = case_from_dict(
        {
            **common,
            "mesh": mesh,
            "initial": {
                "type": "riemann",
                "axis": axis,
                "position": 0.5,
                "left": left,
                "right": right,
            },
            "boundary": {
                f"{along}_low": "outflow",
                f"{along}_high": "outflow",
                f"{across}_low": y_boundary,
                f"{across}_high": y_boundary,
            },
        }
    )
    return simulate(one), simulate(two)


@pytest.mark.parametrize("y_boundary", ["periodic", "wall", "outflow"])
def test_1d_problem_run_as_2d_gives_the_1d_answer(y_boundary):
    s1, s2 = sod_1d_and_2d("x", y_boundary)
    U1, U2 = interior(s1), interior(s2)
    assert s1.steps == s2.steps == 400
    for row in range(U2.shape[1]):
        # Each cell adds the difference of its two y-face fluxes, which are computed from
        # identical inputs and cancel exactly, so the agreement is to the last bit.
        np.testing.assert_array_equal(U2[:, row], U1[:, 0])


def test_1d_problem_along_y_gives_the_1d_answer():
    """The y sweep is the x sweep with the velocity components exchanged."""
    s1, s2 = sod_1d_and_2d("y", "periodic")
    U1, U2 = interior(s1), interior(s2)
    for col in range(U2.shape[2]):
        column = U2[:, :, col]
        np.testing.assert_array_equal(column[[RHO, ENERGY, RHO_Y]], U1[[RHO, ENERGY, RHO_Y], 0])
        np.testing.assert_array_equal(column[MOM_Y], U1[MOM_X, 0])
        np.testing.assert_array_equal(column[MOM_X], 0.0)
