"""Plain-NumPy implementation of the fused parcel step, the baseline of ``bench parcels``.

What it is
    A whole-array (vectorised) NumPy version of exactly the work of
    ``spraysolver.coupling.parcel_step.parcel_step_kernel("linear", "linear", codes)`` for the
    benchmark configuration: a 2D periodic box, Schiller-Naumann drag, Ranz-Marshall heating
    and Spalding evaporation. No numba, no spraysolver kernels, no Python loop over parcels:
    every formula acts on whole arrays of parcels (blocks of ``CHUNK`` parcels, so that the
    temporaries stay in cache: the usual NumPy remedy for memory-bound expressions, as
    numexpr does internally), branches are ``np.where`` selections and the scatter onto the
    grid is ``np.add.at`` per block (in NumPy 2 as fast as ``np.bincount``, without its
    full-grid temporary per call). spraysolver is imported only for constants (the slots of
    ``Fuel.params`` and ``Carrier.params``, ``X_MAX``, the parcel status codes, the
    universal gas constant).

Why it exists
    ``spraysolver bench parcels`` reports the ratio of the numba parcel-steps per
    second to those of what a competent NumPy programmer would write for the same numerics.
    The baseline is meant to be honest: nothing is done twice, nothing is slowed down on
    purpose, and work the numba kernel does not do (the diagnostic convective heat
    ``exchange[4]``, which the fused kernel never deposits) is not done here either.

The scheme (all of it as in ``spraysolver.coupling`` and ``spraysolver.spray.droplet``)
    1. Gas at the parcel: ``s = (x - x0)/dx`` clamped to ``[0, n]``, lower centre
       ``k = floor(s - 1/2)`` and weight ``w = s - 1/2 - k``; bilinear interpolation of
       ``rho, u, v, p, Y`` from the ghosted primitives ``W`` written as ``a + w (b - a)``
       (``interpolation.gather``); ``T_g = p / (rho R(Y))``, ``R(Y) = (1-Y) R_c + Y R_v``.
    2. ``droplet_step``: the two-stage exponential midpoint integrator of
       ``spraysolver/spray/droplet.py``, mirrored formula by formula (same operations in the
       same order): film properties by the 1/3 rule (Wilke viscosity of the carrier's
       Sutherland and the vapour's DIPPR-102 viscosity, Wassiljewa/Mason-Saxena
       conductivity, DIPPR-107 cp_v at the film temperature, Pr from the film), Fuller
       diffusivity (as ``rho D``, in which the pressure cancels), Antoine or
       Clausius-Clapeyron ``p_sat``, Raoult's law with the ``X_MAX``
       cap, ``B_M`` clipped at 0, ``Sh0``/``Nu0`` of Ranz-Marshall, the Spalding blowing
       factor, the linearised heat balance ``T_eq = T + F/G`` with
       ``G = max(A - (T_g - T) A' + L M' + M L', A)`` and the ``T_stop`` guard below the
       boiling kink, the half-step predictor, the midpoint corrector with ``S`` at the mean
       temperature of the exponential trajectory, ``r`` clipped (``d = 0`` below 1e-14).
    3. Deposition: the parcel's exchanges times ``count / (V dt)`` (mass to ``rho`` and
       ``rho Y``, momentum to ``rho u``, ``rho v``, energy to ``rho E``) spread at the OLD
       position with cloud-in-cell weights ``(1 - t, t)`` per axis (tensor product), the
       virtual cells ``-1`` and ``n`` wrapped periodically (``deposition.fold_index``; one
       wrap suffices because ``s`` is clamped to ``[0, n]``).
    4. Move: ``x += (u_n + u_{n+1}) dt / 2``, likewise ``y``; fully evaporated parcels are
       marked ``DEAD``. Only ``ALIVE`` parcels with ``d > 0`` are advanced.

Results agree with the numba kernel to round-off (``tests/unit/test_numpy_parcels_baseline.py``):
the formulas and their operation order are the same; what differs is NumPy's own
``power``/``exp``/``log`` implementations (which may be SIMD versions a few ulp from libm)
and the summation order of the scatter (per block and corner rather than per parcel).

Run as a script for a quick throughput figure of this baseline alone::

    python benchmarks/numpy_parcels.py 256 256 1000000
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from spraysolver.materials.air import (
    C_CBRT_DIFF_VOLUME,
    C_CP,
    C_K_REF,
    C_MU_REF,
    C_SUTH,
    C_SUTH_K,
    C_T_K,
    C_T_MU,
    C_W,
    R_UNIVERSAL,
)
from spraysolver.materials.fuels import (
    ANT_A,
    ANT_B,
    ANT_C,
    CBRT_DIFF_VOLUME,
    CLAUSIUS_A,
    CP_L0,
    CP_V,
    CPV0,
    K_V0,
    L_REF,
    LN_RHO_B,
    MU_V0,
    P_ATM,
    PSAT_ANTOINE,
    PSAT_MODEL,
    RHO_A,
    RHO_C,
    RHO_D,
    T_BOIL,
    T_CRIT,
    T_L_REF,
    W_V,
    WATSON_N,
)
from spraysolver.spray.droplet import X_MAX
from spraysolver.spray.parcels import ALIVE, DEAD

KINK_MARGIN = 0.5
"""K below the boiling kink where the Newton target stops (``droplet._KINK_MARGIN``)."""
_PI6 = math.pi / 6.0
_LN10 = math.log(10.0)
CHUNK = 16384
"""Parcels per block: the ~60 temporaries of a block stay in the CPU caches instead of
streaming through memory (about 1.6x faster than whole arrays of 1e6 parcels)."""


# --- fuel and film properties (``spraysolver.materials``), elementwise ------------------


def density_exponent(T, fuel):
    """``e = (1 - T/C)^D`` of DIPPR-105, ``rho_l = A B^-(1 + e)``."""
    return np.maximum(1.0 - T * (1.0 / fuel[RHO_C]), 0.0) ** fuel[RHO_D]


def density_from_exponent(e, fuel):
    """rho_l from ``e``: ``A exp(-(1 + e) ln B)``."""
    return fuel[RHO_A] * np.exp(-(1.0 + e) * fuel[LN_RHO_B])


def liquid_heat_capacity(T, fuel):
    """cp_l(T), quartic polynomial (Horner)."""
    c = fuel[CP_L0 : CP_L0 + 5]
    return c[0] + T * (c[1] + T * (c[2] + T * (c[3] + T * c[4])))


def latent_heat(T, fuel):
    """L(T), Watson's relation, 0 at and above T_crit."""
    ratio = np.maximum(fuel[T_CRIT] - T, 0.0) * (1.0 / (fuel[T_CRIT] - fuel[T_L_REF]))
    return fuel[L_REF] * ratio ** fuel[WATSON_N]


