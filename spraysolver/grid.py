"""Uniform Cartesian grid in one or two dimensions, with ghost cells.

Every field lives in an array of shape ``(nvar, ny + 2*gy, nx + 2*gx)``: the last axis is x,
the one before is y. A 1D grid is the 2D layout with a single row and no ghost rows
(``ny = 1``, ``gy = 0``), so every kernel serves both dimensions with one code path.
In 1D the cell volume is ``dx * 1 m * 1 m`` (totals are per square metre of cross-section).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

GHOST_CELLS = 2
"""Ghost layers per side: MUSCL reconstruction at a face reads two cells on each side."""


class Geometry(NamedTuple):
    """What the kernels need of a grid, one argument instead of eight (numba takes a named
    tuple of numbers as plain values): origin ``x0, y0`` (m), inverse cell widths
    ``inv_dx, inv_dy`` (m-1; ``inv_dy = 0`` means 1D: ``y`` ignored, the single row ``gy =
    0``), ghost layers ``gx, gy`` and interior cells ``nx, ny``."""

    x0: float
    y0: float
    inv_dx: float
    inv_dy: float
    gx: int
    gy: int
    nx: int
    ny: int


@dataclass(frozen=True)
class Grid:
    """A uniform Cartesian mesh of ``nx`` by ``ny`` cells on ``[x0, x1] x [y0, y1]`` (m)."""

    dim: int
    nx: int
    ny: int
    x0: float
    x1: float
    y0: float = 0.0
    y1: float = 1.0

    @property
    def gx(self) -> int:
        """Ghost layers in x."""
        return GHOST_CELLS

    @property
    def gy(self) -> int:
        """Ghost layers in y (none in 1D)."""
        return GHOST_CELLS if self.dim == 2 else 0

    @property
    def dx(self) -> float:
        """Cell width in x (m)."""
        return (self.x1 - self.x0) / self.nx

    @property
    def dy(self) -> float:
        """Cell width in y (m); the unit depth 1 m in 1D."""
        return (self.y1 - self.y0) / self.ny if self.dim == 2 else 1.0

    @property
    def cell_volume(self) -> float:
        """Volume of one cell (m3); in 1D per m2 of cross-section."""
        return self.dx * self.dy

    @property
    def shape(self) -> tuple[int, int]:
        """Shape ``(rows, columns)`` of a field including ghost cells."""
        return (self.ny + 2 * self.gy, self.nx + 2 * self.gx)

    @property
    def interior(self) -> tuple[slice, slice]:
        """Index of the interior cells in a ghosted ``(rows, columns)`` field."""
        return (slice(self.gy, self.gy + self.ny), slice(self.gx, self.gx + self.nx))

    @property
    def x_centres(self) -> np.ndarray:
        """Cell-centre x coordinates of the interior cells (m)."""
        return self.x0 + (np.arange(self.nx) + 0.5) * self.dx

    @property
    def y_centres(self) -> np.ndarray:
        """Cell-centre y coordinates of the interior cells (m); one row at the mid-plane in 1D."""
        return self.y0 + (np.arange(self.ny) + 0.5) * self.dy

    @property
    def x_edges(self) -> np.ndarray:
        """Cell-face x coordinates (m), ``nx + 1`` values."""
        return self.x0 + np.arange(self.nx + 1) * self.dx

    @property
    def y_edges(self) -> np.ndarray:
        """Cell-face y coordinates (m), ``ny + 1`` values."""
        return self.y0 + np.arange(self.ny + 1) * self.dy

    @property
    def geometry(self) -> Geometry:
        """The kernels' grid bundle (``inv_dy = 0`` in 1D)."""
        inv_dy = 1.0 / self.dy if self.dim == 2 else 0.0
        origin = (float(self.x0), float(self.y0))
        return Geometry(*origin, 1.0 / self.dx, inv_dy, self.gx, self.gy, self.nx, self.ny)

    def field(self, nvar: int | None = None) -> np.ndarray:
        """A zeroed ghosted array: ``(rows, columns)`` or ``(nvar, rows, columns)``."""
        shape = self.shape if nvar is None else (nvar, *self.shape)
        return np.zeros(shape)
