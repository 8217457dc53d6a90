"""Sod shock tube against the independent exact Riemann solver in ``exact_riemann.py``."""

from __future__ import annotations

import numpy as np
import pytest
from exact_riemann import cell_averages
from helpers import shipped_case, simulate

LEFT = (1.0, 0.0, 1.0e5)  # rho (kg m-3), u (m s-1), p (Pa), as in the case file
RIGHT = (0.125, 0.0, 1.0e4)
END = 6.0e-4


def density_l1_error(nx: int, *overrides: str) -> float:
    """L1 norm (kg m-2) of the density error at t = 0.6 ms on ``nx`` cells."""
    case = shipped_case("sod-shock-tube", f"mesh.nx={nx}", *overrides)
    sim = simulate(case)
    gamma = float(sim.mixture.gamma(0.0))  # the case's carrier: cp = 3.5 R, gamma = 1.4
    rho_exact, _, _ = cell_averages(LEFT, RIGHT, gamma, sim.grid.x_edges, 0.5, END)
    rho = sim.gas.interior(sim.gas.U)[0, 0]
    return float(np.sum(np.abs(rho - rho_exact)) * sim.grid.dx)


def test_case_gamma_is_1_4():
    case = shipped_case("sod-shock-tube")
    sim = simulate(case, end=1e-12)
    assert sim.mixture.gamma(0.0) == pytest.approx(1.4, rel=1e-12)


def test_sod_400_cells_error_and_refinement():
    errors = {nx: density_l1_error(nx) for nx in (100, 200, 400)}
    # Bound at 400 cells: MUSCL-MC + HLLC smears the contact over ~3-4 cells and the shock
    # over ~2, each contributing about jump x width x dx; the measured error is 1.50e-3.
    # First-order Godunov + HLLC at 400 cells gives 8.1e-3 and minmod 2.3e-3, so 2.5e-3
    # leaves 60 % margin for platform differences yet fails a scheme that lost its slopes.
    assert errors[400] < 2.5e-3, errors
    assert errors[100] > errors[200] > errors[400]
    # Discontinuous solution: the L1 error of a second-order TVD scheme converges at about
    # order 2/3 at the contact and 1 at the shock (e.g. LeVeque 2002, sec. 8.7); an
    # observed order between 0.6 and 1.1 over 100-400 cells is the expected range.
    order = np.log2(errors[100] / errors[400]) / 2
    assert 0.6 < order < 1.1, (errors, order)


@pytest.mark.parametrize("flux", ["hllc", "rusanov"])
@pytest.mark.parametrize("reconstruction", ["minmod", "van-leer", "mc"])
def test_every_limiter_beats_first_order(flux, reconstruction):
    """Each MUSCL limiter is markedly more accurate than Godunov's first-order scheme."""
    first = density_l1_error(200, f"gas.flux='{flux}'", "gas.reconstruction='first-order'")
    muscl = density_l1_error(200, f"gas.flux='{flux}'", f"gas.reconstruction='{reconstruction}'")
    # measured at 200 cells: minmod, the most diffusive limiter, has 0.31-0.32 of the
    # first-order error (HLLC 4.1e-3 vs 1.27e-2, Rusanov 5.4e-3 vs 1.74e-2); 0.5 is a margin
    assert muscl < 0.5 * first, (first, muscl)


def test_first_order_error_level():
    """First-order Godunov + HLLC converges to the exact answer, at order ~1/2 at the contact
    (LeVeque 2002, sec. 8.7) and 1 at the shock; measured 0.65 over 200-400 cells."""
    e200 = density_l1_error(200, "gas.reconstruction='first-order'")
    e400 = density_l1_error(400, "gas.reconstruction='first-order'")
    assert 0.5 < np.log2(e200 / e400) < 0.9


def test_ssp_rk3_matches_exact_solution():
    error = density_l1_error(400, "time.integrator='ssp-rk3'")
    assert error < 2.5e-3  # measured 1.29e-3; same bound and reasoning as the SSP-RK2 test
