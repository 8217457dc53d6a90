"""The laminar stage kernel compiles its face loop to SIMD code (``gas.finite_volume``)."""

from __future__ import annotations

import re

import numba
import numpy as np
from helpers import X86_SIMD

from spraysolver.bench.workloads import gas_case
from spraysolver.gas.finite_volume import stage_kernel
from spraysolver.jit import set_llvm_options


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