def saturation_pressure(T, fuel):
    """p_sat(T): Antoine or Clausius-Clapeyron about T_boil."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        return 10.0 ** (fuel[ANT_A] - fuel[ANT_B] / (T + fuel[ANT_C]))
    return P_ATM * np.exp(fuel[CLAUSIUS_A] * (1.0 / fuel[T_BOIL] - 1.0 / T))


def saturation_slope(T, fuel):
    """d ln(p_sat)/dT."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        s = T + fuel[ANT_C]
        return _LN10 * fuel[ANT_B] / (s * s)
    return fuel[CLAUSIUS_A] / (T * T)


def capped_temperature(p, fuel):
    """Temperature where ``p_sat = X_MAX p`` (the boiling point at ``p``)."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        return fuel[ANT_B] / (fuel[ANT_A] - np.log10(X_MAX * p)) - fuel[ANT_C]
    return 1.0 / (1.0 / fuel[T_BOIL] - np.log(X_MAX * p / P_ATM) / fuel[CLAUSIUS_A])


def carrier_viscosity(T, carrier):
    """Sutherland's law."""
    T0 = carrier[C_T_MU]
    S = carrier[C_SUTH]
    coefficient = carrier[C_MU_REF] * (T0 + S) / (T0 * math.sqrt(T0))
    return coefficient * T * np.sqrt(T) / (T + S)


def carrier_conductivity(T, carrier):
    """Sutherland's law for the conductivity."""
    T0 = carrier[C_T_K]
    S = carrier[C_SUTH_K]
    coefficient = carrier[C_K_REF] * (T0 + S) / (T0 * math.sqrt(T0))
    return coefficient * T * np.sqrt(T) / (T + S)


