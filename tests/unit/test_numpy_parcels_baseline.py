"""The plain-NumPy parcel step (benchmarks/numpy_parcels.py) computes what the numba kernel does.

Both codes evaluate the same formulas in the same order; they differ only where NumPy forces
it: NumPy's ``power``/``exp``/``expm1``/``log1p`` may be SIMD implementations a few ulp from
libm, and the scatter sums each cell's contributions per block and stencil corner rather
than per parcel. The parcel state of one step is well conditioned (exponential relaxations), so it
agrees to ~1e-15. The deposited mass ``m_n - m_new`` and energy are differences of nearly
equal numbers (about 1e-3 of a droplet evaporates in a step), so an ulp in ``m_new`` is
amplified ~1e3: the sources agree to ~1e-13 of their largest magnitude. ``RTOL = 1e-12``
leaves room for that and is still nine orders of magnitude below any modelling difference:
Stokes drag instead of Schiller-Naumann moves ``u`` by ~1e-1 relative in one step
(``test_a_different_drag_law_is_detected``).
"""

from __future__ import annotations

import numpy as np
import pytest

from spraysolver.bench import workloads as bench

RTOL = 1e-12
N_PARCELS = 2000


@pytest.fixture(scope="module")
def case():
    from spraysolver.materials.air import AIR
    from spraysolver.materials.fuels import FUELS

    module, why = bench.parcel_numpy_baseline()
    if module is None:
        pytest.skip(why)
    gas, state, dt = bench.parcel_case(16, 16, N_PARCELS)
    return module, gas, state, dt, gas.grid.geometry, FUELS["n-heptane"], AIR


def numba_step(gas, state, dt, grid_args, fuel, carrier, codes):
    from spraysolver.coupling.deposition import boundary_codes
    from spraysolver.coupling.parcel_step import StepInputs, parcel_step_kernel

    s = {k: v.copy() for k, v in state.items()}
    S = np.zeros_like(gas.source)
    scale = 1.0 / (gas.grid.cell_volume * dt)
    bc = boundary_codes(dict.fromkeys(bench.SIDES, "periodic"))
    kernel = parcel_step_kernel("linear", "linear", codes)
    from spraysolver.spray.models import droplet_parameters

    parcels = tuple(s[k] for k in ("x", "y", "u", "v", "d", "T", "count", "status"))
    droplet = (fuel.params, carrier.params, droplet_parameters({}))
    kernel(
        StepInputs(gas.W, gas.thermo, S, scale, grid_args, bc, (1.0, 1.0), dt, droplet, False, 0.0),
        parcels,
    )
    return s, S


def numpy_step(module, gas, state, dt, grid_args, fuel, carrier, chunk=None):
    s = {k: v.copy() for k, v in state.items()}
    S = np.zeros_like(gas.source)
    scale = 1.0 / (gas.grid.cell_volume * dt)
    module.parcel_step(
        gas.W,
        gas.thermo,
        S,
        scale,
        grid_args,
        s["x"],
        s["y"],
        s["u"],
        s["v"],
        s["d"],
        s["T"],
        s["count"],
        s["status"],
        dt,
        fuel.params,
        carrier.params,
        chunk=chunk or module.CHUNK,
    )
    return s, S


def max_differences(a, Sa, b, Sb):
    parcels = {k: float(np.max(np.abs(b[k] - a[k]) / np.abs(a[k]))) for k in "uvdTxy"}
    scale = np.abs(Sa).max(axis=(1, 2))
    sources = np.abs(Sb - Sa).max(axis=(1, 2)) / scale
    return parcels, sources


def test_one_step_agrees_with_the_numba_kernel(case) -> None:
    from spraysolver.spray.droplet import resolve_models

    module, gas, state, dt, grid_args, fuel, carrier = case
    codes = resolve_models(*bench.PARCEL_MODELS)
    a, Sa = numba_step(gas, state, dt, grid_args, fuel, carrier, codes)
    b, Sb = numpy_step(module, gas, state, dt, grid_args, fuel, carrier)
    parcels, sources = max_differences(a, Sa, b, Sb)
    assert all(value < RTOL for value in parcels.values()), parcels
    assert np.all(sources < RTOL), sources
    assert np.array_equal(a["status"], b["status"])
    # the step did something in every quantity: the comparison is not trivial
    for k in "uvdT":
        assert np.max(np.abs(a[k] - state[k]) / np.abs(state[k])) > 1e-6, k
    assert np.all(np.abs(Sa).max(axis=(1, 2)) > 0.0)
    np.testing.assert_allclose(Sa[0], Sa[4], rtol=0, atol=0)  # mass to rho and rho Y


def test_a_different_drag_law_is_detected(case) -> None:
    """The tolerance can fail: Stokes drag instead of Schiller-Naumann breaks the agreement."""
    from spraysolver.spray.droplet import resolve_models

    module, gas, state, dt, grid_args, fuel, carrier = case
    codes = resolve_models("stokes", *bench.PARCEL_MODELS[1:])
    a, Sa = numba_step(gas, state, dt, grid_args, fuel, carrier, codes)
    b, Sb = numpy_step(module, gas, state, dt, grid_args, fuel, carrier)
    parcels, sources = max_differences(a, Sa, b, Sb)
    assert parcels["u"] > 1e3 * RTOL and parcels["v"] > 1e3 * RTOL
    assert sources[1] > 1e3 * RTOL


def test_dead_and_stuck_parcels_are_left_alone(case) -> None:
    """Only ALIVE parcels with d > 0 move, as in the kernel (the index-selection path, here
    in several blocks, the last one partial)."""
    from spraysolver.spray.droplet import resolve_models
    from spraysolver.spray.parcels import DEAD

    module, gas, state, dt, grid_args, fuel, carrier = case
    state = {k: v.copy() for k, v in state.items()}
    state["status"][::7] = DEAD
    codes = resolve_models(*bench.PARCEL_MODELS)
    a, Sa = numba_step(gas, state, dt, grid_args, fuel, carrier, codes)
    b, Sb = numpy_step(module, gas, state, dt, grid_args, fuel, carrier, chunk=500)
    parcels, sources = max_differences(a, Sa, b, Sb)
    assert all(value < RTOL for value in parcels.values()), parcels
    assert np.all(sources < RTOL), sources
    assert np.array_equal(a["status"], b["status"])
    assert np.array_equal(b["x"][::7], state["x"][::7])
