"""The vectorisable elementary functions: accuracy against the C library over whole ranges,
IEEE special values, and the same bits in a SIMD lane as in a scalar call."""

from __future__ import annotations

import math
import re

import numba
import numpy as np
import pytest
from helpers import X86_SIMD

from spraysolver import vecmath
from spraysolver.jit import set_llvm_options


def flushed_exp(x, out=None):
    """``np.exp`` with the documented flush: 0 where the result would be subnormal."""
    return np.where(x < vecmath.EXP_UNDERFLOW, 0.0, np.exp(x))


FUNCTIONS = {
    "exp": (vecmath.exp, flushed_exp),
    "expm1": (vecmath.expm1, np.expm1),
    "log": (vecmath.log, np.log),
    "log1p": (vecmath.log1p, np.log1p),
}


def array_loop(f):
    """``out[i] = f(x[i])`` in a loop LLVM vectorises (the functions are inlined)."""

    @numba.njit(error_model="numpy")
    def loop(x, out):
        for i in range(x.size):
            out[i] = f(x[i])

    return loop


LOOPS = {name: array_loop(f) for name, (f, _) in FUNCTIONS.items()}


def evaluate(name, x):
    out = np.empty_like(x)
    LOOPS[name](x, out)
    return out


def ulp_error(value, reference):
    """|value - reference| in units of the reference's last place (0 where both agree)."""
    value, reference = np.asarray(value), np.asarray(reference)
    spacing = np.spacing(np.abs(reference))
    return np.where(value == reference, 0.0, np.abs(value - reference) / spacing)


def samples(name, rng):
    """Log- and linearly-spaced arguments over each function's whole finite range,
    including the regions where the reductions switch (|x| near ln2/2, x near 0, 1, -1)."""
    n = 200_000
    signs = rng.choice([-1.0, 1.0], n)
    if name == "exp":
        return np.concatenate([rng.uniform(-745.0, 709.7, n), rng.uniform(-1.0, 1.0, n)])
    if name == "expm1":
        return np.concatenate(
            [
                rng.uniform(-60.0, 709.7, n),
                rng.uniform(-1.0, 1.0, n),
                signs * 10.0 ** rng.uniform(-300.0, 0.0, n),
            ]
        )
    if name == "log":
        return np.concatenate(
            [
                10.0 ** rng.uniform(-307.0, 308.0, n),
                rng.uniform(0.5, 2.0, n),
                rng.uniform(0.0, 2.2e-308, n),
            ]
        )  # fmt: skip (subnormals)
    return np.concatenate(
        [
            10.0 ** rng.uniform(-300.0, 300.0, n),
            rng.uniform(-1.0, 1.0, n),
            -(10.0 ** rng.uniform(-300.0, -1e-9, n)),
        ]
    )


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_within_two_ulp_of_the_c_library(name):
    """Measured: at most 1 ulp from NumPy (glibc-accurate) for exp, log, log1p, 2 for expm1;
    the bound of 2 ulp is what the module documents (the C library itself is within 1)."""
    x = samples(name, np.random.default_rng(7))
    error = ulp_error(evaluate(name, x), FUNCTIONS[name][1](x))
    assert error.max() <= 2.0
    assert np.mean(error) < 0.2  # most results correctly rounded, not just bounded


SPECIAL = np.array(
    [
        0.0,
        -0.0,
        math.inf,
        -math.inf,
        math.nan,
        1.0,
        -1.0,
        5e-324,
        -5e-324,
        1e-310,
        709.78,
        709.79,
        -745.1,
        -745.2,
        1e-300,
        -1e-300,
        2.0,
        0.5,
    ]
)


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_special_values_follow_ieee(name):
    """Zeros, infinities, nan, subnormals, overflow and underflow thresholds: as the C
    library (nan where it gives nan; ``assert_array_equal`` treats nan as equal to nan)."""
    with np.errstate(all="ignore"):
        reference = FUNCTIONS[name][1](SPECIAL)
    value = evaluate(name, SPECIAL)
    finite = np.isfinite(reference)
    assert np.all(ulp_error(value[finite], reference[finite]) <= 2.0)
    np.testing.assert_array_equal(value[~finite], reference[~finite])


def test_pow_error_grows_only_with_y_log_x():
    """``pow = exp(y log x)``: the rounding of ``log x`` is multiplied by ``|y ln x|``, so the
    relative error is bounded by ``(2 + |y ln x|) eps`` (documented); exact cases stay exact
    where they matter (``x^0 = 1``, ``0^y = 0`` for ``y > 0``)."""
    rng = np.random.default_rng(3)
    x = 10.0 ** rng.uniform(-10.0, 10.0, 100_000)
    y = rng.uniform(-3.0, 3.0, 100_000)

    @numba.njit(error_model="numpy")
    def loop(x, y, out):
        for i in range(x.size):
            out[i] = vecmath.pow(x[i], y[i])

    out = np.empty_like(x)
    loop(x, y, out)
    reference = x**y
    bound = (2.0 + np.abs(y * np.log(x))) * np.finfo(float).eps
    assert np.all(np.abs(out / reference - 1.0) <= bound)
    special = np.empty(3)
    loop(np.array([0.0, 0.0, 3.7]), np.array([0.7, 2.0, 0.0]), special)
    np.testing.assert_array_equal(special, [0.0, 0.0, 1.0])


@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_simd_lanes_and_scalar_calls_give_the_same_bits(name):
    """No fast-math: a value does not depend on whether it is computed in a vector lane of
    the loop or one at a time (here through the dispatcher, a scalar call), so results do
    not depend on a parcel's position in its array."""
    x = samples(name, np.random.default_rng(11))[::997]
    scalar = np.array([FUNCTIONS[name][0](v) for v in x])
    np.testing.assert_array_equal(evaluate(name, x), scalar)


@X86_SIMD
def test_the_loop_is_vectorised():
    """The point of the module: LLVM turns the loop into SIMD code (packed double
    operations in the assembly) where a libm call would keep it scalar (the loop compiled
    with the LLVM options spraysolver's kernels compile with)."""
    set_llvm_options()
    evaluate("exp", np.ones(4))  # compiled here if no other test has
    asm = LOOPS["exp"].inspect_asm(LOOPS["exp"].signatures[0])
    assert re.search(r"\bv?mulpd\s", asm)  # scalar code multiplies with mulsd only