def vapour_transport(T, fuel):
    """Vapour viscosity and conductivity, DIPPR-102 (one log for both powers)."""
    ln_T = np.log(T)
    inv_T = 1.0 / T
    m, k = MU_V0, K_V0
    mu = fuel[m] * np.exp(fuel[m + 1] * ln_T)
    mu /= 1.0 + inv_T * (fuel[m + 2] + inv_T * fuel[m + 3])
    kv = fuel[k] * np.exp(fuel[k + 1] * ln_T)
    kv /= 1.0 + inv_T * (fuel[k + 2] + inv_T * fuel[k + 3])
    return mu, kv


def vapour_heat_capacity(T, fuel):
    """Film cp_v(T), DIPPR-107 through exp(-C3/T) and exp(-C5/T)."""
    c = CPV0
    inv_T = 1.0 / T
    a = fuel[c + 2] * inv_T
    b = fuel[c + 4] * inv_T
    ea = np.exp(-a)
    eb = np.exp(-b)
    sa = 2.0 * a * ea / (1.0 - ea * ea)
    sb = 2.0 * b * eb / (1.0 + eb * eb)
    return fuel[c] + fuel[c + 1] * sa * sa + fuel[c + 3] * sb * sb


def film_properties(T, Y, fuel, carrier):
    """``(mu, k, cp, cp_v, rho D)`` of the film: Wilke, Wassiljewa/Mason-Saxena, mass-weighted
    cp, DIPPR-107 cp_v(T), ideal-gas density times Fuller."""
    mu_v, k_v = vapour_transport(T, fuel)
    mu_c = carrier_viscosity(T, carrier)
    k_c = carrier_conductivity(T, carrier)
    W_v = fuel[W_V]
    W_c = carrier[C_W]
    n_v = Y * (1.0 / W_v)
    n_c = (1.0 - Y) * (1.0 / W_c)
    inv_n = 1.0 / (n_v + n_c)
    x_v = n_v * inv_n
    x_c = n_c * inv_n
    r = np.sqrt(mu_v / mu_c) * math.sqrt(math.sqrt(W_c / W_v))
    phi_vc = (1.0 + r) * (1.0 + r) / math.sqrt(8.0 * (1.0 + W_v / W_c))
    phi_cv = phi_vc * (mu_c / mu_v) * (W_v / W_c)
    w_v = x_v / (x_v + x_c * phi_vc)
    w_c = x_c / (x_c + x_v * phi_cv)
    cp_v = vapour_heat_capacity(T, fuel)
    cp = (1.0 - Y) * carrier[C_CP] + Y * cp_v
    rho_D = film_density_diffusivity(T, Y, fuel, carrier)
    return w_v * mu_v + w_c * mu_c, w_v * k_v + w_c * k_c, cp, cp_v, rho_D


def film_density_diffusivity(T, Y, fuel, carrier):
    """rho D of the film: ideal-gas density times Fuller, Schettler & Giddings (1966)."""
    M_vc = 2.0e3 / (1.0 / fuel[W_V] + 1.0 / carrier[C_W])
    s = fuel[CBRT_DIFF_VOLUME] + carrier[C_CBRT_DIFF_VOLUME]
    coefficient = 1.43e-2 / (R_UNIVERSAL * math.sqrt(M_vc) * s * s)
    inv_W = (1.0 - Y) * (1.0 / carrier[C_W]) + Y * (1.0 / fuel[W_V])
    return coefficient * np.sqrt(T * np.sqrt(T)) / inv_W


# --- droplet models and integrator (``spraysolver.spray.droplet``), elementwise -----------


def transfer_coefficients(T, d, slip, rho_g, T_g, p, Y_g, fuel, carrier):
    """``(A, M, mu_f, dA/dT, dM/dT)`` for Ranz-Marshall heating + Spalding evaporation."""
    Wv, Wc = fuel[W_V], carrier[C_W]
    X = saturation_pressure(T, fuel) / p
    below = X < X_MAX
    dX = np.where(below, X * saturation_slope(T, fuel), 0.0)
    X = np.where(below, X, X_MAX)
    a = X * Wv
    inv_den = 1.0 / (a + (1.0 - X) * Wc)
    Ys = a * inv_den
    dYs = Wv * Wc * dX * inv_den * inv_den
    T_f = T + (T_g - T) * (1.0 / 3.0)
    Y_f = Ys + (Y_g - Ys) * (1.0 / 3.0)
    mu, k, cp_f, cp_v, rho_D = film_properties(T_f, Y_f, fuel, carrier)
    Re = rho_g * slip * d / mu
    sqrt_re = np.sqrt(Re)
    Sc = mu / rho_D
    Sh = 2.0 + 0.6 * sqrt_re * Sc ** (1.0 / 3.0)
    inv_1m_Ys = 1.0 / (1.0 - Ys)
    B_M = (Ys - Y_g) * inv_1m_Ys
    evaporating = B_M > 0.0
    rho_D_Sh = rho_D * Sh
    M = np.where(evaporating, rho_D_Sh * np.log1p(np.maximum(B_M, 0.0)), 0.0)
    dM = np.where(evaporating, rho_D_Sh * dYs * inv_1m_Ys, 0.0)
    Pr = mu * cp_f / k
    Nu0 = 2.0 + 0.6 * sqrt_re * Pr ** (1.0 / 3.0)
    b, db = blowing_factor(cp_v * M / (k * Nu0))
    A = k * Nu0 * b
    dA = db * cp_v * dM
    return A, M, mu, dA, dM


