"""Droplet models and their integrator: exact solutions, an independent ODE solution,
observed orders, stiff stability and exact exchange bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import X86_SIMD
from scipy.integrate import solve_ivp

from spraysolver.materials import film
from spraysolver.materials import fuels as fl
from spraysolver.materials.air import AIR, R_UNIVERSAL
from spraysolver.materials.fuels import FUELS
from spraysolver.spray.droplet import advance_droplets, droplet_mass, resolve_models
from spraysolver.spray.models import droplet_parameters

CARRIER = AIR.params


def gas(T_g=800.0, p=1e5, u_g=0.0, Y_g=0.0, n=1):
    """Uniform gas seen by n parcels: (rho_g, u_g, v_g, T_g, p, Y_g) arrays."""
    rho = p / (R_UNIVERSAL / AIR.molar_mass * T_g)
    return tuple(np.full(n, x) for x in (rho, u_g, 0.0, T_g, p, Y_g))


def run(fuel, models, d0, T0, u0, g, dt, n_steps, K=0.0, record=False):
    """Advance one droplet n_steps; returns final (u, d, T) or the history if record."""
    u, v, d, T = (np.array([x]) for x in (u0, 0.0, d0, T0))
    count = np.ones(1)
    ex = np.zeros((5, 1))
    codes = resolve_models(*models)
    history = [(0.0, u0, d0, T0, ex.copy())]
    for k in range(n_steps):
        model = droplet_parameters({"d2_rate": K})
        advance_droplets((u, v, d, T), count, g, dt, fuel.params, CARRIER, codes, model, ex)
        if record:
            history.append(((k + 1) * dt, u[0], d[0], T[0], ex.copy()))
    return history if record else (u[0], d[0], T[0])


def film_viscosity(T, T_g):
    """Sutherland viscosity of air at the 1/3-rule film temperature (written out here)."""
    Tf = T + (T_g - T) / 3.0
    T0, S = AIR.T_mu_ref, AIR.sutherland
    return AIR.mu_ref * (Tf / T0) ** 1.5 * (T0 + S) / (Tf + S)


def film_mixture(Tf, Yf, fuel):
    """``(mu, k, cp, cp_v)`` of the film written from the fuels module docstring: Wilke's
    rule for mu and the Mason-Saxena form of Wassiljewa's for k over (vapour, air), with the
    DIPPR-102 vapour and Sutherland air properties, mass-weighted cp with DIPPR-107 cp_v."""

    def dippr_102(c):
        c = (*c, 0.0, 0.0, 0.0)[:4]
        return c[0] * Tf ** c[1] / (1.0 + c[2] / Tf + c[3] / Tf**2)

    def sutherland(ref, T0, S):
        return ref * (Tf / T0) ** 1.5 * (T0 + S) / (Tf + S)

    mus = (dippr_102(fuel.vapour_viscosity), sutherland(AIR.mu_ref, AIR.T_mu_ref, AIR.sutherland))
    ks = (dippr_102(fuel.vapour_conductivity), sutherland(AIR.k_ref, AIR.T_k_ref, AIR.sutherland_k))
    W = (fuel.molar_mass, AIR.molar_mass)
    x_v = (Yf / W[0]) / (Yf / W[0] + (1.0 - Yf) / W[1])
    x = (x_v, 1.0 - x_v)
    phi = [
        [
            (1 + (mus[i] / mus[j]) ** 0.5 * (W[j] / W[i]) ** 0.25) ** 2
            / (8 * (1 + W[i] / W[j])) ** 0.5
            for j in range(2)
        ]
        for i in range(2)
    ]
    den = [sum(x[j] * phi[i][j] for j in range(2)) for i in range(2)]
    mu = sum(x[i] * mus[i] / den[i] for i in range(2))
    k = sum(x[i] * ks[i] / den[i] for i in range(2))
    c = fuel.cp_vapour_film
    a, b = c[2] / Tf, c[4] / Tf
    cpv = (c[0] + c[1] * (a / math.sinh(a)) ** 2 + c[3] * (b / math.cosh(b)) ** 2) / (
        1e3 * fuel.molar_mass
    )
    return mu, k, (1.0 - Yf) * AIR.cp + Yf * cpv, cpv


# ------------------------------------------------------------------ drag


def test_stokes_drag_is_exact_and_stable():
    fuel = FUELS["n-decane"]
    d0, T0, u0, T_g = 30e-6, 300.0, 12.0, 500.0
    g = gas(T_g=T_g, u_g=2.0)
    tau = fl.liquid_density(T0, fuel.params) * d0**2 / (18.0 * film_viscosity(T0, T_g))
    models = ("stokes", "none", "none")
    for dt, n in ((0.1 * tau, 50), (100.0 * tau, 3)):
        hist = run(fuel, models, d0, T0, u0, g, dt, n, record=True)
        for t, u, d, T, _ in hist:
            exact = 2.0 + (u0 - 2.0) * math.exp(-t / tau)
            assert abs(u - exact) <= 1e-13 * u0
            assert d == d0 and T == T0


def _drag_ref(fuel, d0, T0, u0, g, t_end):
    rho_l = fl.liquid_density(T0, fuel.params)
    mu = film_viscosity(T0, g[3][0])
    rho_g, u_g = g[0][0], g[1][0]

    def rhs(t, y):
        Re = rho_g * abs(u_g - y[0]) * d0 / mu
        return [(1.0 + 0.15 * Re**0.687) * 18.0 * mu / (rho_l * d0**2) * (u_g - y[0])]

    sol = solve_ivp(rhs, (0.0, t_end), [u0], method="Radau", rtol=1e-12, atol=1e-14)
    return sol.y[0, -1]


def test_schiller_naumann_drag_second_order():
    fuel = FUELS["n-dodecane"]
    d0, T0, u0 = 100e-6, 300.0, 30.0
    g = gas(T_g=300.0)
    tau = fl.liquid_density(T0, fuel.params) * d0**2 / (18.0 * film_viscosity(T0, 300.0))
    t_end = 0.5 * tau
    ref = _drag_ref(fuel, d0, T0, u0, g, t_end)
    errors = []
    for n in (4, 8, 16):
        u, _, _ = run(fuel, ("schiller-naumann", "none", "none"), d0, T0, u0, g, t_end / n, n)
        errors.append(abs(u - ref) / abs(u0 - ref))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), (errors, orders)
    # stiff: dt = 100 tau relaxes to the gas without overshoot
    u, _, _ = run(fuel, ("schiller-naumann", "none", "none"), d0, T0, u0, g, 100 * tau, 2)
    assert abs(u) < 1e-12


# ------------------------------------------------------------------ d2-law


@pytest.mark.parametrize("steps_per_life", [10.5, 0.1])
def test_d2_law_exact_and_hands_over_all_mass(steps_per_life):
    fuel = FUELS["n-heptane"]
    d0, T0, K = 40e-6, 300.0, 2e-7
    life = d0**2 / K
    dt = life / steps_per_life
    g = gas(T_g=600.0, u_g=1.0)
    m0 = droplet_mass(d0, T0, fuel.params)
    hist = run(fuel, ("stokes", "none", "d2-law"), d0, T0, 5.0, g, dt, 15, K=K, record=True)
    evaporated = 0.0
    for t, _, d, T, ex in hist:
        evaporated += ex[0, 0]
        assert d >= 0.0 and math.isfinite(d) and ex[0, 0] >= 0.0 and T == T0
        if t < life:
            assert abs(d**2 - (d0**2 - K * t)) <= 1e-12 * d0**2
        else:
            assert d == 0.0
    assert abs(evaporated - m0) <= 1e-12 * m0


# ------------------------------------------------------------------ Spalding / A-S


def as_rhs(t, y, fuel, g):
    """u, m, T of one droplet written from the droplet module's docstring."""
    u, m, T = y
    rho_g, u_g, T_g, p, Y_g = (g[i][0] for i in (0, 1, 3, 4, 5))
    fp = fuel.params
    rho_l = fl.liquid_density(T, fp)
    d = (6.0 * m / (math.pi * rho_l)) ** (1.0 / 3.0)
    X = min(fl.saturation_pressure(T, fp) / p, 1.0 - 1e-6)
    Ys = X * fuel.molar_mass / (X * fuel.molar_mass + (1.0 - X) * AIR.molar_mass)
    Tf = T + (T_g - T) / 3.0
    Yf = Ys + (Y_g - Ys) / 3.0
    mu, k, cpf, cpv = film_mixture(Tf, Yf, fuel)
    rhof = p * (1.0 / ((1.0 - Yf) / AIR.molar_mass + Yf / fuel.molar_mass)) / (R_UNIVERSAL * Tf)
    D = film.binary_diffusivity(Tf, p, fp, CARRIER)
    Re = rho_g * abs(u_g - u) * d / mu
    Sh0 = 2.0 + 0.6 * Re**0.5 * (mu / (rhof * D)) ** (1.0 / 3.0)
    Nu0 = 2.0 + 0.6 * Re**0.5 * (mu * cpf / k) ** (1.0 / 3.0)

    def F(B):
        return (1.0 + B) ** 0.7 * math.log(1.0 + B) / B if B > 1e-8 else 1.0

    BM = max((Ys - Y_g) / (1.0 - Ys), 0.0)
    mdot = math.pi * d * rhof * D * (2.0 + (Sh0 - 2.0) / F(BM)) * math.log(1.0 + BM)
    Nu = Nu0
    for _ in range(4):  # B_T = (1 + B_M)^phi - 1 and Nu* by fixed-point sweeps
        Nu = 2.0 + (Nu0 - 2.0) / F(math.exp(cpv * mdot / (math.pi * d * k * Nu)) - 1)
    B_T = math.exp(cpv * mdot / (math.pi * d * k * Nu)) - 1.0
    Q = mdot * cpv * (T_g - T) / B_T  # heat into the droplet
    drag = (1.0 + 0.15 * Re**0.687) * 18.0 * mu / (rho_l * d * d)
    dTdt = (Q - mdot * fl.latent_heat(T, fp)) / (m * fl.liquid_heat_capacity(T, fp))
    return [drag * (u_g - u), -mdot, dTdt]


