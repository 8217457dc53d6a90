"""Approximate Riemann solvers: numerical flux normal to a cell face.

Each flux function takes the reconstructed left and right primitive states at the face in
face-normal coordinates, each a tuple ``(rho, un, ut, p, Y, g, h)`` (``un`` normal, ``ut``
tangential velocity, m s-1) with its mixture ``g = gamma`` and ``h = 1/(gamma - 1)`` (so that
``rho e = h p``), and returns
the five fluxes ``(mass, normal momentum, tangential momentum, energy, vapour mass)`` per
unit face area. Tangential velocity and vapour mass fraction are carried by the contact.

The functions are written without data-dependent branches (each ``a if c else b`` is a
select), so the face loop that calls them vectorises.

Registry: a new solver is one function here, one entry in ``gas.models.FLUX`` and one
branch in ``numerical_flux``.
"""

from __future__ import annotations

import math

from spraysolver.gas.models import FLUX_HLLC
from spraysolver.jit import kernel


@kernel
def _physical_flux(r, un, ut, p, Y, h):
    """Exact Euler flux normal to the face, and the total energy per volume ``E`` (J m-3)."""
    E = h * p + 0.5 * r * (un * un + ut * ut)
    m = r * un
    return (m, m * un + p, m * ut, un * (E + p), m * Y), E


@kernel
def rusanov_flux(L, R):
    """Local Lax-Friedrichs (Rusanov 1961) flux.

    F = (F_L + F_R)/2 - s_max (U_R - U_L)/2,  s_max = max(|u_L| + c_L, |u_R| + c_R).
    """
    rL, unL, utL, pL, YL, gL, hL = L
    rR, unR, utR, pR, YR, gR, hR = R
    FL, EL = _physical_flux(rL, unL, utL, pL, YL, hL)
    FR, ER = _physical_flux(rR, unR, utR, pR, YR, hR)
    s = max(abs(unL) + math.sqrt(gL * pL / rL), abs(unR) + math.sqrt(gR * pR / rR))
    return (
        0.5 * (FL[0] + FR[0]) - 0.5 * s * (rR - rL),
        0.5 * (FL[1] + FR[1]) - 0.5 * s * (rR * unR - rL * unL),
        0.5 * (FL[2] + FR[2]) - 0.5 * s * (rR * utR - rL * utL),
        0.5 * (FL[3] + FR[3]) - 0.5 * s * (ER - EL),
        0.5 * (FL[4] + FR[4]) - 0.5 * s * (rR * YR - rL * YL),
    )


@kernel(inline="always")
def hllc_flux(L, R):
    """HLLC flux (Toro, Spruce & Speares 1994; Toro 2009, section 10.4).

    Wave speeds after Davis (1988): ``S_L = min(u_L - c_L, u_R - c_R)``,
    ``S_R = max(u_L + c_L, u_R + c_R)``; contact speed (Toro eq. 10.37)
    ``S* = (p_R - p_L + rho_L u_L (S_L - u_L) - rho_R u_R (S_R - u_R)) /
    (rho_L (S_L - u_L) - rho_R (S_R - u_R))``.

    The four cases of Toro eq. 10.26 collapse to one formula on the upwind side K of the
    contact (K = L if S* >= 0, else R): ``F = F_K + s (U*_K - U_K)`` with
    ``s = min(S_L, 0)`` for K = L and ``s = max(S_R, 0)`` for K = R (s = 0 is the
    supersonic case F = F_K), and the star state of eq. 10.39,
    ``U*_K = rho_K (S_K - u_K)/(S_K - S*) [1, S*, ut_K, E_K/rho_K + (S* - u_K)(S* + p_K/(rho_K (S_K - u_K))), Y_K]``.
    """  # noqa: E501
    rL, unL, utL, pL, YL, gL, hL = L
    rR, unR, utR, pR, YR, gR, hR = R
    cL = math.sqrt(gL * pL / rL)
    cR = math.sqrt(gR * pR / rR)
    SL = min(unL - cL, unR - cR)
    SR = max(unL + cL, unR + cR)
    aL = rL * (SL - unL)
    aR = rR * (SR - unR)
    S_star = (pR - pL + unL * aL - unR * aR) / (aL - aR)
    left = SL >= 0.0 or (S_star >= 0.0 and SR > 0.0)  # Toro's case order, made robust
    r = rL if left else rR
    un = unL if left else unR
    ut = utL if left else utR
    p = pL if left else pR
    Y = YL if left else YR
    a = aL if left else aR
    S = SL if left else SR
    s = min(SL, 0.0) if left else max(SR, 0.0)
    F, E = _physical_flux(r, un, ut, p, Y, hL if left else hR)
    supersonic = s == 0.0
    # in the supersonic case S - S* may vanish; the select discards that quotient
    factor = 0.0 if supersonic else a / (S - S_star)
    e_star = E / r + (S_star - un) * (S_star + p / a)
    return (
        F[0] + s * (factor - r),
        F[1] + s * (factor * S_star - r * un),
        F[2] + s * (factor * ut - r * ut),
        F[3] + s * (factor * e_star - E),
        F[4] + s * (factor * Y - r * Y),
    )


@kernel(inline="always")
def numerical_flux(kind, L, R):
    """The flux with ``gas.models.FLUX`` code ``kind`` (a compile-time constant in the
    kernels)."""
    if kind == FLUX_HLLC:
        return hllc_flux(L, R)
    return rusanov_flux(L, R)
