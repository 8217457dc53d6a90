"""Laminar transport of the gas: viscous stresses, Fourier conduction, Fick vapour diffusion.

``gas.transport = "laminar"`` adds to the Euler fluxes of ``finite_volume`` the diffusive
face flux of the compressible Navier-Stokes equations for the two-species mixture
(e.g. Poinsot & Veynante, *Theoretical and Numerical Combustion*, ch. 1), written for a face
with unit normal ``n`` and tangent ``t``:

    F = F_Euler + F_diff,   F_diff = -(0, tau_nn, tau_nt, u_n tau_nn + u_t tau_nt + q_n, -j_n)

    tau_nn = mu (4/3 du_n/dn - 2/3 du_t/dt),   tau_nt = mu (du_t/dn + du_n/dt)   (Stokes)
    q_n    = k dT/dn + (h_v - h_c) rho D dY/dn              (Fourier + enthalpy of diffusion)
    j_n    = -rho D dY/dn                                   (Fick, binary mixture)

in the flux differences ``dU/dt = S - (F_{i+1/2} - F_{i-1/2})/dx - ...``. With two
species and Fick's law for the vapour the carrier's flux is ``-j_n``: the diffusive mass
fluxes sum to zero and the mass flux stays ``rho u``. ``h_k = cp_k T`` are the gas model's
enthalpies (``gas.thermo``), so the enthalpy carried by diffusion is exactly what the
energy equation of the mixture needs.

Properties at the face: ``T`` and ``Y`` the means of the two cells, ``mu`` (Wilke mixture of
the carrier's Sutherland viscosity and the vapour's), ``k`` (Wassiljewa/Mason-Saxena) and
``rho D`` (ideal-gas density times the Fuller diffusivity, the binary and so the
mixture-averaged diffusivity) from ``materials.film.film_properties``: the same mixture rules
as the droplet film. Gradients normal to the face are the two-point differences of the
cell values; tangential ones (2D) the mean of the central differences of the two cells.
Both are second order on a uniform grid, and each face flux is shared by its two cells,
so the scheme stays conservative (the sum over a periodic domain telescopes).

Time-step limit (explicit SSP-RK): the diffusive rate ``2 nu_max (1/dx^2 + 1/dy^2)`` with
``nu_max = max(4/3 mu, k/cv, rho D)/rho`` (the momentum, energy and vapour diffusivities)
adds to the acoustic signal rate: ``dt = cfl / (acoustic + diffusive)``
(``max_diffusive_rate``).
"""

from __future__ import annotations

import numpy as np

from spraysolver.grid import Geometry
from spraysolver.jit import kernel
from spraysolver.materials.film import as_tuples, film_properties


@kernel(inline="always")
def diffusive_flux(L, R, dun_dt, dut_dt, inv_dn, thermo, fuel, carrier):
    """``(f_un, f_ut, f_energy, f_vapour)``: the diffusive flux through a face between cells
    L and R (primitive tuples ``(rho, u_n, u_t, p, Y)``) at distance ``1/inv_dn`` (m), with the
    tangential derivatives ``dun_dt``, ``dut_dt`` (s-1) of the normal and tangential
    velocity at the face (0 in 1D); ``fuel``, ``carrier`` the params tuples
    (``materials.film.as_tuples``: arrays would keep the face loop scalar); sign: to be added
    to the Euler flux."""
    rL, unL, utL, pL, YL = L
    rR, unR, utR, pR, YR = R
    R_c, cv_c, R_v, cv_v = thermo[0], thermo[1], thermo[2], thermo[3]
    T_L = pL / (rL * ((1.0 - YL) * R_c + YL * R_v))
    T_R = pR / (rR * ((1.0 - YR) * R_c + YR * R_v))
    T = 0.5 * (T_L + T_R)
    Y = 0.5 * (YL + YR)
    mu, k, _, _, rho_D = film_properties(T, Y, fuel, carrier)
    dun = (unR - unL) * inv_dn
    dut = (utR - utL) * inv_dn
    tau_nn = mu * ((4.0 / 3.0) * dun - (2.0 / 3.0) * dut_dt)
    tau_nt = mu * (dut + dun_dt)
    diffusion = rho_D * (YR - YL) * inv_dn  # rho D dY/dn = -j_n
    dh = (cv_v + R_v - cv_c - R_c) * T  # h_v - h_c
    q = k * (T_R - T_L) * inv_dn + dh * diffusion
    u_n = 0.5 * (unL + unR)
    u_t = 0.5 * (utL + utR)
    return -tau_nn, -tau_nt, -(u_n * tau_nn + u_t * tau_nt + q), -diffusion


@kernel
def max_diffusive_rate(
    W: np.ndarray,
    thermo: np.ndarray,
    fuel: np.ndarray,
    carrier: np.ndarray,
    g: Geometry,
) -> float:
    """max over cells of ``2 nu_max (1/dx^2 + 1/dy^2)`` (s-1), ``nu_max = max(4/3 mu, k/cv,
    rho D) / rho`` at the cell's ``T``, ``Y`` (primitives ``W``) on the grid ``g``
    (``inv_dy = 0`` in 1D); ``fuel``, ``carrier`` the params arrays, read into tuples
    (``materials.film.as_tuples``) so that the cell loop updates no reference count.

    Row by row, the cells' rates go into a buffer in one loop (no reduction in it, so it
    vectorises: the film properties are most of the cost) and their max is taken in a
    second loop, in the same cell order as a single loop would take it (the same result,
    NaN included, bit for bit)."""
    fuel, carrier = as_tuples(fuel, carrier)
    inv_dx, inv_dy, gx, gy, nx, ny = g.inv_dx, g.inv_dy, g.gx, g.gy, g.nx, g.ny
    R_c, cv_c, R_v, cv_v = thermo[0], thermo[1], thermo[2], thermo[3]
    geometry = 2.0 * (inv_dx * inv_dx + inv_dy * inv_dy)
    cell_rate = np.empty(nx)
    rate = 0.0
    for j in range(gy, gy + ny):
        rho_row, p_row, Y_row = W[0, j, gx:], W[3, j, gx:], W[4, j, gx:]
        for c in range(nx):
            rho = rho_row[c]
            Y = Y_row[c]
            T = p_row[c] / (rho * ((1.0 - Y) * R_c + Y * R_v))
            mu, k, _, _, rho_D = film_properties(T, Y, fuel, carrier)
            cv = (1.0 - Y) * cv_c + Y * cv_v
            nu = max((4.0 / 3.0) * mu, k / cv, rho_D) / rho
            cell_rate[c] = nu * geometry
        for c in range(nx):
            rate = max(rate, cell_rate[c])
    return rate