MODELS_AS = ("schiller-naumann", "ranz-marshall", "abramzon-sirignano")


def _reference(fuel, d0, T0, u0, g, times):
    m0 = droplet_mass(d0, T0, fuel.params)
    sol = solve_ivp(
        as_rhs,
        (0.0, times[-1]),
        [u0, m0, T0],
        method="Radau",
        rtol=1e-10,
        atol=[1e-12, 1e-14 * m0, 1e-10],
        t_eval=times,
        args=(fuel, g),
    )
    u, m, T = sol.y
    d = (6.0 * m / (math.pi * np.array([fl.liquid_density(x, fuel.params) for x in T]))) ** (1 / 3)
    return u, d, T


def test_spalding_matches_independent_ode_and_is_second_order():
    fuel = FUELS["n-heptane"]
    d0, T0, u0 = 50e-6, 300.0, 5.0
    g = gas(T_g=800.0)
    times = np.array([1e-3, 2e-3, 4e-3])  # lifetime ~5.2 ms, d(4 ms) ~ 0.46 d0
    u_ref, d_ref, T_ref = _reference(fuel, d0, T0, u0, g, times)
    dt = 2.5e-5
    hist = run(fuel, MODELS_AS, d0, T0, u0, g, dt, 160, record=True)
    for t, ur, dr, Tr in zip(times, u_ref, d_ref, T_ref, strict=True):
        _, u, d, T, _ = hist[int(round(t / dt))]
        errs = (abs(d / dr - 1.0), abs(T / Tr - 1.0), abs(u - ur) / u0)
        assert max(errs) < 5e-5, errs
    errors = []
    for n in (40, 80, 160):
        _, d, _ = run(fuel, MODELS_AS, d0, T0, u0, g, times[-1] / n, n)
        errors.append(abs(d / d_ref[-1] - 1.0))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.5)), (errors, orders)


