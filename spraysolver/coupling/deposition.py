"""Parcel -> gas deposition: how a parcel's exchange (mass, momentum, energy) is spread on cells.

A parcel at ``x_p`` is a *cloud* of shape ``S`` centred at ``x_p``; cell ``i`` receives the
exact integral of the cloud over its extent (Hockney & Eastwood 1988, ch. 5),

    w_i(x_p) = int_{x_{i-1/2}}^{x_{i+1/2}} S(x - x_p) dx = F(x_{i+1/2} - x_p) - F(x_{i-1/2} - x_p),

with ``F`` the cloud's antiderivative (its CDF), and in 2D the tensor product
``w_ij = w_i(x_p) w_j(y_p)``. Differences of one CDF telescope, so ``sum_i w_i = 1`` to
round-off (partition of unity) and the weights are non-negative. Seen as a density estimate at
the cell centres, ``f_n(x_i) = sum_p w_i(x_p) / (n dx)`` is a kernel estimate with the
point kernel ``K = S * box`` (the cloud convolved with the cell; Schmidt & Bedford 2018 use
this form with ``K`` = box, i.e. the nearest-node estimate).

| name | cloud ``S`` (cell units ``u``) | point kernel ``K`` | cells | ``mu_2`` of ``K`` |
|---|---|---|---|---|
| ``nearest`` | delta | box ``|u| <= 1/2`` (NGP) | 1 | 1/12 |
| ``linear`` | box of width 1 (CIC) | hat ``1 - |u|`` | 2 | 1/6 |
| ``quadratic`` | hat of half-width 1 (TSC) | quadratic B-spline | 3 | 1/4 |
| ``epanechnikov`` | ``3/(4h) (1 - (u/h)^2)`` | Epanechnikov * box | <= 2h+2 | h^2/5 + 1/12 |

(the Epanechnikov cloud has support ``|u| <= h``.)

Moment properties (all kernels are symmetric, so the source estimate has bias
``f'' dx^2 mu_2 / 2 = O(dx^2)`` against the point value, ``mu_2`` from the table; against the
exact cell average the bias is ``f'' dx^2 (mu_2 - 1/12) / 2``, zero for ``nearest``; the
statistical variance is ``f int K^2 / (n dx^d)`` with ``int K^2`` = 1, 2/3, 11/20 and about
``3/(5h)`` for large ``h``: smoother kernels trade bias for variance, Epanechnikov 1969):

- the zeroth moment (what is exchanged) is conserved exactly by every kernel, boundaries
  included (below);
- the first moment (centre of mass ``sum_i w_i x_i = x_p``) is conserved exactly, away from
  non-periodic boundaries, by ``linear`` and ``quadratic`` (their point kernels are B-splines
  of degree >= 1, which reproduce linear functions; Hockney & Eastwood 1988, section 5-3);
  ``nearest`` moves it by up to ``dx/2`` (to the cell centre); ``epanechnikov`` moves it by a
  small periodic function of the sub-cell position, ``sum_m S^(2 pi m) sin(2 pi m s)/(pi m)`` in
  cells (the cloud's Fourier transform at the cell frequency aliasing the centre sawtooth; at
  most 0.006 cells for ``h = 2``, 0.011 for ``h = 1.5``, and 0 when ``h`` makes
  ``S^(2 pi m) = 0``).

The Epanechnikov half-width ``h`` (the bandwidth, support ``|x - x_p| <= h``) is given to the
kernels in cells per axis (``h = (hx, hy)``); ``bandwidth_cells`` converts a width in metres,
which stays fixed under mesh refinement (its bias then no longer shrinks with ``dx``), or one in
cells, which refines with the mesh.

Boundaries: everything lands in interior cells. A weight computed for a virtual cell beyond a
periodic side wraps to the opposite end; beyond a wall, outflow or inflow side it is folded
back by mirroring about that side (virtual cell ``-1 - m`` -> cell ``m``; ``n + m`` ->
``n - 1 - m``), repeatedly if the cloud is wider than the domain. The part of the cloud outside
the domain is thus reflected into it and the sum over cells of what is deposited equals the sum
exchanged to round-off, at every boundary type.

Position rule: as in ``spraysolver.coupling.interpolation`` (``s = (x - x0)/dx`` clamped to
``[0, n]``; a parcel on an interior face belongs to the cell on its high side, one on the high
domain edge to the last cell); only ``nearest`` has a discontinuous weight, the others are
continuous so the rule does not matter for them. A parcel outside the domain is a caller error
(``deposit`` asserts it).

The per-parcel deposit functions add ``amount[k] * w`` into the fields ``A[k]`` of a 3D
array ``A`` (components, rows, cols), for a tuple ``amount`` of one value per component:
the weights are computed once for all the quantities a parcel exchanges (mass, momentum,
energy). The columns of ``A`` are those of the ghosted gas arrays; a *window*
``win = (first, ny, base)`` says where the mesh rows are: interior row ``j`` is
``A[:, base + (j - first) mod ny]``. A whole ghosted array is the window ``(-gy, ny, 0)``;
the parcel step gives each chunk of parcels a window of the few rows it reaches
(``row_reach``), at rows ``base`` on of one array shared by the chunks. ``deposit`` is the
single-field array form. Amounts are totals per cell, not divided by the cell volume: the
caller converts to a volumetric rate.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from spraysolver.coupling.interpolation import assert_inside, cell_coordinate, containing_cell
from spraysolver.coupling.models import (
    DEPOSIT_EPANECHNIKOV,
    DEPOSIT_LINEAR,
    DEPOSIT_NEAREST,
    DEPOSIT_QUADRATIC,
)
from spraysolver.gas.models import BOUNDARY, SIDE_PERIODIC, SIDES
from spraysolver.grid import Geometry
from spraysolver.jit import kernel


def boundary_codes(kinds: Mapping[str, object]) -> np.ndarray:
    """The ``bc`` array ``(x_low, x_high, y_low, y_high)`` of ``gas.models.BOUNDARY`` codes
    (int64).

    ``kinds`` maps a side to a kind name or to an object with a ``kind`` attribute (a
    ``BoundaryCondition``); missing y sides (1D) are set periodic, which 1D never reads.
    """
    codes = np.zeros(4, dtype=np.int64)
    for n, side in enumerate(SIDES):
        kind = kinds.get(side, "periodic")
        codes[n] = BOUNDARY.code(getattr(kind, "kind", kind))
    return codes


def bandwidth_cells(h: float, unit: str, dx: float, dy: float = 1.0) -> tuple[float, float]:
    """Epanechnikov half-width in cells ``(hx, hy)`` from ``h`` in ``"cells"`` or ``"m"``."""
    if unit == "cells":
        hx = hy = float(h)
    elif unit == "m":
        hx, hy = h / dx, h / dy
    else:
        raise ValueError(f"bandwidth unit must be 'cells' or 'm', not {unit!r}")
    if not (hx > 0.0 and hy > 0.0):
        raise ValueError(f"bandwidth must be positive, got {h!r}")
    return hx, hy


@kernel(inline="always")
def fold_index(k, n, low, high):
    """Interior index (``0..n-1``) receiving the weight of (possibly virtual) cell ``k``:
    wrapped across a periodic side, mirrored about any other (codes ``low``, ``high``)."""
    while k < 0 or k >= n:
        if k < 0:
            k = k + n if low == SIDE_PERIODIC else -1 - k
        else:
            k = k - n if high == SIDE_PERIODIC else 2 * n - 1 - k
    return k


@kernel(inline="always")
def _linear_weights(s, n, low, high):
    """CIC cells and weights ``(k0, k1, w0, w1)`` along one axis (folded)."""
    t = s - 0.5
    k = int(math.floor(t))
    w1 = t - k
    return fold_index(k, n, low, high), fold_index(k + 1, n, low, high), 1.0 - w1, w1


@kernel(inline="always")
def _quadratic_weights(s, n, low, high):
    """TSC cells ``(k-1, k, k+1)`` and weights along one axis (folded): with ``d`` the offset
    from the nearest centre, ``w = ((1/2 - d)^2/2, 3/4 - d^2, (1/2 + d)^2/2)``."""
    k = containing_cell(s, n)
    d = s - (k + 0.5)
    a = 0.5 - d
    b = 0.5 + d
    cells = (fold_index(k - 1, n, low, high), k, fold_index(k + 1, n, low, high))
    return cells, (0.5 * a * a, 0.75 - d * d, 0.5 * b * b)


@kernel(inline="always")
def epanechnikov_cdf(u, h):
    """CDF of the Epanechnikov cloud of half-width ``h``: ``1/2 + 3/4 (z - z^3/3)``,
    ``z = u/h`` clipped to ``[-1, 1]`` (Epanechnikov 1969)."""
    z = u / h
    if z <= -1.0:
        return 0.0
    if z >= 1.0:
        return 1.0
    return 0.5 + 0.25 * z * (3.0 - z * z)


def row_reach(kind: int, h: tuple[float, float]) -> int:
    """How many rows away from the row containing a parcel its deposit can reach, for
    ``DEPOSITION`` code ``kind`` (``h``: the Epanechnikov half-widths in cells): none for
    ``nearest``, 1 for ``linear`` and ``quadratic``, ``ceil(hy) + 1`` for ``epanechnikov``
    (its cells run from ``floor(s - hy)`` to ``floor(s + hy)``, ``s`` within the row or on
    its high edge)."""
    if kind == DEPOSIT_NEAREST:
        return 0
    if kind == DEPOSIT_EPANECHNIKOV:
        return math.ceil(h[1]) + 1
    return 1


@kernel(inline="always")
def _add(A, win, row, col, amount, w):
    """``A[k, r, col] += amount[k] * w`` for every component ``k``, at the window row ``r``
    of interior row ``row`` (module docstring)."""
    r = row - win[0]
    if r < 0:
        r += win[1]
    r += win[2]
    for k in range(len(amount)):
        A[k, r, col] += amount[k] * w


@kernel(inline="always")
def deposit_nearest(A, win, amount, px, py, g, bc):
    """Nearest-node deposition (the kernel of Schmidt & Bedford 2018): ``A[:, cell] += amount``."""
    i = containing_cell(cell_coordinate(px, g.x0, g.inv_dx, g.nx), g.nx)
    j = 0
    if g.inv_dy != 0.0:
        j = containing_cell(cell_coordinate(py, g.y0, g.inv_dy, g.ny), g.ny)
    _add(A, win, j, g.gx + i, amount, 1.0)


@kernel(inline="always")
def deposit_linear(A, win, amount, px, py, g, bc):
    """Cloud-in-cell deposition (Hockney & Eastwood 1988): weights ``1 - t, t`` to the two
    nearest centres, ``t = (x - x_i)/dx``, tensor product in 2D."""
    gx = g.gx
    i0, i1, u0, u1 = _linear_weights(cell_coordinate(px, g.x0, g.inv_dx, g.nx), g.nx, bc[0], bc[1])
    if g.inv_dy == 0.0:
        _add(A, win, 0, gx + i0, amount, u0)
        _add(A, win, 0, gx + i1, amount, u1)
        return
    sy = cell_coordinate(py, g.y0, g.inv_dy, g.ny)
    j0, j1, v0, v1 = _linear_weights(sy, g.ny, bc[2], bc[3])
    _add(A, win, j0, gx + i0, amount, v0 * u0)
    _add(A, win, j0, gx + i1, amount, v0 * u1)
    _add(A, win, j1, gx + i0, amount, v1 * u0)
    _add(A, win, j1, gx + i1, amount, v1 * u1)


@kernel(inline="always")
def deposit_quadratic(A, win, amount, px, py, g, bc):
    """Triangular-shaped-cloud deposition (Hockney & Eastwood 1988): three cells per axis."""
    gx = g.gx
    ci, wi = _quadratic_weights(cell_coordinate(px, g.x0, g.inv_dx, g.nx), g.nx, bc[0], bc[1])
    if g.inv_dy == 0.0:
        for b in range(3):
            _add(A, win, 0, gx + ci[b], amount, wi[b])
        return
    cj, wj = _quadratic_weights(cell_coordinate(py, g.y0, g.inv_dy, g.ny), g.ny, bc[2], bc[3])
    for a in range(3):
        for b in range(3):
            _add(A, win, cj[a], gx + ci[b], amount, wj[a] * wi[b])


@kernel(inline="always")
def _epanechnikov_row(A, win, row, amount, weight, s, h, n, g, low, high):
    """Add ``amount`` times ``weight`` times the Epanechnikov cell weights along x into
    interior row ``row`` of the window ``A``."""
    k = int(math.floor(s - h))
    k_end = int(math.floor(s + h))
    F_low = epanechnikov_cdf(k - s, h)
    while k <= k_end:
        F_high = epanechnikov_cdf(k + 1 - s, h)
        _add(A, win, row, g + fold_index(k, n, low, high), amount, weight * (F_high - F_low))
        F_low = F_high
        k += 1


@kernel(inline="always")
def deposit_epanechnikov(A, win, amount, px, py, g, bc, h):
    """Compact Epanechnikov cloud of half-widths ``h = (hx, hy)`` (cells): cell weights are
    differences of ``epanechnikov_cdf``, tensor product in 2D."""
    hx, hy = h
    gx, nx, ny = g.gx, g.nx, g.ny
    sx = cell_coordinate(px, g.x0, g.inv_dx, nx)
    if g.inv_dy == 0.0:
        _epanechnikov_row(A, win, 0, amount, 1.0, sx, hx, nx, gx, bc[0], bc[1])
        return
    sy = cell_coordinate(py, g.y0, g.inv_dy, ny)
    m = int(math.floor(sy - hy))
    m_end = int(math.floor(sy + hy))
    G_low = epanechnikov_cdf(m - sy, hy)
    while m <= m_end:
        G_high = epanechnikov_cdf(m + 1 - sy, hy)
        row = fold_index(m, ny, bc[2], bc[3])
        _epanechnikov_row(A, win, row, amount, G_high - G_low, sx, hx, nx, gx, bc[0], bc[1])
        G_low = G_high
        m += 1


@kernel(inline="always")
def deposit_parcel(kind, A, win, amount, px, py, g, bc, h):
    """Deposit one parcel's ``amount`` (a tuple, one value per component of ``A``, whose rows
    are the window ``win``, module docstring) by
    ``coupling.models.DEPOSITION`` code ``kind`` (the same for every parcel of a step: a
    predicted branch); ``g`` the grid bundle, ``bc`` the side codes, ``h = (hx, hy)`` read by
    ``epanechnikov`` only. The one dispatch of the family: ``deposit`` and the parcel step
    both come here."""
    if kind == DEPOSIT_NEAREST:
        deposit_nearest(A, win, amount, px, py, g, bc)
    elif kind == DEPOSIT_LINEAR:
        deposit_linear(A, win, amount, px, py, g, bc)
    elif kind == DEPOSIT_QUADRATIC:
        deposit_quadratic(A, win, amount, px, py, g, bc)
    else:
        deposit_epanechnikov(A, win, amount, px, py, g, bc, h)


@kernel
def deposit(
    A: np.ndarray,
    amounts: np.ndarray,
    px: np.ndarray,
    py: np.ndarray,
    g: Geometry,
    bc: np.ndarray,
    kind: int,
    h: tuple[float, float],
) -> None:
    """``A += sum_p amounts[p] w(px[p], py[p])`` by ``DEPOSITION`` code ``kind``.

    ``A`` is a ghosted 2D array ``(rows, cols)`` (only interior cells are written); positions
    in m (``py`` ignored in 1D but of the length of ``px``); ``g`` the grid bundle; ``bc`` the
    four boundary codes ``(x_low, x_high, y_low, y_high)`` (``boundary_codes``); ``h = (hx,
    hy)`` the Epanechnikov half-widths in cells (ignored by the other kernels). Serial over
    parcels, in order, so the result is reproducible bit for bit. Asserts that every parcel is
    inside the domain.
    """
    positive = h[0] > 0.0 and h[1] > 0.0
    assert kind != DEPOSIT_EPANECHNIKOV or positive, "Epanechnikov bandwidth must be positive"
    assert_inside(px, py, g)
    A = A.reshape((1, A.shape[0], A.shape[1]))  # one component: the per-parcel layout
    whole = (-g.gy, g.ny, 0)  # the ghosted array as a window
    for p in range(px.shape[0]):
        deposit_parcel(kind, A, whole, (amounts[p],), px[p], py[p], g, bc, h)