def blowing_factor(beta):
    """``(b, db/dbeta)`` of ``b = beta / (exp(beta) - 1)`` (series below 1e-4)."""
    B_T = np.expm1(beta)
    inv_B_T = 1.0 / B_T
    b = beta * inv_B_T
    small = beta < 1e-4
    return (
        np.where(small, 1.0 - 0.5 * beta, b),
        np.where(small, beta / 6.0 - 0.5, (1.0 - b * (1.0 + B_T)) * inv_B_T),
    )


def droplet_rates(u, v, d, T, m, rho_l, L, w, T_stop, rho_g, u_g, v_g, T_g, p, Y_g, fuel, carrier):
    """``(lambda_u, S, dS/dT, T_eq, lambda_T)`` (``droplet.droplet_rates``)."""
    du = u_g - u
    dv = v_g - v
    slip = np.sqrt(du * du + dv * dv)
    A, M, mu, dA, dM = transfer_coefficients(T, d, slip, rho_g, T_g, p, Y_g, fuel, carrier)
    alive = d > 0.0
    Re = rho_g * slip * d / mu
    f = np.where(Re < 1000.0, 1.0 + 0.15 * Re**0.687, Re * (0.44 / 24.0))
    lam_u = np.where(alive, f * 18.0 * mu / (rho_l * d * d), np.inf)
    dL = np.where(L > 0.0, -fuel[WATSON_N] * L / (fuel[T_CRIT] - T), 0.0)
    F = A * (T_g - T) - M * L
    G = np.maximum(A - (T_g - T) * dA + L * dM + M * dL, A)
    T_eq = T + F / G
    crossing = ((T < T_stop) & (T_stop < T_eq)) | ((T_eq < T_stop) & (T_stop < T))
    T_eq = np.where(crossing, T_stop, T_eq)
    G = np.where(crossing, F / (T_stop - T), G)
    lam_T = np.where(alive, math.pi * d * G / (m * liquid_heat_capacity(T, fuel)), np.inf)
    return lam_u, w * M, w * dM, T_eq, lam_T