def test_spalding_stiff_heating_stays_stable_and_close():
    """Water in dry air at 300 K: thermal relaxation time ~0.05 s, lifetime ~7 s; dt = 0.5 s."""
    fuel = FUELS["water"]
    d0, T0, u0 = 100e-6, 300.0, 0.5
    g = gas(T_g=300.0)
    times = np.array([1.0, 2.0, 3.0])
    u_ref, d_ref, T_ref = _reference(fuel, d0, T0, u0, g, times)
    hist = run(fuel, MODELS_AS, d0, T0, u0, g, 0.5, 6, record=True)
    for t, ur, dr, Tr in zip(times, u_ref, d_ref, T_ref, strict=True):
        _, u, d, T, _ = hist[int(round(t / 0.5))]
        # observed: d within 0.46-0.73 % (the first step's temperature transient, which
        # carries extra evaporation, is resolved only to leading order), T within 4e-7
        assert abs(d / dr - 1.0) < 1e-2 and abs(T / Tr - 1.0) < 1e-6 and abs(u - ur) < 1e-9
    for _, u, d, T, ex in run(fuel, MODELS_AS, d0, T0, u0, g, 100.0, 3, record=True):
        assert np.all(np.isfinite([u, d, T])) and d >= 0.0 and ex[0, 0] >= 0.0


