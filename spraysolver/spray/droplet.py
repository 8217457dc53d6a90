"""Single-droplet models (drag, heating, evaporation) and their stiff-stable time integrator.

State of one droplet: velocity ``(u, v)`` (m s-1), diameter ``d`` (m), uniform temperature
``T`` (K); its mass is ``m = rho_l(T) pi d^3 / 6`` (kg, ``rho_l`` from ``materials.fuels``). The
gas seen by the droplet (``rho_g`` kg m-3, ``u_g, v_g`` m s-1, ``T_g`` K, ``p`` Pa, vapour mass
fraction ``Y_g``) is held fixed over a step.

Equations (per droplet)::

    du/dt = lambda_u (u_g - u),        lambda_u = f(Re) 18 mu / (rho_l d^2)
    dm/dt = -pi d M                    (M: evaporation rate per unit diameter, kg m-1 s-1)
    m cp_l(T) dT/dt = pi d [A (T_g - T) - M L(T)]     (A: heat transfer per unit d, W m-1 K-1)

Models, chosen by name through one registry per kind (a new model is one branch and one
registry line):

* ``DRAG``: ``none`` (f = 0), ``stokes`` (f = 1), ``schiller-naumann`` (Schiller & Naumann
  1933: f = 1 + 0.15 Re^0.687 for Re < 1000, else f = 0.44 Re / 24), with
  ``Re = rho_g |u_g - u| d / mu``.
* ``HEAT``: ``none`` (no heat exchange: T is frozen, A = 0) or ``ranz-marshall`` (Ranz &
  Marshall 1952): ``Nu0 = 2 + 0.6 Re^(1/2) Pr^(1/3)`` (film ``Pr``), ``A = k Nu0`` without
  evaporation or with the d2-law, and with the Spalding models ``A = k Nu beta / (exp(beta) - 1)``,
  ``beta = cp_v M / (k Nu) = ln(1 + B_T)``: the Spalding heat-transfer number
  ``B_T = (1 + B_M)^phi - 1``, ``phi = (cp_v / cp_film) (Sh / Nu) / Le`` (Abramzon &
  Sirignano 1989, eqs. 23-26; the heat into the droplet is ``m_dot cp_v (T_g - T)/B_T``).
* ``EVAPORATION``: ``none``; ``d2-law`` with a given constant ``K`` (m2 s-1),
  ``d(d^2)/dt = -K`` i.e. ``M = rho_l K / 4``; ``spalding``: ``M = rho_f D_f Sh0 ln(1 + B_M)``,
  ``B_M = (Y_s - Y_g)/(1 - Y_s)`` (clipped at 0: no condensation), surface mass fraction from
  Raoult's law for a pure liquid ``X_s = p_sat(T)/p`` (capped at ``X_MAX``),
  ``Y_s = X_s W_v / (X_s W_v + (1 - X_s) W_c)``, ``Sh0 = 2 + 0.6 Re^(1/2) Sc^(1/3)``;
  ``abramzon-sirignano``: the same with the film correction ``F(B) = (1+B)^0.7 ln(1+B)/B``,
  ``Sh* = 2 + (Sh0 - 2)/F(B_M)``, ``Nu* = 2 + (Nu0 - 2)/F(B_T)`` (``B_T`` and ``Nu*`` by
  ``N_AS_ITERATIONS`` fixed-point sweeps from ``Nu* = Nu0``).

Film properties at the reference state of the 1/3 rule (Hubbard, Denny & Mills 1975; Yuen &
Chen 1976): ``T_f = T + (T_g - T)/3``, ``Y_f = Y_s + (Y_g - Y_s)/3`` (``Y_s = Y_g`` without a
Spalding model), from ``fuels.film_properties``: ``mu_f`` Wilke's mixture of the carrier's
Sutherland viscosity and the vapour's, ``k_f`` the Wassiljewa/Mason-Saxena mixture of the
conductivities, ``cp_f = (1 - Y_f) cp_c + Y_f cp_v(T_f)``, ``rho_f = p / (R_f T_f)``, ``D_f``
Fuller diffusivity; ``Pr = mu_f cp_f / k_f``, ``Sc = mu_f / (rho_f D_f)``, ``Le = Sc / Pr``.
The same ``mu_f`` enters the drag. ``cp_v`` in the transfer numbers (``beta``, ``B_T``) is
the film's ``cp_v(T_f)``; the enthalpies of the energy exchange use the gas model's constant
``cp_v`` (so the bookkeeping below stays exact whatever the film properties).

Integrator (``droplet_step``): a two-stage exponential midpoint method, without iteration.
Each equation is written as a relaxation ``dy/dt = lambda (y_eq - y)`` whose rate and target
are evaluated at a predicted midpoint state, then integrated exactly over the step:

* velocity: ``lambda_u`` the drag rate, ``y_eq = u_g``;
* mass: ``zeta = (m/m_n)^(2/3)`` (``= (d/d_n)^2`` at constant density) decreases at the
  nearly constant rate ``S`` (``d zeta/dt = -S``, as ``d^2`` in the d2-law);
* temperature: the heat balance ``F(T) = A (T_g - T) - M L`` is linearised about the stage
  temperature: ``dT/dt = lambda_T (T_eq - T)`` with ``lambda_T = pi d G / (m cp_l)``,
  ``G ~ -dF/dT`` and ``T_eq = T + F/G`` (a Newton step towards the wet-bulb temperature;
  ``dT/dt`` is exact at the stage). ``G`` is analytic: the derivative through the surface
  vapour fraction (``p_sat(T)`` in ``B_M``, and in ``A`` by the blowing factor) and ``L(T)``
  at fixed film properties, at least the convective ``A`` (so ``T_eq <= max(T, T_g)``).
  With a Spalding model ``T_eq`` does not cross ``T_stop``, ``_KINK_MARGIN`` below the kink
  of ``X_s = min(p_sat/p, X_MAX)`` (``fuels.saturation_temperature(X_MAX p)``, the boiling
  point, above which ``dM/dT = 0``); ``G`` is then the secant ``F / (T_stop - T)``;
* a half step with the rates of t_n predicts the midpoint state, whose rates give the full
  step ``u_new = u + (u_g - u)(1 - exp(-lambda_u dt))``, ``T_new = T + (T_eq - T)(1 -
  exp(-lambda_T dt))``, ``zeta_new = 1 - S dt - dS/dT (T_bar - T_h) dt``: ``S`` is taken at
  the mean temperature ``T_bar`` of that exponential trajectory rather than at the midpoint
  ``T_h`` (which gives a large ``lambda_T dt`` the evaporation of the thermal transient),
  clipped at 0 (the droplet is gone, ``d = 0``).

It is second order in dt for any bounded ``G`` (the midpoint rates supply the dt^2 term;
``G`` only sets the stiff behaviour), exact for constant rates (Stokes drag of a
non-evaporating droplet, the d2-law at constant T), and L-stable: with ``dt`` far above the
relaxation times the velocity goes to ``u_g`` and the temperature to the midpoint's Newton
target, so each step makes two Newton iterations for the wet-bulb temperature (near it the
error shrinks by ``(1 - G_exact/G)^2`` per step). Within a step the temperature moves
monotonically from ``T_n`` towards ``T_eq`` and the droplet never overshoots (no negative
diameter, no NaN).

Exchange sign conventions (``advance_droplets``, per parcel = per droplet times ``count``,
over one step, everything given TO THE GAS is positive):

    exchange[0]  evaporated mass            count (m_n - m_new)                    kg, >= 0
    exchange[1]  x momentum to the gas     -count (m_new u_new - m_n u_n)          kg m s-1
    exchange[2]  y momentum to the gas     -count (m_new v_new - m_n v_n)          kg m s-1
    exchange[3]  total energy to the gas   -count (m_new e_new - m_n e_n)          J
    exchange[4]  convective heat to gas    -count Q_in  (diagnostic, see below)    J

with the droplet's specific total energy ``e = h_l(T) + (u^2 + v^2)/2``. The momentum
exchange includes the momentum carried by the vapour (it leaves at the droplet velocity), so
gas + droplet momentum is conserved to round-off by construction, as are mass
(``exchange[0]`` goes to both ``rho`` and ``rho Y``) and total energy (``exchange[3]`` goes
to ``rho E``). A droplet that vanishes in a step hands all its mass, momentum and energy over.

Thermodynamic definitions (consistent with ``spraysolver.gas.thermo``, where internal
energies are ``e_k = cv_k T`` and enthalpies ``h_k = cp_k T``, zero at 0 K): the liquid
enthalpy is ``h_l(T) = cp_v T - L(T)`` (``fuels.liquid_enthalpy``), so that vapour leaving at
the droplet temperature carries ``h_v = cp_v T = h_l + L``. Liquid internal energy is taken
equal to its enthalpy (p/rho_l neglected). The sensible heating uses the tabulated
``cp_l(T)`` while ``dh_l/dT = cp_v - dL/dT``; the difference ``m (cp_l - dh_l/dT) dT``
is part of ``exchange[3]`` (it vanishes at the wet-bulb state; total energy is conserved
regardless). ``Q_in`` is the convective heat into the droplets over the step from the
droplet energy balance, ``m_mid cp_l(T_mid) (T_new - T_n) + m_evap (L(T_n) + L(T_new))/2``
(0 when ``heat = none``); then ``exchange[3] ~ exchange[4] + m_evap cp_v T_s + kinetic terms``.
With ``heat = none`` the temperature is frozen and the latent heat is drawn from the gas
through ``exchange[3]``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import literally
from numba.np.unsafe.ndarray import to_fixed_tuple

from spraysolver import vecmath
from spraysolver.jit import kernel
from spraysolver.materials.air import C_W
from spraysolver.materials.film import as_tuples, film_properties
from spraysolver.materials.fuels import (
    CP_V,
    LN_RHO_B,
    T_CRIT,
    W_V,
    WATSON_N,
    density_exponent,
    density_from_exponent,
    latent_heat,
    liquid_density,
    liquid_heat_capacity,
    saturation_pressure,
    saturation_slope,
    saturation_temperature,
)
from spraysolver.spray.models import (
    DRAG,
    DRAG_NONE,
    DRAG_SCHILLER_NAUMANN,
    DRAG_STOKES,
    DROPLET_PARAMS,
    EVAP_ABRAMZON_SIRIGNANO,
    EVAP_D2_LAW,
    EVAP_SPALDING,
    EVAPORATION,
    HEAT,
    HEAT_NONE,
    HEAT_RANZ_MARSHALL,
    droplet_slot,
)

N_EXCHANGE = 5
"""Rows of the exchange array: mass, x momentum, y momentum, energy, convective heat."""
X_MAX = 1.0 - 1e-6
"""Cap on the surface vapour mole fraction p_sat/p (a droplet at or above boiling)."""
N_AS_ITERATIONS = 4
"""Fixed-point sweeps for B_T and Nu* of the Abramzon-Sirignano model (fixed: smooth)."""
_KINK_MARGIN = 0.5
"""K: the linearised temperature target stops this far below the capped (boiling) point."""
_PI6 = math.pi / 6.0
N_MODEL_PARAMS = max(len(DROPLET_PARAMS), 1)
"""Length of the model-parameter array (``spray.models.droplet_parameters``)."""
D2_RATE = droplet_slot("d2_rate")
"""Slot of the d2-law constant K (m2 s-1)."""


def resolve_models(drag: str, heat: str, evaporation: str) -> tuple[int, int, int]:
    """Codes of the named models (``spray.models``), or ValueError naming what is allowed."""
    return DRAG.code(drag), HEAT.code(heat), EVAPORATION.code(evaporation)


@kernel(inline="always")
def is_film(evap: int) -> bool:
    """Whether the ``EVAPORATION`` code ``evap`` is a Spalding film model (the models with
    the ``film`` flag: they compute the surface state ``Y_s(T)`` and the transfer number
    ``B_M``)."""
    return evap == EVAP_SPALDING or evap == EVAP_ABRAMZON_SIRIGNANO


@kernel
def droplet_mass(d: float, T: float, fuel: np.ndarray) -> float:
    """m = rho_l(T) pi d^3 / 6 (kg)."""
    return liquid_density(T, fuel) * _PI6 * d * d * d


@kernel
def drag_factor(kind: int, Re: float, model: tuple) -> float:
    """f(Re) = C_D Re / 24 for the ``DRAG`` code ``kind`` (0 for ``none``); ``model`` the
    model-parameter tuple (slots of ``spray.models.DROPLET_PARAMS``)."""
    if kind == DRAG_STOKES:
        return 1.0
    if kind == DRAG_SCHILLER_NAUMANN:
        if Re < 1000.0:
            return 1.0 + 0.15 * vecmath.pow(Re, 0.687)
        return Re * (0.44 / 24.0)
    return 0.0


@kernel
def film_correction(B: float, ln1p_B: float) -> float:
    """Abramzon-Sirignano F(B) = (1 + B)^0.7 ln(1 + B) / B (-> 1 as B -> 0), given
    ``ln1p_B = ln(1 + B)``."""
    if B < 1e-8:
        return 1.0 + 0.2 * B
    return vecmath.exp(0.7 * ln1p_B) * ln1p_B / B


@kernel
def blowing_factor(beta: float) -> tuple[float, float, float]:
    """``(b, db/dbeta, B_T)`` for ``b = beta / (exp(beta) - 1) = ln(1 + B_T)/B_T`` with
    ``beta = ln(1 + B_T)`` (``b -> 1``, ``db/dbeta -> -1/2`` as ``beta -> 0``)."""
    if beta < 1e-4:
        return 1.0 - 0.5 * beta, beta / 6.0 - 0.5, beta + 0.5 * beta * beta
    B_T = vecmath.expm1(beta)
    inv_B_T = 1.0 / B_T
    b = beta * inv_B_T
    return b, (1.0 - b * (1.0 + B_T)) * inv_B_T, B_T


@kernel
def surface_mass_fraction(T: float, p: float, fuel: np.ndarray, carrier: np.ndarray):
    """``(Y_s, dY_s/dT)``: Y_s from Raoult's law ``X_s = min(p_sat(T)/p, X_MAX)`` for a
    single-component liquid, and its temperature derivative (0 where X_s is capped)."""
    X = saturation_pressure(T, fuel) / p
    dX = 0.0
    if X < X_MAX:
        dX = X * saturation_slope(T, fuel)
    else:
        X = X_MAX
    a = X * fuel[W_V]
    inv_den = 1.0 / (a + (1.0 - X) * carrier[C_W])
    return a * inv_den, fuel[W_V] * carrier[C_W] * dX * inv_den * inv_den


@kernel
def nusselt_sweep(Nu, Nu0, cpv_M, k):
    """One fixed-point sweep of the Abramzon-Sirignano ``Nu* = 2 + (Nu0 - 2)/F(B_T)`` with
    ``ln(1 + B_T) = cp_v M / (k Nu*)``, from the estimate ``Nu``."""
    beta = cpv_M / (k * Nu)
    _, _, B_T = blowing_factor(beta)
    return 2.0 + (Nu0 - 2.0) / film_correction(B_T, beta)


@kernel(inline="always")
def transfer_coefficients(T, d, slip, gas, fuel, carrier, heat, evap, model):
    """``(A, M, mu_f, dA/dT, dM/dT)``: heat transfer per unit diameter ``A`` (W m-1 K-1, heat
    flow into the droplet ``pi d A (T_g - T)``), evaporation rate per unit diameter ``M``
    (kg m-1 s-1, ``dm/dt = -pi d M``) and film viscosity ``mu_f`` (Pa s), at droplet
    temperature ``T``, diameter ``d`` and slip speed ``slip`` (m s-1); finite at ``d = 0``.
    ``gas`` is ``(rho_g, u_g, v_g, T_g, p, Y_g)``, ``model`` the model-parameter tuple.

    The derivatives are those through the surface state only (``Y_s(T)`` in ``B_M`` and, by
    the blowing factor, in ``A``) at fixed film properties, ``Sh`` and ``Nu``: the dominant,
    exponential, dependence, used for the linearised temperature update (0 for models
    without a Spalding evaporation)."""
    rho_g, _, _, T_g, p, Y_g = gas
    film = is_film(evap)
    Ys = Y_g
    dYs = 0.0
    if film:
        Ys, dYs = surface_mass_fraction(T, p, fuel, carrier)
    T_f = T + (T_g - T) * (1.0 / 3.0)
    Y_f = Ys + (Y_g - Ys) * (1.0 / 3.0)
    mu, k, cp_f, cp_v, rho_D = film_properties(T_f, Y_f, fuel, carrier)
    Re = rho_g * slip * d / mu
    sqrt_re = math.sqrt(Re)
    M = 0.0
    dM = 0.0
    if evap == EVAP_D2_LAW:
        M = 0.25 * liquid_density(T, fuel) * model[D2_RATE]
    elif film:
        Sc = mu / rho_D
        Sh = 2.0 + 0.6 * sqrt_re * vecmath.pow(Sc, 1.0 / 3.0)
        inv_1m_Ys = 1.0 / (1.0 - Ys)
        B_M = (Ys - Y_g) * inv_1m_Ys
        if B_M > 0.0:
            ln1p_B = vecmath.log1p(B_M)
            if evap == EVAP_ABRAMZON_SIRIGNANO:
                Sh = 2.0 + (Sh - 2.0) / film_correction(B_M, ln1p_B)
            M = rho_D * Sh * ln1p_B
            dM = rho_D * Sh * dYs * inv_1m_Ys  # d ln(1 + B_M)/dT = Y_s' / (1 - Y_s)
    A = 0.0
    dA = 0.0
    if heat == HEAT_RANZ_MARSHALL:
        Pr = mu * cp_f / k
        Nu0 = 2.0 + 0.6 * sqrt_re * vecmath.pow(Pr, 1.0 / 3.0)
        if film:
            cpv_M = cp_v * M
            Nu = Nu0
            if evap == EVAP_ABRAMZON_SIRIGNANO:
                # N_AS_ITERATIONS sweeps written out: a loop here would make the parcel
                # loop around it a non-innermost loop, which LLVM does not vectorise
                Nu = nusselt_sweep(Nu, Nu0, cpv_M, k)
                Nu = nusselt_sweep(Nu, Nu0, cpv_M, k)
                Nu = nusselt_sweep(Nu, Nu0, cpv_M, k)
                Nu = nusselt_sweep(Nu, Nu0, cpv_M, k)
            b, db, _ = blowing_factor(cpv_M / (k * Nu))
            A = k * Nu * b
            dA = db * cp_v * dM
        else:
            A = k * Nu0
    return A, M, mu, dA, dM


@kernel(inline="always")
def droplet_rates(state, m, rho_l, L, w, T_stop, gas, fuel, carrier, codes, model):
    """Rates of one droplet in ``state = (u, v, d, T)`` seen by ``gas = (rho_g, u_g, v_g, T_g,
    p, Y_g)``: ``(lambda_u 1/s, S 1/s, dS/dT 1/(s K), T_eq K, lambda_T 1/s)``
    with ``du/dt = lambda_u (u_g - u)``, ``d zeta/dt = -S`` for ``zeta = (m/m_n)^(2/3)`` and
    the linearised heat balance ``dT/dt = lambda_T (T_eq - T)`` (module docstring). ``m``,
    ``rho_l``, ``L`` are the droplet's mass, liquid density and latent heat (J kg-1, used only
    with a heat-transfer model), ``w = S / M``, ``T_stop`` the temperature the Newton target
    does not cross (module docstring); ``codes = (drag, heat, evaporation)``. ``d = 0`` gives
    infinite rates of velocity and temperature (the vanishing droplet follows the gas)."""
    u, v, d, T = state
    rho_g, u_g, v_g, T_g, _, _ = gas
    drag, heat, evap = codes
    du = u_g - u
    dv = v_g - v
    slip = math.sqrt(du * du + dv * dv)
    A, M, mu, dA, dM = transfer_coefficients(T, d, slip, gas, fuel, carrier, heat, evap, model)
    lam_u = 0.0
    if drag != DRAG_NONE:
        if d > 0.0:
            Re = rho_g * slip * d / mu
            lam_u = drag_factor(drag, Re, model) * 18.0 * mu / (rho_l * d * d)
        else:
            lam_u = np.inf
    T_eq = T
    lam_T = 0.0
    if heat != HEAT_NONE:
        dL = 0.0
        if L > 0.0:
            dL = -fuel[WATSON_N] * L / (fuel[T_CRIT] - T)
        # F = A (T_g - T) - M L and G ~ -dF/dT, at least the convective A
        F = A * (T_g - T) - M * L
        G = max(A - (T_g - T) * dA + L * dM + M * dL, A)
        T_eq = T + F / G
        if T < T_stop < T_eq or T_eq < T_stop < T:
            # not across the kink of X_s = min(p_sat/p, X_MAX): stop before it, same dT/dt
            T_eq = T_stop
            G = F / (T_stop - T)
        lam_T = np.inf
        if d > 0.0:
            lam_T = math.pi * d * G / (m * liquid_heat_capacity(T, fuel))
    return lam_u, w * M, w * dM, T_eq, lam_T


@kernel(inline="always")
def droplet_step(state, gas, dt, fuel, carrier, codes, model):
    """Advance one droplet ``state = (u, v, d, T)`` by ``dt`` (s) in the gas ``gas = (rho_g,
    u_g, v_g, T_g, p, Y_g)``, exponential midpoint (see the module docstring).

    Returns ``(u, v, d, T, m_evap, px, py, energy, heat)`` per droplet: new state, evaporated
    mass (kg), momentum (kg m s-1), total energy (J) and convective heat (J) given to the gas.
    A droplet that fully evaporates returns ``d = 0``. ``fuel``, ``carrier``, ``codes`` are
    the tuples of ``as_tuples`` (made once per kernel call, outside the parcel loop),
    ``model`` the model-parameter tuple (slots of ``spray.models.DROPLET_PARAMS``).
    """
    u, v, d, T = state
    _, u_g, v_g, _, p, _ = gas
    heat = codes[1]
    # rho_l = A exp(-(1 + e) ln B) (fuels.density_exponent): a density ratio is one exp
    e_n = density_exponent(T, fuel)
    rho_n = density_from_exponent(e_n, fuel)
    m_n = rho_n * _PI6 * d * d * d
    L_n = latent_heat(T, fuel)
    T_stop = np.inf
    if heat != HEAT_NONE and is_film(codes[2]):
        T_stop = saturation_temperature(X_MAX * p, fuel) - _KINK_MARGIN
    # zeta = (m/m_n)^(2/3) = (rho_l/rho_n)^(2/3) (d/d_n)^2: d zeta/dt = -S = -w M with
    # w = 4 / (rho_l d_n^2 q^2), q = (rho_n/rho_l)^(1/3) (so S = -d(d^2)/dt / d^2 at t_n)
    w = 4.0 / (rho_n * d * d)
    lam_u, S, _, T_eq, lam_T = droplet_rates(
        state, m_n, rho_n, L_n, w, T_stop, gas, fuel, carrier, codes, model
    )
    # predictor: half step with the rates of t_n
    h = 0.5 * dt
    c = -vecmath.expm1(-lam_u * h)
    u_h = u + (u_g - u) * c
    v_h = v + (v_g - v) * c
    T_h = T
    rho_h = rho_n
    L_h = L_n
    q_h = 1.0
    if heat != HEAT_NONE:
        T_h = T + (T_eq - T) * -vecmath.expm1(-lam_T * h)
        q_h = vecmath.exp((density_exponent(T_h, fuel) - e_n) * (fuel[LN_RHO_B] / 3.0))
        rho_h = rho_n / (q_h * q_h * q_h)  # q_h = (rho_n / rho_h)^(1/3)
        L_h = latent_heat(T_h, fuel)
    zeta_h = max(1.0 - h * S, 0.0)
    sqrt_zeta = math.sqrt(zeta_h)
    state_h = (u_h, v_h, d * sqrt_zeta * q_h, T_h)
    m_h = m_n * zeta_h * sqrt_zeta
    w = 4.0 / (rho_h * d * d * q_h * q_h)
    lam_u, S, dS, T_eq, lam_T = droplet_rates(
        state_h, m_h, rho_h, L_h, w, T_stop, gas, fuel, carrier, codes, model
    )
    # corrector: the full step with the midpoint rates
    c = -vecmath.expm1(-lam_u * dt)
    u_new = u + (u_g - u) * c
    v_new = v + (v_g - v) * c
    # mass: midpoint rule, with S taken at the mean temperature T_bar of the step's
    # trajectory T(t) = T_eq + (T_n - T_eq) exp(-lambda_T t) rather than at T_h (S linear in
    # T between them: T_bar - T_h = O(dt^2), so second order is kept, and when lambda_T dt is
    # large the transient from T_n to T_eq gets its share of the evaporation)
    loss = dt * S
    T_new = T
    q_new = 1.0
    if heat != HEAT_NONE:
        x = lam_T * dt
        c = -vecmath.expm1(-x)
        T_new = T + (T_eq - T) * c
        one_minus_phi = x * (0.5 - x / 6.0)  # 1 - (1 - exp(-x))/x
        if x > 1e-3:
            one_minus_phi = 1.0 - c / x
        loss += dS * (T + (T_eq - T) * one_minus_phi - T_h) * dt
        q_new = vecmath.exp((density_exponent(T_new, fuel) - e_n) * (fuel[LN_RHO_B] / 3.0))
    r = min(1.0 - max(loss, 0.0), 1.0)
    m_new = 0.0
    d_new = 0.0
    if r > 1e-14:
        sqrt_r = math.sqrt(r)
        m_new = m_n * r * sqrt_r
        d_new = d * sqrt_r * q_new  # m_new = rho_new pi d_new^3 / 6
    m_evap = m_n - m_new
    px = m_n * u - m_new * u_new
    py = m_n * v - m_new * v_new
    L_new = L_n
    q = 0.0
    if heat != HEAT_NONE:
        L_new = latent_heat(T_new, fuel)
        q = 0.5 * (m_n + m_new) * liquid_heat_capacity(0.5 * (T + T_new), fuel) * (T_new - T)
        q += m_evap * 0.5 * (L_n + L_new)
    # h_l = cp_v T - L (fuels.liquid_enthalpy)
    energy = m_n * (fuel[CP_V] * T - L_n + 0.5 * (u * u + v * v))
    energy -= m_new * (fuel[CP_V] * T_new - L_new + 0.5 * (u_new * u_new + v_new * v_new))
    return u_new, v_new, d_new, T_new, m_evap, px, py, energy, -q


@kernel
def droplet_pass(state, count, gas, dt, fuel, carrier, model, drag, heat, evaporation, exchange):
    """The loop of ``advance_droplets`` (same arguments, the model codes as three integers
    that must be compile-time constants: ``droplet_kernel`` and the parcel step pass their
    own constants, so that a kernel is compiled once per combination of models). ``dt`` is
    an array: droplet ``i`` is advanced by ``dt[i]`` (s; a parcel released during a step
    takes only the rest of it, ``coupling.parcel_step``).

    This is the loop that must run in SIMD registers: the model codes are literals
    (``numba.literally``), so that the models not chosen are compiled out instead of
    evaluated and discarded in every lane; the droplet step is computed for every parcel
    and kept where ``d > 0`` (no branch a lane could not take); and every function it calls
    is plain arithmetic (``spraysolver.vecmath``).
    """
    codes = (literally(drag), literally(heat), literally(evaporation))
    fuel, carrier = as_tuples(fuel, carrier)
    model = to_fixed_tuple(model, N_MODEL_PARAMS)
    u, v, d, T = state
    rho_g, u_g, v_g, T_g, p_g, Y_g = gas
    for i in range(u.size):
        live = d[i] > 0.0
        gas_i = (rho_g[i], u_g[i], v_g[i], T_g[i], p_g[i], Y_g[i])
        res = droplet_step((u[i], v[i], d[i], T[i]), gas_i, dt[i], fuel, carrier, codes, model)
        u[i] = res[0] if live else u[i]
        v[i] = res[1] if live else v[i]
        d[i] = res[2] if live else d[i]
        T[i] = res[3] if live else T[i]
        n = count[i]
        exchange[0, i] = n * res[4] if live else 0.0
        exchange[1, i] = n * res[5] if live else 0.0
        exchange[2, i] = n * res[6] if live else 0.0
        exchange[3, i] = n * res[7] if live else 0.0
        exchange[4, i] = n * res[8] if live else 0.0


@functools.cache
def droplet_kernel(drag: int, heat: int, evaporation: int):
    """``advance_droplets`` for one combination of model codes, a kernel callable from
    Python without the cost of ``numba.literally`` at every call (a failed typing attempt,
    milliseconds): its codes are numbers of the closure, which numba types as literals and
    its on-disk cache keys on."""

    @kernel
    def advance(state, count, gas, dt, fuel, carrier, model, exchange):
        droplet_pass(state, count, gas, dt, fuel, carrier, model, drag, heat, evaporation, exchange)

    return advance


def advance_droplets(
    state: tuple[np.ndarray, ...],
    count: np.ndarray,
    gas: tuple[np.ndarray, ...],
    dt: float | np.ndarray,
    fuel: np.ndarray,
    carrier: np.ndarray,
    codes: tuple[int, int, int],
    model: np.ndarray,
    exchange: np.ndarray,
) -> None:
    """Advance every droplet by ``dt`` (s; one step for all, or one per droplet) in place
    and write the parcel exchanges.

    Arrays of length n (float64): droplet ``state = (u, v, d, T)`` (m s-1, m s-1, m, K),
    ``count`` (droplets per parcel), and the gas seen by each parcel ``gas = (rho_g, u_g, v_g,
    T_g, p_g, Y_g)`` (kg m-3, m s-1, m s-1, K, Pa, 1). ``fuel = Fuel.params``, ``carrier =
    Carrier.params``, ``codes = (drag, heat, evaporation)`` integer codes (``resolve_models``),
    ``model`` the model-parameter array (``spray.models.droplet_parameters``). ``exchange``
    (5, n) receives, per parcel, the quantities given to the gas (rows: evaporated mass kg, x
    and y momentum kg m s-1, total energy J, convective heat J). Parcels with ``d <= 0`` are
    left as they are (zero
    exchange).
    """
    steps = np.full(count.size, dt, dtype=np.float64) if np.ndim(dt) == 0 else dt
    droplet_kernel(*(int(code) for code in codes))(
        tuple(state),
        count,
        tuple(gas),
        np.ascontiguousarray(steps),
        fuel,
        carrier,
        model,
        exchange,
    )
