"""The laminar kernels run their property loops in SIMD code: the stage's face loop
(``gas.finite_volume``) and the cell loop of ``gas.transport.max_diffusive_rate``."""

from __future__ import annotations

import re

import numba
import numpy as np
from helpers import X86_SIMD

from spraysolver.bench.workloads import gas_case
from spraysolver.gas.finite_volume import stage_kernel
from spraysolver.gas.transport import max_diffusive_rate
from spraysolver.jit import set_llvm_options
from spraysolver.materials.film import film_properties


@X86_SIMD
def test_the_laminar_face_loop_is_vectorised():
    """With laminar transport the face loop evaluates the film properties at every face;
    it must still run in SIMD registers, so the kernel must contain packed divisions, which
    scalar code never uses. The properties are passed as tuples for this
    (``materials.film.as_tuples``): with the params arrays the reference counting of every
    call in the loop kept it scalar (no packed division at all, a laminar step 6-13x the
    inviscid one). Compiled afresh (the on-disk cache keeps no assembly to inspect), with
    the LLVM options spraysolver's kernels compile with."""
    set_llvm_options()
    fresh = numba.njit(error_model="numpy")(stage_kernel("mc", "hllc", "laminar").py_func)
    gas, _, dt = gas_case(8, 8, "laminar")
    W = gas.update_primitives()
    U = gas.U.copy()
    args = (gas.source, 0.0, 1.0, dt, dt, gas.x_faces, gas.y_faces, gas._geometry, gas.thermo)
    fresh(W, U, gas.U.copy(), *args, gas._fuel, gas._carrier, 0, 8)
    assert np.all(np.isfinite(U))
    asm = fresh.inspect_asm(fresh.signatures[0])
    assert re.search(r"\bv?divpd\s", asm)


def test_the_laminar_rate_limit_is_the_max_of_the_cell_rates_bit_for_bit():
    """``max_diffusive_rate`` (cell rates into a row buffer, then their max) returns what a
    plain loop over the cells gives, to the last bit: the max is exact and is taken in the
    same order."""
    gas, _, _ = gas_case(12, 10, "laminar")
    W, g, thermo = gas.update_primitives(), gas._geometry, gas.thermo
    R_c, cv_c, R_v, cv_v = thermo[:4]
    geometry = 2.0 * (g.inv_dx * g.inv_dx + g.inv_dy * g.inv_dy)
    expected = 0.0
    for j in range(g.gy, g.gy + g.ny):
        for i in range(g.gx, g.gx + g.nx):
            rho, p, Y = W[0, j, i], W[3, j, i], W[4, j, i]
            T = p / (rho * ((1.0 - Y) * R_c + Y * R_v))
            mu, k, _, _, rho_D = film_properties(T, Y, gas._fuel, gas._carrier)
            nu = max((4.0 / 3.0) * mu, k / ((1.0 - Y) * cv_c + Y * cv_v), rho_D) / rho
            expected = max(expected, nu * geometry)
    assert max_diffusive_rate(W, thermo, gas._fuel, gas._carrier, g) == expected > 0.0


@X86_SIMD
def test_the_laminar_rate_limit_is_vectorised():
    """The cell loop of ``max_diffusive_rate`` (film properties at every cell, once per
    step) compiles to packed divisions; with the reduction in the same loop it ran scalar.
    Compiled afresh, as above."""
    set_llvm_options()
    fresh = numba.njit(error_model="numpy")(max_diffusive_rate.py_func)
    gas, _, _ = gas_case(8, 8, "laminar")
    W = gas.update_primitives()
    assert fresh(W, gas.thermo, gas._fuel, gas._carrier, gas._geometry) > 0.0
    assert re.search(r"\bv?divpd\s", fresh.inspect_asm(fresh.signatures[0]))