@pytest.mark.parametrize("T0", [300.0, 400.0])
def test_stiff_steps_reach_the_wet_bulb_from_below_and_above_boiling(T0):
    """n-heptane (boiling point 371.1 K at 1 bar) with dt of a few thermal relaxation times,
    from 300 K (the first Newton target lies above boiling) and from a superheated 400 K."""
    fuel = FUELS["n-heptane"]
    d0, u0, dt = 100e-6, 5.0, 1e-3
    g = gas(T_g=800.0)
    times = np.array([2e-3, 4e-3, 8e-3])
    u_ref, d_ref, T_ref = _reference(fuel, d0, T0, u0, g, times)
    hist = run(fuel, MODELS_AS, d0, T0, u0, g, dt, 8, record=True)
    temps = np.array([T for _, _, _, T, _ in hist])
    # monotonic, never above boiling from below, never below the wet-bulb from above
    assert np.all(np.diff(temps) * (T_ref[-1] - T0) >= 0.0)
    assert temps.max() < 371.1 if T0 < 371.1 else temps.min() > T_ref.min() - 0.5
    if T0 > 371.1:
        # the flash to the boiling point is not resolved (observed: d off by 8-34 %), but the
        # temperature reaches the wet-bulb (observed within 1.9e-3 at 8 ms)
        assert abs(temps[-1] / T_ref[-1] - 1.0) < 5e-3
        return
    for t, ur, dr, Tr in zip(times, u_ref, d_ref, T_ref, strict=True):
        _, u, d, T, _ = hist[int(round(t / dt))]
        # observed: d within 3.6e-4, T within 1.3e-4, u within 7.3e-4 u0
        errs = (abs(d / dr - 1.0), abs(T / Tr - 1.0), abs(u - ur) / u0)
        assert errs[0] < 1e-3 and errs[1] < 5e-4 and errs[2] < 2e-3, errs


