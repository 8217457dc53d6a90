"""Smooth 2D problem: a density wave advected diagonally converges at second order."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import shipped_case, simulate

CROSSING = 5.0e-3  # s: the wave (200 m/s in x and y) crosses the 1 m box once


def exact_density(case, sim, t: float) -> np.ndarray:
    """Exact cell averages of rho = rho0 (1 + A sin(2 pi (x - u t + y - v t))) on the mesh.

    Written independently of the solver: the cell average of sin(kx x + ky y) over a
    dx x dy cell is the centre value times sinc(kx dx/2) sinc(ky dy/2).
    """
    init, g = case.initial, sim.grid
    X, Y = np.meshgrid(g.x_centres - init.u * t, g.y_centres - init.v * t)
    damping = np.sinc(g.dx) * np.sinc(g.dy)  # numpy: sinc(z) = sin(pi z)/(pi z), z = k h/(2 pi)
    return init.rho * (1.0 + init.amplitude * damping * np.sin(2.0 * np.pi * (X + Y)))


def l1_density_error(nx: int, *overrides: str, crossings: float = 1.0) -> float:
    """Mean absolute density error (kg m-3) after ``crossings`` passes of the box."""
    end = crossings * CROSSING
    case = shipped_case(
        "density-wave-2d", f"mesh.nx={nx}", f"mesh.ny={nx}", f"time.end={end}", *overrides
    )
    sim = simulate(case)
    rho = sim.gas.interior(sim.gas.U)[0]
    return float(np.abs(rho - exact_density(case, sim, end)).mean())


def observed_orders(errors: list[float]) -> np.ndarray:
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


@pytest.mark.parametrize("reconstruction", ["mc", "van-leer"])
def test_muscl_ssp_rk2_second_order(reconstruction):
    # A quarter crossing keeps the fast set fast. TVD limiters clip smooth extrema to first
    # order in a shrinking neighbourhood, so L1 orders approach 2 from below: measured
    # 1.85, 1.96, 2.00 (MC) and 1.93, 1.99, 2.04 (van Leer) for 32 -> 64 -> 128 -> 256.
    errors = [
        l1_density_error(n, f"gas.reconstruction='{reconstruction}'", crossings=0.25)
        for n in (64, 128, 256)
    ]
    orders = observed_orders(errors)
    assert orders.min() >= 1.9, (errors, orders)


def test_first_order_is_first_order():
    errors = [
        l1_density_error(n, "gas.reconstruction='first-order'", crossings=0.5) for n in (32, 64)
    ]
    orders = observed_orders(errors)
    # Godunov's scheme: order 1 asymptotically, lower while the wave is strongly damped
    # (measured 0.61, 0.79, 0.89 for 16->32->64->128); it must not look second order
    assert 0.6 < orders[0] < 1.1, (errors, orders)


@pytest.mark.slow
def test_full_crossing_second_order_to_512():
    # A full crossing accumulates more limiter clipping at the extrema: MC measured 1.81,
    # 1.93, 1.96 for 64 -> 128 -> 256 -> 512, so the asymptotic range starts at 128 here.
    errors = [l1_density_error(n) for n in (128, 256, 512)]
    orders = observed_orders(errors)
    assert orders.min() >= 1.9, (errors, orders)