def droplet_step(u, v, d, T, rho_g, u_g, v_g, T_g, p, Y_g, dt, fuel, carrier):
    """Advance all droplets by ``dt`` (``droplet.droplet_step`` with codes (2, 1, 2)).

    Returns ``(u, v, d, T, m_evap, px, py, energy)``: the new state and the evaporated mass,
    momentum and total energy given to the gas per droplet.
    """
    e_n = density_exponent(T, fuel)
    rho_n = density_from_exponent(e_n, fuel)
    m_n = rho_n * _PI6 * d * d * d
    L_n = latent_heat(T, fuel)
    T_stop = capped_temperature(p, fuel) - KINK_MARGIN
    gas = (rho_g, u_g, v_g, T_g, p, Y_g, fuel, carrier)
    w_n = 4.0 / (rho_n * d * d)
    lam_u, S, _, T_eq, lam_T = droplet_rates(u, v, d, T, m_n, rho_n, L_n, w_n, T_stop, *gas)
    # predictor: half step with the rates of t_n
    h = 0.5 * dt
    c = -np.expm1(-lam_u * h)
    u_h = u + (u_g - u) * c
    v_h = v + (v_g - v) * c
    T_h = T + (T_eq - T) * -np.expm1(-lam_T * h)
    q_h = np.exp((density_exponent(T_h, fuel) - e_n) * (fuel[LN_RHO_B] / 3.0))
    rho_h = rho_n / (q_h * q_h * q_h)
    L_h = latent_heat(T_h, fuel)
    zeta_h = np.maximum(1.0 - h * S, 0.0)
    sqrt_zeta = np.sqrt(zeta_h)
    d_h = d * sqrt_zeta * q_h
    m_h = m_n * zeta_h * sqrt_zeta
    w_h = 4.0 / (rho_h * d * d * q_h * q_h)
    lam_u, S, dS, T_eq, lam_T = droplet_rates(u_h, v_h, d_h, T_h, m_h, rho_h, L_h, w_h, T_stop,
                                              *gas)  # fmt: skip
    # corrector: the full step with the midpoint rates
    c = -np.expm1(-lam_u * dt)
    u_new = u + (u_g - u) * c
    v_new = v + (v_g - v) * c
    x = lam_T * dt
    c = -np.expm1(-x)
    T_new = T + (T_eq - T) * c
    one_minus_phi = np.where(x > 1e-3, 1.0 - c / x, x * (0.5 - x / 6.0))
    loss = dt * S + dS * (T + (T_eq - T) * one_minus_phi - T_h) * dt
    q_new = np.exp((density_exponent(T_new, fuel) - e_n) * (fuel[LN_RHO_B] / 3.0))
    r = np.minimum(1.0 - np.maximum(loss, 0.0), 1.0)
    remains = r > 1e-14
    sqrt_r = np.sqrt(np.maximum(r, 0.0))
    m_new = np.where(remains, m_n * r * sqrt_r, 0.0)
    d_new = np.where(remains, d * sqrt_r * q_new, 0.0)
    m_evap = m_n - m_new
    px = m_n * u - m_new * u_new
    py = m_n * v - m_new * v_new
    L_new = latent_heat(T_new, fuel)
    energy = m_n * (fuel[CP_V] * T - L_n + 0.5 * (u * u + v * v))
    energy -= m_new * (fuel[CP_V] * T_new - L_new + 0.5 * (u_new * u_new + v_new * v_new))
    return u_new, v_new, d_new, T_new, m_evap, px, py, energy


# --- the fused step --------------------------------------------------------------------------


def _linear_axis(position, origin, inv_d, n):
    """Lower centre index (interior numbering, ``-1..n-1``) and upper weight per parcel."""
    s = np.minimum(np.maximum((position - origin) * inv_d, 0.0), float(n))
    t = s - 0.5
    k = np.floor(t)
    return k.astype(np.intp), t - k