@pytest.mark.parametrize(
    "models", [MODELS_AS, ("stokes", "ranz-marshall", "spalding"), ("stokes", "none", "d2-law")]
)
def test_exchanges_conserve_mass_momentum_energy(models):
    fuel = FUELS["n-decane"]
    rng = np.random.default_rng(7)
    n = 64
    u, v = rng.normal(0, 10, n), rng.normal(0, 10, n)
    d = rng.uniform(1e-6, 80e-6, n)
    d[:4] = [0.0, 1e-9, 2e-7, 1e-8]  # dead and vanishing droplets
    T = rng.uniform(290, 420, n)
    count = rng.uniform(1, 1e4, n)
    g = list(gas(n=n))
    g[0] = rng.uniform(0.3, 1.5, n)
    g[1], g[2] = rng.normal(0, 5, n), rng.normal(0, 5, n)
    g[3] = rng.uniform(300, 1200, n)
    g[5] = rng.uniform(0, 0.2, n)
    codes = resolve_models(*models)
    ex = np.zeros((5, n))
    fp = fuel.params
    for dt in (1e-5, 1e-3, 1.0):
        m0 = np.array([droplet_mass(a, b, fp) for a, b in zip(d, T, strict=True)])
        e0 = np.array([fl.liquid_enthalpy(b, fp) for b in T]) + 0.5 * (u * u + v * v)
        P0 = (count * m0 * u, count * m0 * v, count * m0 * e0)
        alive = d > 0
        model = droplet_parameters({"d2_rate": 1e-7})
        advance_droplets((u, v, d, T), count, g, dt, fp, CARRIER, codes, model, ex)
        assert np.all(np.isfinite(ex)) and np.all(np.isfinite(d)) and np.all(d >= 0)
        assert np.all(ex[:, ~alive] == 0.0) and np.all(ex[0] >= 0.0)
        m1 = np.array([droplet_mass(a, b, fp) for a, b in zip(d, T, strict=True)])
        e1 = np.array([fl.liquid_enthalpy(b, fp) for b in T]) + 0.5 * (u * u + v * v)
        scale = count * m0
        assert np.all(np.abs(ex[0] - count * (m0 - m1)) <= 1e-12 * scale)
        for row, before, after in zip((1, 2, 3), P0, (m1 * u, m1 * v, m1 * e1), strict=True):
            mag = np.abs(before) + count * m0 * 1e3
            assert np.all(np.abs(ex[row] + count * after - before) <= 1e-12 * mag)


def test_params_tuples_hold_every_slot_and_wrong_arrays_are_refused():
    """``droplet_step`` reads the params through ``as_tuples``, which lists the slots by
    hand: it must keep up with ``N_FUEL_PARAMS``/``N_CARRIER_PARAMS``, and arrays of another
    length (which it would read out of bounds) are refused."""
    from spraysolver.materials.film import as_tuples

    fp, codes = FUELS["n-heptane"].params, resolve_models(*MODELS_AS)
    fuel_t, carrier_t = as_tuples.py_func(fp, CARRIER)
    assert np.array_equal(fuel_t, fp) and np.array_equal(carrier_t, CARRIER)
    g = gas()
    one = tuple(np.array([x]) for x in (1.0, 0.0, 30e-6, 300.0))
    model = droplet_parameters({})
    with pytest.raises(ValueError, match="Fuel.params"):
        advance_droplets(one, np.ones(1), g, 1e-5, fp[:-1], CARRIER, codes, model, np.zeros((5, 1)))


@X86_SIMD
def test_the_droplet_pass_is_vectorised_without_libm_calls():
    """The parcel step's cost is this loop: it must compile to packed (SIMD) divisions,
    which scalar code never uses, and call no C-library transcendental (a call keeps a loop
    scalar; ``spraysolver.vecmath`` exists to avoid them). Compiled afresh (the on-disk cache
    keeps no assembly to inspect), with the LLVM options spraysolver's kernels compile with."""
    import re

    import numba

    from spraysolver.jit import set_llvm_options
    from spraysolver.spray.droplet import droplet_pass

    set_llvm_options()
    fresh = numba.njit(error_model="numpy")(droplet_pass.py_func)
    n = 16
    state = tuple(np.full(n, x) for x in (5.0, 0.0, 30e-6, 300.0))
    fresh(
        state,
        np.ones(n),
        tuple(gas(n=n)),
        np.full(n, 1e-5),
        FUELS["n-heptane"].params,
        CARRIER,
        droplet_parameters({}),
        *resolve_models("schiller-naumann", "ranz-marshall", "spalding"),
        np.zeros((5, n)),
    )
    asm = fresh.inspect_asm(fresh.signatures[0])
    assert re.search(r"\bv?divpd\s", asm)
    assert not re.search(r"\$(exp|expm1|log|log1p|pow|cbrt)(@PLT)?\b", asm)
