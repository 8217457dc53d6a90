"""Inflow and outflow boundaries: exact boundary fluxes for supersonic inflow."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import case_from_dict, interior, simulate

R_AIR = 8.314462618 / 0.0289647  # J kg-1 K-1, the default carrier
RHO0, U0, P0 = 1.2, 800.0, 1.0e5  # u > c = 342 m/s: supersonic, every wave leaves downstream


def channel(dim: int, inflow: dict, end: float = 5e-4) -> dict:
    mesh = {"dim": dim, "nx": 60, "x": [0.0, 1.0]}
    boundary = {"x_low": {"type": "inflow", **inflow}, "x_high": "outflow"}
    if dim == 2:
        mesh.update(ny=3, y=[0.0, 0.05])
        boundary.update(y_low="periodic", y_high="periodic")
    return {
        "mesh": mesh,
        "time": {"end": end, "cfl": 0.8},
        "initial": {"type": "uniform", "rho": RHO0, "u": U0, "p": P0},
        "boundary": boundary,
    }


@pytest.mark.parametrize("inflow_thermo", [{"p": P0}, {"T": P0 / (RHO0 * R_AIR)}])
def test_inflow_of_the_same_state_keeps_a_uniform_flow(inflow_thermo):
    sim = simulate(case_from_dict(channel(1, {"rho": RHO0, "u": U0, **inflow_thermo})))
    U = interior(sim)
    # T given instead of p is converted with p = rho R T: equal to round-off, not exactly
    np.testing.assert_allclose(U, U[:, :, :1].repeat(U.shape[2], axis=2), rtol=2e-15, atol=0)
    np.testing.assert_allclose(U[0], RHO0, rtol=2e-15)


@pytest.mark.parametrize("dim", [1, 2])
def test_supersonic_inflow_adds_exactly_the_inflow_flux(dim):
    """A denser stream enters at the same velocity and pressure (a contact wave).

    The inlet face is supersonic, so its flux is exactly F(inflow state); the outlet
    carries F(initial state) until the contact arrives. Total mass therefore grows by
    exactly (rho_in - rho0) u t per unit inlet area.
    """
    rho_in, end = 3.0, 5e-4  # the contact travels 0.4 m of the 1 m channel
    case = case_from_dict(channel(dim, {"rho": rho_in, "u": U0, "p": P0}, end=end))
    from spraysolver.simulation import Simulation

    sim = Simulation(case)
    width = 0.05 if dim == 2 else 1.0
    before = sim.gas.totals()
    sim.advance_to(end)
    gained = sim.gas.totals()[0] - before[0]
    np.testing.assert_allclose(gained, (rho_in - RHO0) * U0 * end * width, rtol=1e-12)
    # and the entering gas fills the channel behind the contact at x = 0.4 m, which the
    # scheme smears over several cells (measured 1.5e-6 relative at 0.2 m upstream of it)
    rho = interior(sim)[0, 0]
    x = sim.grid.x_centres
    np.testing.assert_allclose(rho[x < 0.2], rho_in, rtol=1e-4)
    np.testing.assert_allclose(rho[x > 0.6], RHO0, rtol=1e-6)
