"""Gas -> parcel interpolation: the gas value a parcel sees at its position.

Two methods (registry ``coupling.models.INTERPOLATION``):

- ``cell`` (nearest): the value of the cell that contains the parcel (first order).
- ``linear``: bilinear interpolation between the four cell centres around the parcel (linear
  between the two nearest centres in 1D), exact for fields linear in x and y, second order for
  smooth fields (error ``u''/2 (x - x_i)(x_{i+1} - x) = O(dx^2)``; Hockney & Eastwood 1988,
  section 5-3, where it is the CIC force interpolation). Within half a cell of a boundary the
  stencil reads the ghost cells, so the boundary conditions decide the value there: a wall's
  mirrored ghosts make a tangential field flat and the normal velocity fall linearly to zero
  at the wall, an outflow's copies make the field flat, periodic ghosts continue the field.

Both methods are one per-parcel *stencil* (two rows, two columns and the weights
``(wy, wx)``) and one ``gather`` of a field on it, so the parcel step computes the
stencil once and gathers several fields with it. A ``cell`` stencil is the degenerate one
(equal rows, equal columns, zero weights): ``gather`` then returns the cell value exactly.

Position rule (shared with ``spraysolver.coupling.deposition``): with ``s = (x - x0)/dx`` the
parcel lies in cell ``floor(s)``, i.e. cells are half-open ``[x_{i-1/2}, x_{i+1/2})`` and a
parcel exactly on an interior face belongs to the cell on its high side; a parcel exactly on
the domain's high edge belongs to the last cell. ``s`` is clamped to ``[0, n]`` so that a
round-off excursion stays memory-safe; a parcel further outside the domain is a caller error
(``interpolate`` asserts it, the per-parcel functions assume it).

The grid is one argument ``g``, the ``Geometry`` bundle of ``spraysolver.grid`` (``Grid.geometry``):
``x0, y0`` (m, domain origin), ``inv_dx, inv_dy`` (m-1, with ``inv_dy = 0`` meaning 1D: ``y``
is ignored and the single row ``gy = 0`` is read), ``gx, gy`` (ghost layers) and ``nx, ny``
(interior cells).
"""

from __future__ import annotations

import math

import numpy as np

from spraysolver.coupling.models import INTERP_LINEAR
from spraysolver.grid import Geometry
from spraysolver.jit import kernel

OUTSIDE_TOLERANCE = 1e-9
"""How far (in cells) outside the domain a position may be before the array kernels refuse it:
round-off of ``(x - x0) * inv_dx`` at the domain edge is accepted and clamped."""


@kernel(inline="always")
def cell_coordinate(p, origin, inv_d, n):
    """``s = (p - origin) * inv_d`` in cell units, clamped to ``[0, n]``."""
    s = (p - origin) * inv_d
    return min(max(s, 0.0), float(n))


@kernel(inline="always")
def containing_cell(s, n):
    """Interior index ``0..n-1`` of the cell containing cell coordinate ``s`` (rule above)."""
    return min(int(math.floor(s)), n - 1)


@kernel(inline="always")
def cell_stencil(px, py, g):
    """``cell`` stencil ``(j0, j1, i0, i1, wy, wx)``: the containing cell, zero weights."""
    i = g.gx + containing_cell(cell_coordinate(px, g.x0, g.inv_dx, g.nx), g.nx)
    j = g.gy
    if g.inv_dy != 0.0:
        j = g.gy + containing_cell(cell_coordinate(py, g.y0, g.inv_dy, g.ny), g.ny)
    return j, j, i, i, 0.0, 0.0


@kernel(inline="always")
def _linear_axis(s):
    """Lower centre index (interior numbering, ``-1..n-1``) and weight of the upper one."""
    t = s - 0.5  # coordinate measured from the first centre
    k = int(math.floor(t))
    return k, t - k


@kernel(inline="always")
def linear_stencil(px, py, g):
    """``linear`` stencil ``(j0, j1, i0, i1, wy, wx)``: the centres ``x_{i0} <= x < x_{i1}``
    with ``wx = (x - x_{i0})/dx`` (likewise in y; in 1D ``j0 = j1 = gy``, ``wy = 0``).

    Indices are array indices (ghosts included); near a boundary one of them is a ghost."""
    k, wx = _linear_axis(cell_coordinate(px, g.x0, g.inv_dx, g.nx))
    i0 = g.gx + k
    if g.inv_dy == 0.0:
        return g.gy, g.gy, i0, i0 + 1, 0.0, wx
    m, wy = _linear_axis(cell_coordinate(py, g.y0, g.inv_dy, g.ny))
    j0 = g.gy + m
    return j0, j0 + 1, i0, i0 + 1, wy, wx


@kernel(inline="always")
def stencil(method, px, py, g):
    """The stencil of ``INTERPOLATION`` code ``method`` (the same for every parcel)."""
    if method == INTERP_LINEAR:
        return linear_stencil(px, py, g)
    return cell_stencil(px, py, g)


@kernel(inline="always")
def assert_inside(px, py, g):
    """Assert that every position is inside the domain (to ``OUTSIDE_TOLERANCE`` cells)."""
    tol = OUTSIDE_TOLERANCE
    for p in range(px.shape[0]):
        sx = (px[p] - g.x0) * g.inv_dx
        assert -tol <= sx <= g.nx + tol, "parcel outside the domain in x"
        if g.inv_dy != 0.0:
            sy = (py[p] - g.y0) * g.inv_dy
            assert -tol <= sy <= g.ny + tol, "parcel outside the domain in y"


@kernel(inline="always")
def gather(A, j0, j1, i0, i1, wy, wx):
    """Value of the 2D ghosted field ``A`` on a stencil:
    ``(1-wy)((1-wx) A[j0,i0] + wx A[j0,i1]) + wy((1-wx) A[j1,i0] + wx A[j1,i1])``,
    evaluated as ``a + w (b - a)`` so that a uniform field is returned exactly."""
    a = A[j0, i0]
    low = a + wx * (A[j0, i1] - a)
    b = A[j1, i0]
    high = b + wx * (A[j1, i1] - b)
    return low + wy * (high - low)


@kernel
def interpolate(
    field: np.ndarray, px: np.ndarray, py: np.ndarray, out: np.ndarray, g: Geometry, method: int
) -> None:
    """``out[p] = field(px[p], py[p])`` by ``INTERPOLATION`` code ``method``.

    ``field`` is one ghosted 2D field ``(rows, cols)`` with filled ghosts; positions in m
    (``py`` is ignored in 1D but must have the length of ``px``); ``g`` the grid bundle.
    Asserts that every parcel is inside the domain (to ``OUTSIDE_TOLERANCE`` cells).
    """
    assert_inside(px, py, g)
    for p in range(px.shape[0]):
        j0, j1, i0, i1, wy, wx = stencil(method, px[p], py[p], g)
        out[p] = gather(field, j0, j1, i0, i1, wy, wx)
