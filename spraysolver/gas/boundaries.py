"""Ghost-cell boundary conditions, applied to primitive variables ``(rho, u, v, p, Y)``.

- ``periodic``: ghosts copy the cells at the opposite end.
- ``wall``: slip (reflecting) wall; ghosts mirror the interior with the normal velocity
  negated, so the face flux carries no mass, vapour or energy (Toro 2009, section 14.2).
- ``outflow``: zero-gradient extrapolation of the last interior cell (transmissive).
- ``inflow``: ghosts hold a fixed state ``(rho, u, v, p, Y)``.

The x sides are filled first over the interior rows, then the y sides over every column,
so corner ghosts hold consistent values too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spraysolver.gas.models import BOUNDARY, SIDE_OUTFLOW, SIDE_PERIODIC, SIDE_WALL
from spraysolver.grid import Grid


@dataclass(frozen=True)
class BoundaryCondition:
    """One side's condition; ``state`` is the fixed primitive state of an inflow."""

    kind: str
    state: tuple[float, float, float, float, float] | None = None

    @property
    def code(self) -> int:
        """The side code of ``kind`` (``gas.models.BOUNDARY``)."""
        return BOUNDARY.code(self.kind)


def _fill_low(A: np.ndarray, rows: slice, g: int, n: int, bc: BoundaryCondition, normal: int):
    """Fill ghost columns ``0..g-1`` of ``A[:, rows, :]``; ``A`` is x-major (a view)."""
    code = bc.code
    if code == SIDE_PERIODIC:
        A[:, rows, :g] = A[:, rows, n : n + g]
    elif code == SIDE_WALL:
        A[:, rows, :g] = A[:, rows, 2 * g - 1 : g - 1 : -1]
        A[normal, rows, :g] *= -1.0
    elif code == SIDE_OUTFLOW:
        A[:, rows, :g] = A[:, rows, g : g + 1]
    else:
        A[:, rows, :g] = np.asarray(bc.state)[:, None, None]


def _fill_high(A: np.ndarray, rows: slice, g: int, n: int, bc: BoundaryCondition, normal: int):
    """Fill ghost columns ``g+n..`` of ``A[:, rows, :]``."""
    hi = g + n
    code = bc.code
    if code == SIDE_PERIODIC:
        A[:, rows, hi:] = A[:, rows, g : 2 * g]
    elif code == SIDE_WALL:
        A[:, rows, hi:] = A[:, rows, hi - 1 : hi - g - 1 : -1]
        A[normal, rows, hi:] *= -1.0
    elif code == SIDE_OUTFLOW:
        A[:, rows, hi:] = A[:, rows, hi - 1 : hi]
    else:
        A[:, rows, hi:] = np.asarray(bc.state)[:, None, None]


def fill_ghosts(W: np.ndarray, grid: Grid, bcs: dict[str, BoundaryCondition]) -> None:
    """Fill every ghost cell of the primitive array ``W`` (shape ``(5, rows, cols)``)."""
    rows = slice(grid.gy, grid.gy + grid.ny)
    _fill_low(W, rows, grid.gx, grid.nx, bcs["x_low"], normal=1)
    _fill_high(W, rows, grid.gx, grid.nx, bcs["x_high"], normal=1)
    if grid.dim == 2:
        Wy = W.swapaxes(1, 2)  # a view: y becomes the last axis
        every = slice(None)
        _fill_low(Wy, every, grid.gy, grid.ny, bcs["y_low"], normal=2)
        _fill_high(Wy, every, grid.gy, grid.ny, bcs["y_high"], normal=2)