def parcel_step(
    W,
    thermo,
    S,
    inv_volume_dt,
    grid_args,
    x,
    y,
    u,
    v,
    d,
    T,
    count,
    status,
    dt,
    fuel,
    carrier,
    chunk=CHUNK,
):
    """Advance every ``ALIVE`` parcel with ``d > 0`` by ``dt`` and add its exchanges to ``S``.

    Arguments as ``parcel_step_kernel`` (2D periodic, linear interpolation and deposition,
    Schiller-Naumann + Ranz-Marshall + Spalding): ``W`` (5, rows, cols) ghosted primitives,
    ``thermo = [R_c, cv_c, R_v, cv_v]``, ``S`` (5, rows, cols) source rates (added to),
    ``inv_volume_dt = 1/(V dt)``, ``grid_args`` the grid bundle ``Grid.geometry``.
    Parcel arrays are updated in place. Gather, droplet step and scatter run on blocks of
    ``chunk`` parcels (see ``CHUNK``), the stencil and the move on all parcels at once.
    """
    x0, y0, inv_dx, inv_dy, gx, gy, nx, ny = grid_args
    if inv_dy == 0.0:
        raise ValueError("the NumPy parcel baseline is 2D only")
    active = (status == ALIVE) & (d > 0.0)
    every = bool(active.all())
    sel = slice(None) if every else np.flatnonzero(active)
    px, py = x[sel], y[sel]
    u_n, v_n, d_n, T_n = u[sel], v[sel], d[sel], T[sel]
    n_active = px.shape[0]
    cols = W.shape[2]
    Wf = W.reshape(W.shape[0], -1)
    ki, wx = _linear_axis(px, x0, inv_dx, nx)
    kj, wy = _linear_axis(py, y0, inv_dy, ny)
    base = (gy + kj) * cols + (gx + ki)
    # CIC deposition cells at the old position, virtual cells -1 and n wrapped periodically
    i0 = np.where(ki < 0, ki + nx, ki) + gx
    i1 = np.where(ki + 1 >= nx, ki + 1 - nx, ki + 1) + gx
    j0 = (np.where(kj < 0, kj + ny, kj) + gy) * cols
    j1 = (np.where(kj + 1 >= ny, kj + 1 - ny, kj + 1) + gy) * cols
    Sf = S.reshape(S.shape[0], -1)
    n = count[sel]
    new = np.empty((4, n_active))  # u, v, d, T
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, n_active, chunk):
            c = slice(start, start + chunk)
            # 1. gas at the parcels: bilinear, ``a + w (b - a)`` as interpolation.gather
            b0 = base[c]
            wx_c, wy_c = wx[c], wy[c]
            a = Wf.take(b0, axis=1)
            low = a + wx_c * (Wf.take(b0 + 1, axis=1) - a)
            b = Wf.take(b0 + cols, axis=1)
            high = b + wx_c * (Wf.take(b0 + cols + 1, axis=1) - b)
            rho_g, u_g, v_g, p_g, Y_g = low + wy_c * (high - low)
            T_g = p_g / (rho_g * ((1.0 - Y_g) * thermo[0] + Y_g * thermo[2]))
            # 2. droplets
            *new[:, c], m_evap, mx, my, energy = droplet_step(
                u_n[c], v_n[c], d_n[c], T_n[c], rho_g, u_g, v_g, T_g, p_g, Y_g, dt, fuel,
                carrier,
            )  # fmt: skip
            # 3. deposition of count * exchange / (V dt): mass to rho and rho Y, momentum,
            # energy, with the weights (1 - t, t) per axis (tensor product)
            cells = np.concatenate((j0[c] + i0[c], j0[c] + i1[c], j1[c] + i0[c], j1[c] + i1[c]))
            u0 = 1.0 - wx_c
            v0 = 1.0 - wy_c
            weights = np.concatenate((v0 * u0, v0 * wx_c, wy_c * u0, wy_c * wx_c))
            n_c = n[c]
            mass = np.tile(n_c * m_evap * inv_volume_dt, 4) * weights
            np.add.at(Sf[0], cells, mass)
            np.add.at(Sf[1], cells, np.tile(n_c * mx * inv_volume_dt, 4) * weights)
            np.add.at(Sf[2], cells, np.tile(n_c * my * inv_volume_dt, 4) * weights)
            np.add.at(Sf[3], cells, np.tile(n_c * energy * inv_volume_dt, 4) * weights)
            np.add.at(Sf[4], cells, mass)
    u_new, v_new, d_new, T_new = new
    # 4. move with the mean velocity; the fully evaporated are DEAD
    x[sel] = px + 0.5 * (u_n + u_new) * dt
    y[sel] = py + 0.5 * (v_n + v_new) * dt
    u[sel], v[sel], d[sel], T[sel] = u_new, v_new, d_new, T_new
    if every:
        status[~(d_new > 0.0)] = DEAD
    else:
        status[sel[~(d_new > 0.0)]] = DEAD


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("nx", type=int, nargs="?", default=256)
    parser.add_argument("ny", type=int, nargs="?", default=256)
    parser.add_argument("n_parcels", type=int, nargs="?", default=1_000_000)
    parser.add_argument("--steps", type=int, default=2)
    args = parser.parse_args()
    from spraysolver.bench.workloads import parcel_case
    from spraysolver.materials.air import AIR
    from spraysolver.materials.fuels import FUELS

    gas, state, dt = parcel_case(args.nx, args.ny, args.n_parcels)
    S = np.zeros_like(gas.source)
    scale = 1.0 / (gas.grid.cell_volume * dt)
    grid_args = gas.grid.geometry
    fuel, carrier = FUELS["n-heptane"].params, AIR.params
    start = time.perf_counter()
    for _ in range(args.steps):
        parcel_step(
            gas.W,
            gas.thermo,
            S,
            scale,
            grid_args,
            *(state[k] for k in "xyuvdT"),
            state["count"],
            state["status"],
            dt,
            fuel,
            carrier,
        )
        np.mod(state["x"], 1.0, out=state["x"])
        np.mod(state["y"], 1.0, out=state["y"])
    elapsed = time.perf_counter() - start
    rate = args.n_parcels * args.steps / elapsed
    print(f"numpy parcels: {rate / 1e6:.3f} M parcel-steps/s ({1e9 / rate:.0f} ns each)")


if __name__ == "__main__":
    _main()
