"""MUSCL reconstruction of primitive variables with slope limiters (van Leer 1979).

For a cell with backward and forward differences ``a = w_i - w_{i-1}``, ``b = w_{i+1} - w_i``,
the limited slope (per cell width) is ``s = phi(a, b)`` and the face values are
``w_{i -+ 1/2} = w_i -+ s/2``. All limiters here are TVD (Sweby 1984), so face values stay
within the range of the neighbouring cell averages, which keeps density, pressure and
mass fraction bounded. ``first-order`` sets ``s = 0`` (Godunov's scheme).

Registry: a new limiter is one function here, one entry in ``gas.models.RECONSTRUCTION``
and one branch in ``limited_slope``.
"""

from __future__ import annotations

from spraysolver.gas.models import LIMITER_MC, LIMITER_MINMOD, LIMITER_VAN_LEER
from spraysolver.jit import kernel


@kernel
def minmod(a: float, b: float) -> float:
    """minmod(a, b): the smaller magnitude when signs agree, else 0 (Roe 1986)."""
    if a * b <= 0.0:
        return 0.0
    return a if abs(a) < abs(b) else b


@kernel
def van_leer(a: float, b: float) -> float:
    """Harmonic-mean limiter of van Leer (1974): 2ab/(a+b) when ab > 0, else 0."""
    ab = a * b
    if ab <= 0.0:
        return 0.0
    return 2.0 * ab / (a + b)


@kernel
def monotonized_central(a: float, b: float) -> float:
    """Monotonized-central limiter (van Leer 1977): minmod(2a, 2b, (a+b)/2)."""
    if a * b <= 0.0:
        return 0.0
    c = 0.5 * (a + b)
    m = min(2.0 * abs(a), 2.0 * abs(b), abs(c))
    return m if c > 0.0 else -m


@kernel(inline="always")
def limited_slope(kind: int, a: float, b: float) -> float:
    """Limited slope for the ``gas.models.RECONSTRUCTION`` code ``kind`` (a compile-time
    constant in the kernels, so the branches fold away; ``first-order`` gives 0)."""
    if kind == LIMITER_MC:
        return monotonized_central(a, b)
    if kind == LIMITER_MINMOD:
        return minmod(a, b)
    if kind == LIMITER_VAN_LEER:
        return van_leer(a, b)
    return 0.0
