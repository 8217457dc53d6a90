"""Deterministic convergence of the coupled solver on ``cases/evaporating-cloud-1d``.

The parcels come from the ``lattice`` sampler (no randomness) with many parcels per cell
and ``linear`` deposition, whose error from the finite parcel number is far below the
discretisation error (raising the parcels per cell from 32 to 128 changes the differences
below by < 1e-4 of themselves, measured), so what is measured is the order of the
deterministic scheme. Errors are L1 norms (mean over cells) of the gas ``u`` and
``Y_vapor`` at the end, each level against the next finer run restricted to it by exact
cell averaging (factor 2), so ``log2(E(nx) / E(2 nx))`` is the observed order.

Space-time refinement (``dt`` from the acoustic CFL, so ``dt ~ dx``): second order needs
every part second order in space and time. Time refinement at a fixed mesh isolates the
splitting: Strang is second order, Lie first.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import shipped_case

from spraysolver.simulation import Simulation

END = 5e-4  # s: the cloud has moved ~3 cells of the coarsest mesh, the gas ~1/2 domain


def solution(nx: int, *overrides: str, ppc: int = 16) -> dict[str, np.ndarray]:
    """``u`` and ``Y_vapor`` at ``END`` on ``nx`` cells, ``ppc`` lattice parcels per cell."""
    case = shipped_case(
        "evaporating-cloud-1d",
        f"mesh.nx={nx}",
        f"time.end={END}",
        'parcels.sampling="lattice"',
        f"parcels.n_ref={ppc * nx}",
        f"parcels.nx_ref={nx}",
        'coupling.deposition="linear"',
        *overrides,
    )
    sim = Simulation(case)
    sim.advance_to(END)
    W = sim.gas.interior(sim.gas.update_primitives())[:, 0]
    return {"u": W[1], "Y_vapor": W[4]}


def restrict(values: np.ndarray, n: int) -> np.ndarray:
    """Exact cell averages of a fine-mesh field on ``n`` coarse cells."""
    return values.reshape(n, -1).mean(axis=1)


def orders(runs: list[dict], name: str, coarse_to_fine: bool = True) -> list[float]:
    """Observed orders from successive differences of ``runs`` (coarse to fine)."""
    n = [runs[k][name].size for k in range(len(runs))]
    diffs = [
        np.mean(np.abs(runs[k][name] - restrict(runs[k + 1][name], n[k])))
        for k in range(len(runs) - 1)
    ]
    return [math.log2(diffs[k] / diffs[k + 1]) for k in range(len(diffs) - 1)]


def test_space_time_refinement_is_second_order_in_Y_vapor():
    runs = [solution(nx) for nx in (32, 64, 128)]
    # measured 2.31 (Y_vapor) and 2.67 (u; 1.6 before the film properties came from mixture
    # rules, which slowed the evaporation: u is pre-asymptotic at 32 cells, where the MC
    # limiter clips the acoustic extrema; the slow test below has u reach 1.8 on 128-512)
    assert orders(runs, "Y_vapor")[0] >= 1.8
    assert orders(runs, "u")[0] >= 1.4


@pytest.mark.slow
def test_space_time_refinement_is_second_order_on_finer_levels():
    """Measured with the film properties from mixture rules: Y_vapor 2.22, 2.16 and u 1.67,
    1.80 on 64-128-256 and 128-256-512. Before (the film conductivity mu_air cp / 0.71,
    faster evaporation) u was 1.87 on 64-256 and this test asked >= 1.8 of every order; the
    slower evaporation moved u's asymptotic range up by one level, so u is required to reach
    1.8 on the finest triple and to approach 2 from below, not to be there at 64 cells."""
    runs = [solution(nx) for nx in (64, 128, 256, 512)]
    assert min(orders(runs, "Y_vapor")) >= 1.8
    u = orders(runs, "u")
    assert u[-1] >= 1.8 and u[0] < u[-1] <= 2.2, u


def time_refinement(splitting: str, steps: tuple[float, ...]) -> dict[str, list[float]]:
    runs = [solution(32, f"time.dt={dt}", f'coupling.splitting="{splitting}"') for dt in steps]
    # same mesh: differences of the fields themselves (restrict() with a factor of 1)
    return {name: orders(runs, name) for name in ("u", "Y_vapor")}


def test_strang_splitting_is_second_order_in_time():
    # dt = 8e-7 s is acoustic CFL 0.35 on 32 cells; measured orders 2.0 for both fields
    found = time_refinement("strang", (8e-7, 4e-7, 2e-7))
    assert min(found["u"] + found["Y_vapor"]) >= 1.8, found


def test_lie_splitting_is_first_order_in_time():
    # measured 0.99 for Y_vapor; u reaches first order only below dt = 1e-7 s (its
    # successive differences are 1.2, 1.1, 0.65, 0.35 e-3 m/s from dt = 4e-7 s)
    found = time_refinement("lie", (8e-7, 4e-7, 2e-7))
    assert 0.8 <= found["Y_vapor"][0] <= 1.2, found
