"""Ideal-gas mixture of a carrier gas and one fuel vapour, each calorically perfect.

Conservative variables (index order used by every kernel)::

    0 rho      kg m-3          1 rho*u    kg m-2 s-1       2 rho*v  kg m-2 s-1
    3 rho*E    J m-3           4 rho*Y    kg m-3   (Y = vapour mass fraction)

Primitive variables: ``rho, u, v, p, Y``. The mixture follows Dalton's law with mass-weighted
properties (e.g. Poinsot & Veynante, *Theoretical and Numerical Combustion*, ch. 1):

    R(Y)  = (1 - Y) R_c  + Y R_v          R_k = R_universal / W_k
    cv(Y) = (1 - Y) cv_c + Y cv_v         cv_k = cp_k - R_k
    e = cv(Y) T,  p = rho R(Y) T,  rho E = p / (gamma(Y) - 1) + rho (u^2 + v^2) / 2,
    gamma(Y) = 1 + R(Y) / cv(Y)

The internal energies of both species are zero at T = 0 K (no formation enthalpies), so
mixing at constant T conserves energy by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spraysolver.jit import kernel
from spraysolver.materials.air import R_UNIVERSAL

RHO, MOM_X, MOM_Y, ENERGY, RHO_Y = 0, 1, 2, 3, 4
NVAR = 5
"""Number of conservative (and primitive) variables."""


@dataclass(frozen=True)
class Mixture:
    """Specific gas constants and heat capacities of carrier (c) and vapour (v), J kg-1 K-1."""

    R_c: float
    cv_c: float
    R_v: float
    cv_v: float

    @classmethod
    def from_species(
        cls, molar_mass_c: float, cp_c: float, molar_mass_v: float, cp_v: float
    ) -> Mixture:
        """Build from molar masses (kg mol-1) and constant-pressure heat capacities (J kg-1 K-1)."""
        R_c = R_UNIVERSAL / molar_mass_c
        R_v = R_UNIVERSAL / molar_mass_v
        return cls(R_c=R_c, cv_c=cp_c - R_c, R_v=R_v, cv_v=cp_v - R_v)

    @property
    def params(self) -> np.ndarray:
        """The four constants as one array, the form numba kernels take."""
        return np.array([self.R_c, self.cv_c, self.R_v, self.cv_v])

    def gamma(self, Y: np.ndarray | float) -> np.ndarray | float:
        """Ratio of heat capacities of the mixture at vapour mass fraction ``Y``."""
        R = (1.0 - Y) * self.R_c + Y * self.R_v
        cv = (1.0 - Y) * self.cv_c + Y * self.cv_v
        return 1.0 + R / cv

    def gas_constant(self, Y: np.ndarray | float) -> np.ndarray | float:
        """Specific gas constant of the mixture (J kg-1 K-1)."""
        return (1.0 - Y) * self.R_c + Y * self.R_v


@kernel
def mixture_gamma(Y: float, thermo: np.ndarray) -> float:
    """gamma(Y) = 1 + R(Y)/cv(Y) for ``thermo = [R_c, cv_c, R_v, cv_v]``."""
    R = (1.0 - Y) * thermo[0] + Y * thermo[2]
    cv = (1.0 - Y) * thermo[1] + Y * thermo[3]
    return 1.0 + R / cv


@kernel
def mixture_gamma_h(Y: float, thermo: np.ndarray) -> tuple[float, float]:
    """``(gamma, h)`` with ``h = 1/(gamma - 1) = cv/R``, from one division by ``cv R``."""
    R = (1.0 - Y) * thermo[0] + Y * thermo[2]
    cv = (1.0 - Y) * thermo[1] + Y * thermo[3]
    inv = 1.0 / (cv * R)
    return 1.0 + R * R * inv, cv * cv * inv


@kernel
def conservative_to_primitive(
    U: np.ndarray, W: np.ndarray, thermo: np.ndarray, gx: int, gy: int, nx: int, first: int,
    end: int,
) -> None:  # fmt: skip
    """Fill ``W = (rho, u, v, p, Y)`` from ``U`` in the interior cells of the interior rows
    ``first:end`` (ghosts untouched; rows are pieces for ``threads.run_pieces``).

    The inner loop runs over unit-stride row views so that it vectorises.
    """
    for j in range(gy + first, gy + end):
        rho_row, mx, my = U[RHO, j, gx : gx + nx], U[MOM_X, j, gx : gx + nx], U[MOM_Y, j, gx:]
        energy, rho_y = U[ENERGY, j, gx : gx + nx], U[RHO_Y, j, gx : gx + nx]
        w_rho, w_u, w_v, w_p, w_y = (
            W[0, j, gx:],
            W[1, j, gx:],
            W[2, j, gx:],
            W[3, j, gx:],
            W[4, j, gx:],
        )
        for i in range(nx):
            rho = rho_row[i]
            inv_rho = 1.0 / rho
            u = mx[i] * inv_rho
            v = my[i] * inv_rho
            Y = rho_y[i] * inv_rho
            w_rho[i] = rho
            w_u[i] = u
            w_v[i] = v
            w_p[i] = (mixture_gamma(Y, thermo) - 1.0) * (energy[i] - 0.5 * rho * (u * u + v * v))
            w_y[i] = Y


@kernel
def primitive_to_conservative(W: np.ndarray, U: np.ndarray, thermo: np.ndarray) -> None:
    """Fill ``U`` from ``W = (rho, u, v, p, Y)`` cell by cell."""
    _, rows, cols = W.shape
    for j in range(rows):
        for i in range(cols):
            rho = W[0, j, i]
            u = W[1, j, i]
            v = W[2, j, i]
            Y = W[4, j, i]
            gamma = mixture_gamma(Y, thermo)
            U[RHO, j, i] = rho
            U[MOM_X, j, i] = rho * u
            U[MOM_Y, j, i] = rho * v
            U[ENERGY, j, i] = W[3, j, i] / (gamma - 1.0) + 0.5 * rho * (u * u + v * v)
            U[RHO_Y, j, i] = rho * Y
