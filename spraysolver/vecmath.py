"""Elementary functions written in plain arithmetic, so that loops calling them vectorise.

numba lowers ``math.exp``, ``math.log``, ``x ** y`` ... to calls into the C library, one
element at a time: LLVM cannot turn a loop that calls them into SIMD code (numba's vector
math library, SVML, needs an LLVM build that pip's llvmlite does not have). The droplet
models evaluate about twenty of these functions per parcel and step, so in the parcel
kernels the scalar calls were most of the time. The functions here are built only from
``+ - * /``, ``sqrt``, fused multiply-add, comparisons (selects) and bit moves between a
double and its 64-bit integer, all of which LLVM vectorises (8 lanes with AVX-512).

Methods (Muller, *Elementary Functions: Algorithms and Implementation*, 3rd ed. 2016,
ch. 11; the argument reductions are those of Cody & Waite 1980):

* ``exp(x) = 2^k (1 + q(r))`` with ``k = round(x / ln 2)``, ``r = x - k ln 2`` in
  ``[-ln2/2, ln2/2]`` (``ln 2`` split in two parts so that ``k ln2_hi`` is exact) and ``q``
  the Taylor polynomial of ``expm1`` to degree 13 (truncation below 4e-18); ``2^k`` is
  applied in two factors so that overflow to ``inf`` comes out right. Results that would
  be subnormal (``x < ln 2^-1022 = -708.4``) are returned as 0 and never formed: on x86
  an operation with a subnormal result takes a microcode assist of order a hundred cycles,
  also in a SIMD lane whose result is discarded (``pow(0, y)`` is ``exp(-inf)``: the
  Watson latent heat above the critical temperature hit it in every lane), and no
  quantity of the models comes near 1e-308.
* ``expm1(x) = (2^k - 1) + 2^k q(r)``, free of cancellation (``= q(r)`` for ``k = 0``).
* ``log(x) = k ln 2 + log(m)``, ``x = 2^k m`` with ``m`` in ``[sqrt(1/2), sqrt(2))``;
  ``log(1 + f) = f - s (f - 2 R(s^2))`` with ``s = f / (2 + f)`` and ``R`` the atanh series
  ``z/3 + z^2/5 + ... + z^10/21`` (``z = s^2 <= 0.0295``: truncation below 1e-18).
* ``log1p(x) = log(u) + (x - (u - 1))/u`` with ``u = 1 + x``: ``u - 1`` is exact, so the
  second term is the first-order correction for the rounding of ``u`` (its neglected
  square is below 2^-106).
* ``pow(x, y) = exp(y log x)`` for ``x >= 0``: relative error about ``(1 + |y ln x|)``
  ulp (about 1e-15 for the correlation exponents used here).

Accuracy (``tests/unit/test_vecmath.py``): ``exp``, ``expm1``, ``log``, ``log1p`` within 2 ulp
of the C library over their whole ranges, special values (``0, inf, nan``, subnormal
arguments) as IEEE 754 prescribes, apart from the flush of subnormal ``exp`` results.
Every operation is an IEEE operation in a fixed order (no ``fastmath``), so a value is
the same bit for bit whether it is computed in a SIMD lane or
in a scalar remainder loop: results do not depend on where a parcel sits in its array.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from spraysolver.jit import kernel


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (the ``llvm.fma`` intrinsic; one instruction on
    FMA hardware, vectorisable)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        double = ir.DoubleType()
        function = builder.module.declare_intrinsic(
            "llvm.fma", [double], ir.FunctionType(double, [double, double, double])
        )
        return builder.call(function, args)

    return sig, codegen


@intrinsic
def _bits(typingctx, x):
    """The IEEE 754 bit pattern of a float64 as an int64."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _from_bits(typingctx, i):
    """The float64 whose bit pattern is the int64 ``i``."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


def _split_ln2() -> tuple[float, float]:
    """``ln 2 = hi + lo`` with ``hi`` holding 32 significant bits (so ``k hi`` is exact for
    ``|k| < 2^21``) and ``lo`` the rest, rounded from 40 decimal digits of ln 2."""
    getcontext().prec = 50
    ln2 = Decimal(2).ln()
    hi = math.ldexp(math.floor(math.ldexp(float(ln2), 32)), -32)
    return hi, float(ln2 - Decimal(hi))


LN2_HI, LN2_LO = _split_ln2()
_INV_LN2 = 1.0 / math.log(2.0)
_ROUND = 6755399441055744.0  # 1.5 * 2^52: x + _ROUND rounds x to an integer, held in low bits
_ROUND_BITS = 0x4338000000000000  # the bit pattern of _ROUND
_MIN_NORMAL = 2.2250738585072014e-308
_SQRT_HALF_BITS = 0x3FE6A09E667F3BCD  # bits of sqrt(1/2)
_TWO_54 = 18014398509481984.0
EXP_UNDERFLOW = math.log(2.0**-1022)  # -708.396...: exp of less would be subnormal
_EXP_HIGH = 710.0  # exp overflows to inf above
_EXPM1_LOW = -50.0  # expm1(x) rounds to -1 below


@kernel
def _expm1_poly(r):
    """expm1(r) for ``|r| <= ln2/2``: Taylor polynomial of degree 13 (Horner, with FMA)."""
    p = fma(r, 1.0 / 6227020800.0, 1.0 / 479001600.0)
    p = fma(p, r, 1.0 / 39916800.0)
    p = fma(p, r, 1.0 / 3628800.0)
    p = fma(p, r, 1.0 / 362880.0)
    p = fma(p, r, 1.0 / 40320.0)
    p = fma(p, r, 1.0 / 5040.0)
    p = fma(p, r, 1.0 / 720.0)
    p = fma(p, r, 1.0 / 120.0)
    p = fma(p, r, 1.0 / 24.0)
    p = fma(p, r, 1.0 / 6.0)
    p = fma(p, r, 0.5)
    return fma(p * r, r, r)


@kernel
def _reduce(x):
    """``(k, r)`` with ``x = k ln 2 + r``, ``k`` an integer (int64) and ``|r| <= ln2/2``, for
    ``|x| < 2^51 ln 2``."""
    shifted = fma(x, _INV_LN2, _ROUND)
    k = shifted - _ROUND
    r = fma(-k, LN2_LO, fma(-k, LN2_HI, x))
    return _bits(shifted) - _ROUND_BITS, r


@kernel
def _pow2(k):
    """2^k for an int64 ``k`` in [-1022, 1023]."""
    return _from_bits((k + 1023) << 52)


@kernel
def exp(x: float) -> float:
    """e^x (within 2 ulp; inf above 709.8, nan for nan, and 0 below ``EXP_UNDERFLOW``:
    results that would be subnormal are flushed to zero, see the module docstring)."""
    xc = min(max(x, EXP_UNDERFLOW), _EXP_HIGH)
    k, r = _reduce(xc)
    half = k >> 1
    y = (1.0 + _expm1_poly(r)) * _pow2(half) * _pow2(k - half)
    y = 0.0 if x < EXP_UNDERFLOW else y
    return y if x == x else x


@kernel
def expm1(x: float) -> float:
    """e^x - 1, accurate also for small ``|x|`` (within 2 ulp; -1 below -50)."""
    xc = min(max(x, _EXPM1_LOW), _EXP_HIGH)
    k, r = _reduce(xc)
    q = _expm1_poly(r)
    half = _pow2(k - 1)  # 2^k / 2: finite also for k = 1024 (then y overflows to inf)
    y = q if k == 0 else 2.0 * fma(half, q, half - 0.5)
    return y if x == x else x


@kernel
def log(x: float) -> float:
    """Natural logarithm (within 2 ulp; -inf at 0, nan below 0 and for nan, inf at inf)."""
    subnormal = x < _MIN_NORMAL
    xs = x * _TWO_54 if subnormal else x
    bits = _bits(xs)
    offset = bits - _SQRT_HALF_BITS
    k = (offset >> 52) - (54 if subnormal else 0)
    m = _from_bits(bits - ((offset >> 52) << 52))  # in [sqrt(1/2), sqrt(2))
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    R = fma(z, 1.0 / 21.0, 1.0 / 19.0)
    R = fma(R, z, 1.0 / 17.0)
    R = fma(R, z, 1.0 / 15.0)
    R = fma(R, z, 1.0 / 13.0)
    R = fma(R, z, 1.0 / 11.0)
    R = fma(R, z, 1.0 / 9.0)
    R = fma(R, z, 1.0 / 7.0)
    R = fma(R, z, 1.0 / 5.0)
    R = fma(R, z, 1.0 / 3.0)
    log_m = f - s * (f - 2.0 * z * R)
    kf = float(k)
    y = fma(kf, LN2_HI, fma(kf, LN2_LO, log_m))
    if x == 0.0:
        y = -math.inf
    if not x >= 0.0:
        y = math.nan
    if x == math.inf:
        y = x
    return y


@kernel
def log1p(x: float) -> float:
    """ln(1 + x), accurate also for small ``|x|`` (within 2 ulp)."""
    u = 1.0 + x
    y = log(u)
    if u == 1.0:
        y = x
    elif 0.0 < u < math.inf:
        y -= ((u - 1.0) - x) / u
    return y


@kernel
def pow(x: float, y: float) -> float:
    """x^y for ``x >= 0`` as ``exp(y log x)`` (1 for ``y = 0``; relative error about
    ``(1 + |y ln x|)`` ulp)."""
    r = exp(y * log(x))
    return 1.0 if y == 0.0 else r
