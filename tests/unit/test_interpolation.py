"""Gas -> parcel interpolation: ``cell`` picks the containing cell, ``linear`` is exact for linear
fields (ghosts included) and second order for smooth ones."""

from __future__ import annotations

import numpy as np
import pytest

from spraysolver.coupling.interpolation import interpolate
from spraysolver.coupling.models import INTERP_CELL, INTERP_LINEAR
from spraysolver.gas.boundaries import BoundaryCondition, fill_ghosts
from spraysolver.grid import Grid

CELL, LINEAR = INTERP_CELL, INTERP_LINEAR


def grid_of(dim: int, nx: int, ny: int = 1) -> Grid:
    if dim == 1:
        return Grid(1, nx, 1, -0.3, 0.9)
    return Grid(2, nx, ny, -0.3, 0.9, 0.1, 0.6)


def centres_with_ghosts(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre coordinates ``(X, Y)`` of every cell of a ghosted field, ghosts included."""
    rows, cols = grid.shape
    x = grid.x0 + (np.arange(cols) - grid.gx + 0.5) * grid.dx
    y = grid.y0 + (np.arange(rows) - grid.gy + 0.5) * grid.dy
    return np.meshgrid(x, y)


def positions(grid: Grid, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random positions plus every face, both domain edges and the corners."""
    px = rng.uniform(grid.x0, grid.x1, n)
    py = rng.uniform(grid.y0, grid.y1, n)
    faces_x = grid.x_edges
    faces_y = grid.y_edges if grid.dim == 2 else np.full(2, 0.5 * (grid.y0 + grid.y1))
    FX, FY = np.meshgrid(faces_x, faces_y)
    return np.concatenate([px, FX.ravel()]), np.concatenate([py, FY.ravel()])


def run(field: np.ndarray, grid: Grid, px, py, method: int) -> np.ndarray:
    out = np.empty_like(px)
    interpolate(field, px, py, out, grid.geometry, method)
    return out


@pytest.mark.parametrize("dim", [1, 2])
def test_cell_returns_the_containing_cell(dim):
    # dx, dy powers of two: every face x0 + k dx is a float, and so is s = (x - x0)/dx
    grid = Grid(dim, 8, 4 if dim == 2 else 1, -0.5, 0.5, 0.25, 0.75)
    field = np.arange(np.prod(grid.shape), dtype=float).reshape(grid.shape)
    px, py = positions(grid, 500, np.random.default_rng(3))
    got = run(field, grid, px, py, CELL)
    # independent rule: half-open cells [x_{i-1/2}, x_{i+1/2}), the high edge to the last cell
    i = np.minimum(np.searchsorted(grid.x_edges, px, side="right") - 1, grid.nx - 1)
    j = np.zeros_like(i)
    if dim == 2:
        j = np.minimum(np.searchsorted(grid.y_edges, py, side="right") - 1, grid.ny - 1)
    np.testing.assert_array_equal(got, field[grid.gy + j, grid.gx + i])


@pytest.mark.parametrize("dim", [1, 2])
def test_linear_is_exact_for_bilinear_fields_ghosts_included(dim):
    grid = grid_of(dim, 9, 6)
    X, Y = centres_with_ghosts(grid)
    field = 2.0 - 3.0 * X + (1.5 * Y + 0.7 * X * Y if dim == 2 else 0.0)
    px, py = positions(grid, 2000, np.random.default_rng(4))
    exact = 2.0 - 3.0 * px + (1.5 * py + 0.7 * px * py if dim == 2 else 0.0)
    np.testing.assert_allclose(run(field, grid, px, py, LINEAR), exact, rtol=0, atol=1e-14)


def boundary_conditions(kinds: dict[str, str]) -> dict[str, BoundaryCondition]:
    inflow = (1.0, 0.0, 0.0, 1.0, 0.0)
    return {s: BoundaryCondition(k, inflow if k == "inflow" else None) for s, k in kinds.items()}


@pytest.mark.parametrize("dim", [1, 2])
def test_linear_near_a_wall_uses_the_mirrored_normal_velocity(dim):
    """The wall ghosts of the normal velocity continue ``u = c (x - x_wall)`` exactly, so the
    interpolated velocity is exact up to the wall; an outflow side keeps a flat field flat."""
    grid = grid_of(dim, 8, 4)
    kinds = {"x_low": "wall", "x_high": "outflow", "y_low": "outflow", "y_high": "wall"}
    W = grid.field(5)
    X, Y = centres_with_ghosts(grid)
    W[0] = 1.3
    W[1] = 4.0 * (X - grid.x0)
    W[2] = -2.0 * (Y - grid.y1)
    fill_ghosts(W, grid, boundary_conditions(kinds))
    rng = np.random.default_rng(5)
    px = grid.x0 + rng.uniform(0.0, 1.0, 300) * grid.dx  # within a cell of the x_low wall
    py = grid.y1 - rng.uniform(0.0, 1.0, 300) * grid.dy  # and of the y_high wall in 2D
    px[:2] = grid.x0
    py[:2] = grid.y1
    np.testing.assert_allclose(run(W[1], grid, px, py, LINEAR), 4.0 * (px - grid.x0), atol=1e-14)
    if dim == 2:
        np.testing.assert_allclose(
            run(W[2], grid, px, py, LINEAR), -2.0 * (py - grid.y1), atol=1e-14
        )
    # a flat field stays exactly flat through outflow copies and wall mirrors
    px, py = positions(grid, 300, rng)
    np.testing.assert_array_equal(run(W[0], grid, px, py, LINEAR), 1.3)


def test_linear_is_exact_across_a_periodic_boundary_for_a_piecewise_linear_field():
    """A triangle wave with its kinks at two cell centres is linear between any two neighbouring
    centres, and its periodic ghosts continue it, so ``linear`` is exact right across the
    periodic sides (an actually linear field cannot be periodic)."""
    nx = 10
    grid = Grid(2, nx, nx, 0.0, 1.0, 0.0, 2.0)
    X, Y = centres_with_ghosts(grid)
    kx, ky = grid.x_centres[3], grid.y_centres[1]  # kinks at x = kx, kx + 1/2 (and in y)

    def triangle(x, y):
        dx_ = np.abs((x - kx + 0.5) % 1.0 - 0.5)  # periodic distance, period 1
        dy_ = np.abs((y - ky + 1.0) % 2.0 - 1.0)  # period 2
        return 1.0 + 2.0 * dx_ - 0.5 * dy_

    W = grid.field(5)
    W[0] = triangle(X, Y)
    fill_ghosts(
        W,
        grid,
        boundary_conditions(dict.fromkeys(("x_low", "x_high", "y_low", "y_high"), "periodic")),
    )
    np.testing.assert_allclose(W[0], triangle(X, Y), atol=1e-14)  # ghosts continue it
    px, py = positions(grid, 3000, np.random.default_rng(6))
    np.testing.assert_allclose(run(W[0], grid, px, py, LINEAR), triangle(px, py), atol=1e-13)


def smooth(x, y, dim):
    return np.sin(2.0 * np.pi * x) * (np.cos(2.0 * np.pi * y) if dim == 2 else 1.0) + 0.3 * x


@pytest.mark.parametrize("dim", [1, 2])
def test_linear_converges_at_second_order_and_cell_at_first(dim):
    rng = np.random.default_rng(7)
    errors = {CELL: [], LINEAR: []}
    levels = (16, 32, 64, 128)
    for nx in levels:
        grid = Grid(dim, nx, nx if dim == 2 else 1, 0.0, 1.0, 0.0, 1.0)
        X, Y = centres_with_ghosts(grid)
        field = smooth(X, Y, dim)  # ghosts hold the smooth field itself
        px, py = positions(grid, 4000, rng)
        exact = smooth(px, py, dim)
        for method in errors:
            errors[method].append(np.abs(run(field, grid, px, py, method) - exact).max())
    order = {m: np.log2(np.asarray(e[:-1]) / np.asarray(e[1:])) for m, e in errors.items()}
    assert np.all(np.abs(order[LINEAR] - 2.0) < 0.15), (errors, order)
    assert np.all(np.abs(order[CELL] - 1.0) < 0.15), (errors, order)


def test_a_parcel_outside_the_domain_is_refused():
    grid = grid_of(1, 4)
    field = grid.field()
    with pytest.raises(AssertionError):
        run(field, grid, np.array([grid.x1 + 0.1 * grid.dx]), np.zeros(1), LINEAR)
    # round-off at the edge is accepted and clamped
    got = run(field + 1.0, grid, np.array([grid.x1 * (1 + 1e-15)]), np.zeros(1), CELL)
    assert got[0] == 1.0
