"""Initial gas states as exact cell averages of the conservative variables.

Each builder fills the interior of ``U`` (shape ``(5, rows, cols)``) from primitive states
``(rho, u, v, p, Y)``. Averaging the conservative variables exactly (rather than sampling
at cell centres) means the discrete initial totals equal the continuous ones, and a
smooth solution carries no O(dx^2) initialisation error into convergence studies.
"""

from __future__ import annotations

import numpy as np

from spraysolver.gas.thermo import Mixture
from spraysolver.grid import Grid

PrimitiveState = tuple[float, float, float, float, float]


def conservative(state: PrimitiveState, mixture: Mixture) -> np.ndarray:
    """Conservative vector ``(rho, rho u, rho v, rho E, rho Y)`` of a primitive state."""
    rho, u, v, p, Y = state
    energy = p / (mixture.gamma(Y) - 1.0) + 0.5 * rho * (u * u + v * v)
    return np.array([rho, rho * u, rho * v, energy, rho * Y])


def uniform(U: np.ndarray, grid: Grid, mixture: Mixture, state: PrimitiveState) -> None:
    """The same state in every cell."""
    U[(slice(None), *grid.interior)] = conservative(state, mixture)[:, None, None]


def riemann(
    U: np.ndarray,
    grid: Grid,
    mixture: Mixture,
    left: PrimitiveState,
    right: PrimitiveState,
    axis: str,
    position: float,
) -> None:
    """``left`` below ``position`` (m) along ``axis``, ``right`` above; the cut cell is the
    volume-weighted average of the two conservative states."""
    edges, h = (grid.x_edges, grid.dx) if axis == "x" else (grid.y_edges, grid.dy)
    fraction_left = np.clip((position - edges[:-1]) / h, 0.0, 1.0)
    UL, UR = conservative(left, mixture), conservative(right, mixture)
    profile = fraction_left[None, :] * UL[:, None] + (1.0 - fraction_left[None, :]) * UR[:, None]
    inner = U[(slice(None), *grid.interior)]
    if axis == "x":
        inner[...] = profile[:, None, :]
    else:
        inner[...] = profile[:, :, None]


def _sine(grid: Grid, wavenumber: tuple[int, ...]) -> tuple[float, np.ndarray]:
    """``(damping, phase)`` of ``sin(kx' (x - x0) + ky' (y - y0))``, ``k' = 2 pi k / L``:
    its cell averages are ``damping * sin(phase)`` at the cell centres, with
    ``damping = sinc(kx' dx / 2) * sinc(ky' dy / 2)`` (``sinc(z) = sin(z)/z``)."""
    kx = 2.0 * np.pi * wavenumber[0] / (grid.x1 - grid.x0)
    ky = 2.0 * np.pi * wavenumber[1] / (grid.y1 - grid.y0) if grid.dim == 2 else 0.0
    X = grid.x_centres[None, :] - grid.x0
    Yc = grid.y_centres[:, None] - grid.y0 if grid.dim == 2 else np.zeros((1, 1))
    damping = np.sinc(kx * grid.dx / (2 * np.pi)) * (
        np.sinc(ky * grid.dy / (2 * np.pi)) if grid.dim == 2 else 1.0
    )  # numpy's sinc is sin(pi z)/(pi z)
    return damping, kx * X + ky * Yc


def density_wave(
    U: np.ndarray,
    grid: Grid,
    mixture: Mixture,
    state: PrimitiveState,
    amplitude: float,
    wavenumber: tuple[int, ...],
) -> None:
    """``rho = rho0 (1 + A sin(kx' (x - x0) + ky' (y - y0)))`` with ``k' = 2 pi k / L``; velocity,
    pressure and composition uniform.

    Cell average of the sine over a ``dx * dy`` cell centred at ``(xc, yc)``:
    ``sin(kx' (xc - x0) + ky' (yc - y0)) * sinc(kx' dx / 2) * sinc(ky' dy / 2)``, with
    ``sinc(z) = sin(z)/z``.
    """
    rho0, u, v, p, Y = state
    damping, phase = _sine(grid, wavenumber)
    rho = rho0 * (1.0 + amplitude * damping * np.sin(phase))
    inner = U[(slice(None), *grid.interior)]
    inner[0] = rho
    inner[1] = rho * u
    inner[2] = rho * v
    inner[3] = p / (mixture.gamma(Y) - 1.0) + 0.5 * rho * (u * u + v * v)
    inner[4] = rho * Y


def sinusoid(
    U: np.ndarray,
    grid: Grid,
    mixture: Mixture,
    state: PrimitiveState,
    variable: str,
    amplitude: float,
    wavenumber: tuple[int, ...],
) -> None:
    """The base ``state`` with ``variable`` (``u``, ``v``, ``T`` or ``Y_vapor``) plus
    ``amplitude sin(kx' (x - x0) + ky' (y - y0))`` (``k' = 2 pi k / L``), at the base
    pressure: a perturbed ``T`` or ``Y_vapor`` sets the density by ``p = rho R(Y) T``, at
    the base temperature for ``Y_vapor``.

    The perturbed variable takes its exact cell averages (the sine times
    ``sinc(kx' dx / 2) sinc(ky' dy / 2)``, as in ``density_wave``), and the conservative
    variables follow from it cell by cell: exact for a velocity (uniform density), and
    within O(amplitude^2 dx^2) of the cell averages for ``T`` and ``Y_vapor``."""
    rho0, u0, v0, p, Y0 = state
    T0 = p / (rho0 * mixture.gas_constant(Y0))
    damping, phase = _sine(grid, wavenumber)
    wave = amplitude * damping * np.sin(phase)
    shape = (grid.ny, grid.nx)
    q = {
        name: np.full(shape, value)
        for name, value in (("u", u0), ("v", v0), ("T", T0), ("Y_vapor", Y0))
    }
    q[variable] = q[variable] + wave
    rho = p / (mixture.gas_constant(q["Y_vapor"]) * q["T"])
    if variable in ("u", "v"):
        rho = np.full(shape, rho0)  # exactly the base density
    inner = U[(slice(None), *grid.interior)]
    inner[0] = rho
    inner[1] = rho * q["u"]
    inner[2] = rho * q["v"]
    energy = p / (mixture.gamma(q["Y_vapor"]) - 1.0)
    inner[3] = energy + 0.5 * rho * (q["u"] ** 2 + q["v"] ** 2)
    inner[4] = rho * q["Y_vapor"]
