"""Fuel library: tabulated reference values, physical behaviour, custom fuels."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from spraysolver.materials import air, film
from spraysolver.materials import fuels as fl
from spraysolver.materials.air import AIR, R_UNIVERSAL
from spraysolver.materials.fuels import FUELS, Fuel

# Tabulated values. Latent heat at T_boil (kJ mol-1): Majer & Svoboda (1985) via NIST
# WebBook / CRC Handbook "Enthalpy of vaporization"; at 298.15 K (kJ mol-1): CRC Handbook
# (same table). Density at 298.15 K (kg m-3): CRC Handbook "Physical constants of organic
# compounds" and IAPWS-95 for water. cp at 298.15 K (J mol-1 K-1): NIST WebBook liquid-phase
# heat capacity (Zabransky et al. 1996 recommended values) and IAPWS-95 for water.
TABLE = {
    "n-heptane": dict(L_b=31.77, L_298=36.57, rho=679.5, cp=224.7),
    "n-decane": dict(L_b=38.75, L_298=51.42, rho=726.6, cp=314.6),
    "n-dodecane": dict(L_b=43.64, L_298=61.52, rho=745.2, cp=375.3),
    "water": dict(L_b=40.65, L_298=43.98, rho=997.05, cp=75.33),
}


@pytest.mark.parametrize("name", sorted(FUELS))
def test_saturation_pressure_at_normal_boiling_point(name):
    """Antoine fits and boiling points come from different sources; 0.1 K on T_boil
    (~0.3 % in p_sat) is their consistency, so both are checked."""
    fuel = FUELS[name]
    p = fuel.params
    assert abs(fl.saturation_pressure(fuel.T_boil, p) / fl.P_ATM - 1.0) < 3e-3
    T_b = brentq(lambda T: fl.saturation_pressure(T, p) - fl.P_ATM, 250.0, 600.0)
    assert abs(T_b - fuel.T_boil) < 0.1


@pytest.mark.parametrize("name", sorted(FUELS))
def test_tabulated_values(name):
    fuel, ref = FUELS[name], TABLE[name]
    p, W = fuel.params, fuel.molar_mass
    # L(T_boil) is Watson's reference point: checks data and unit conversion
    assert fl.latent_heat(fuel.T_boil, p) * W / 1e3 == pytest.approx(ref["L_b"], rel=1e-12)
    # Watson extrapolation to 298 K: accurate to ~6 % over 70-190 K (Poling et al. 7-12)
    assert fl.latent_heat(298.15, p) * W / 1e3 == pytest.approx(ref["L_298"], rel=0.06)
    # DIPPR-105 density: Perry's quotes < 1 % error; here within 0.5 %
    assert fl.liquid_density(298.15, p) == pytest.approx(ref["rho"], rel=5e-3)
    # DIPPR-100/114 heat capacity: within 1 %
    assert fl.liquid_heat_capacity(298.15, p) * W == pytest.approx(ref["cp"], rel=1e-2)


@pytest.mark.parametrize("name", sorted(FUELS))
def test_monotone_and_positive_over_validity_range(name):
    fuel = FUELS[name]
    p = fuel.params
    lo = max(fuel.T_range[0], 250.0)
    T = np.linspace(lo, min(fuel.T_range[1], fuel.T_crit - 1.0), 200)
    rho = np.array([fl.liquid_density(x, p) for x in T])
    cp = np.array([fl.liquid_heat_capacity(x, p) for x in T])
    L = np.array([fl.latent_heat(x, p) for x in T])
    ps = np.array([fl.saturation_pressure(x, p) for x in T])
    assert np.all(rho > 0) and np.all(np.diff(rho) < 0)
    assert np.all(cp > 0)
    assert np.all(L > 0) and np.all(np.diff(L) < 0)
    assert np.all(ps > 0) and np.all(np.diff(ps) > 0)
    D = [film.binary_diffusivity(x, 1e5, p, AIR.params) for x in T]
    assert np.all(np.diff(D) > 0) and 2e-6 < D[0] < 3e-5


@pytest.mark.parametrize("name", sorted(FUELS))
def test_watson_vanishes_at_critical_point(name):
    fuel = FUELS[name]
    p = fuel.params
    assert fl.latent_heat(fuel.T_crit, p) == 0.0
    assert fl.latent_heat(fuel.T_crit + 10.0, p) == 0.0
    assert 0 < fl.latent_heat(fuel.T_crit - 1e-6, p) < 1e-2 * fl.latent_heat(fuel.T_boil, p)
    assert math.isfinite(fl.liquid_density(fuel.T_crit + 10.0, p))


def test_liquid_enthalpy_definition():
    fuel = FUELS["n-heptane"]
    p = fuel.params
    T = 330.0
    assert fl.liquid_enthalpy(T, p) == fuel.cp_vapour * T - fl.latent_heat(T, p)


@pytest.mark.parametrize("name", sorted(FUELS))
def test_film_density_diffusivity_is_density_times_fuller_and_pressure_free(name):
    """``film_density_diffusivity`` is written with the pressure cancelled: it must equal the
    ideal-gas film density times ``binary_diffusivity`` at any pressure (round-off: a few
    ulp from the rearranged products, bound 1e-14)."""
    fuel = FUELS[name]
    for T, Y in ((300.0, 0.0), (450.0, 0.3), (800.0, 0.9)):
        for pressure in (2e4, 1e5, 3e6):
            inv_W = (1.0 - Y) / AIR.molar_mass + Y / fuel.molar_mass
            rho = pressure / (R_UNIVERSAL * inv_W * T)
            D = film.binary_diffusivity(T, pressure, fuel.params, AIR.params)
            value = film.film_density_diffusivity(T, Y, fuel.params, AIR.params)
            assert value == pytest.approx(rho * D, rel=1e-14)


def test_sutherland_in_its_textbook_form():
    """The kernel folds the constants of ``mu_ref (T/T0)^1.5 (T0 + S)/(T + S)`` into one
    coefficient; the textbook form, written here, agrees to round-off (bound 1e-14)."""
    T0, S = AIR.T_mu_ref, AIR.sutherland
    for T in (200.0, 300.0, 1000.0, 2500.0):
        textbook = AIR.mu_ref * (T / T0) ** 1.5 * (T0 + S) / (T + S)
        assert film.carrier_viscosity(T, AIR.params) == pytest.approx(textbook, rel=1e-14)


def test_carrier_viscosity_of_air():
    """Sutherland's law against air at 300 K: 1.846e-5 Pa s (Incropera, Table A.4)."""
    assert film.carrier_viscosity(300.0, AIR.params) == pytest.approx(1.846e-5, rel=5e-3)


def test_carrier_conductivity_of_air():
    """Sutherland's law for k against air (Incropera, Table A.4): 0.0263 W m-1 K-1 at 300 K,
    0.0373 at 450 K, 0.0469 at 600 K; White quotes 2 % for the law over 170-850 K."""
    for T, k in ((300.0, 0.0263), (450.0, 0.0373), (600.0, 0.0469)):
        assert film.carrier_conductivity(T, AIR.params) == pytest.approx(k, rel=0.02)


def test_custom_fuel_from_dict_round_trip_and_validation():
    fuel = FUELS["n-decane"]
    assert Fuel.from_dict(fuel.to_dict()) == fuel
    raw = dict(
        name="my-fuel",
        molar_mass=0.1,
        T_boil=400.0,
        T_crit=600.0,
        latent_heat=3e5,
        density=700.0,
        cp_liquid=2000.0,
        cp_vapour=1800.0,
        diffusion_volume=150.0,
        vapour_viscosity=8e-6,
        vapour_conductivity=0.02,
    )
    custom = Fuel.from_dict(raw)
    p = custom.params
    assert fl.liquid_density(350.0, p) == 700.0
    assert fl.liquid_heat_capacity(350.0, p) == 2000.0
    # Clausius-Clapeyron without Antoine coefficients: exact at T_boil
    assert fl.saturation_pressure(400.0, p) == pytest.approx(fl.P_ATM, rel=1e-14)
    for bad, key in (
        ({**raw, "T_crit": 350.0}, "T_crit"),
        ({**raw, "molar_mass": -1.0}, "molar_mass"),
        ({**raw, "colour": "red"}, "colour"),
        ({k: v for k, v in raw.items() if k != "density"}, "density"),
        ({**raw, "antoine": [1.0, 2.0]}, "antoine"),
        ({k: v for k, v in raw.items() if k != "vapour_conductivity"}, "vapour_conductivity"),
        ({**raw, "vapour_viscosity": [1.0, 2.0, 3.0, 4.0, 5.0]}, "vapour_viscosity"),
        ({**raw, "vapour_viscosity": -1e-5}, "vapour_viscosity"),
        ({**raw, "cp_vapour_film": [1.0, 2.0]}, "cp_vapour_film"),
    ):
        with pytest.raises(ValueError, match=key):
            Fuel.from_dict(bad)


CUSTOM = dict(
    name="my-fuel",
    molar_mass=0.1,
    T_boil=400.0,
    T_crit=600.0,
    latent_heat=3e5,
    density=(60.0, 0.26, 600.0, 0.28),
    cp_liquid=2000.0,
    cp_vapour=1800.0,
    diffusion_volume=150.0,
    vapour_viscosity=8e-6,
    vapour_conductivity=0.02,
)
"""A DIPPR-105 fuel without Antoine coefficients (Clausius-Clapeyron)."""


@pytest.mark.parametrize("fuel", [*FUELS.values(), Fuel.from_dict(CUSTOM)], ids=lambda f: f.name)
def test_derived_slots_are_their_definitions(fuel):
    """The constants the kernels read instead of recomputing them per parcel. Python's
    ``**``, ``math.log`` and the kernels' ``pow`` are the same correctly rounded-or-nearly
    libm calls, so 1e-15 (a few ulp) is all the room given."""
    p = fuel.params
    assert p.shape == (fl.N_FUEL_PARAMS,)
    assert p[fl.LN_RHO_B] == pytest.approx(math.log(fuel.density[1]), rel=1e-15)
    assert p[fl.CBRT_DIFF_VOLUME] ** 3 == pytest.approx(fuel.diffusion_volume, rel=1e-15)
    L_b = fl.latent_heat(fuel.T_boil, p)
    assert p[fl.CLAUSIUS_A] == pytest.approx(L_b * fuel.molar_mass / R_UNIVERSAL, rel=1e-15)
    c = AIR.params
    assert c.shape == (air.N_CARRIER_PARAMS,)
    assert c[air.C_CBRT_DIFF_VOLUME] ** 3 == pytest.approx(AIR.diffusion_volume, rel=1e-15)


@pytest.mark.parametrize("name", sorted(FUELS))
def test_density_through_its_exponent_is_dippr_105(name):
    """``A exp(-(1 + e) ln B)`` against ``A / B^(1 + (1 - T/C)^D)`` written out, and the
    density ratio by one exp. The exponent ``(1 + e) ln B`` is ~2 in magnitude, so the
    exp-of-a-product form may differ from pow by a few ulp: 1e-14 relative."""
    fuel = FUELS[name]
    p = fuel.params
    A, B, C, D = fuel.density
    for T1, T2 in ((280.0, 300.0), (300.0, 300.5), (350.0, fuel.T_crit + 5.0)):
        rho1 = fl.liquid_density(T1, p)
        assert rho1 == pytest.approx(A / B ** (1.0 + max(1.0 - T1 / C, 0.0) ** D), rel=1e-14)
        e1, e2 = fl.density_exponent(T1, p), fl.density_exponent(T2, p)
        assert fl.density_from_exponent(e1, p) == rho1
        ratio = math.exp((e2 - e1) * p[fl.LN_RHO_B])
        assert ratio == pytest.approx(rho1 / fl.liquid_density(T2, p), rel=1e-14)


@pytest.mark.parametrize(
    "fuel", [FUELS["n-heptane"], Fuel.from_dict(CUSTOM)], ids=["antoine", "clausius"]
)
def test_saturation_temperature_inverts_saturation_pressure(fuel):
    """Both p_sat models: T -> p_sat -> T round trip (exact inverse formulas, 1e-12 leaves
    room for the ~1e-16 relative rounding times the ~10 condition number), and the slope
    d ln p_sat / dT against a centred difference (truncation ~1e-7 relative at h = 1e-3 K)."""
    p = fuel.params
    for T in (300.0, 350.0, 420.0):
        assert fl.saturation_temperature(fl.saturation_pressure(T, p), p) == pytest.approx(
            T, rel=1e-12
        )
        h = 1e-3
        slope = (
            math.log(fl.saturation_pressure(T + h, p)) - math.log(fl.saturation_pressure(T - h, p))
        ) / (2 * h)
        assert fl.saturation_slope(T, p) == pytest.approx(slope, rel=1e-6)


# ------------------------------------------------------------------ vapour and film properties


def dippr_102(T, c):
    """DIPPR equation 102 in its textbook form (Perry's 8th ed., Tables 2-312 and 2-314)."""
    c = (*c, 0.0, 0.0, 0.0)[:4]
    return c[0] * T ** c[1] / (1.0 + c[2] / T + c[3] / T**2)


def dippr_107(T, c, W):
    """DIPPR equation 107 (Perry's Table 2-156), J kmol-1 K-1 -> J kg-1 K-1."""
    a, b = c[2] / T, c[4] / T
    return (c[0] + c[1] * (a / math.sinh(a)) ** 2 + c[3] * (b / math.cosh(b)) ** 2) / (1e3 * W)


def wilke(x, mu, W, prop):
    """Wilke's rule written as the double sum of Poling et al. eqs. 9-5.13/14 (with
    ``prop = mu`` the viscosity; with ``prop = k`` the Mason-Saxena form of Wassiljewa)."""
    n = len(x)
    total = 0.0
    for i in range(n):
        den = 0.0
        for j in range(n):
            phi = (1 + (mu[i] / mu[j]) ** 0.5 * (W[j] / W[i]) ** 0.25) ** 2
            den += x[j] * phi / (8 * (1 + W[i] / W[j])) ** 0.5
        total += x[i] * prop[i] / den
    return total


@pytest.mark.parametrize("name", sorted(FUELS))
def test_film_properties_are_the_textbook_mixture_rules(name):
    """``film_properties`` against Wilke, Mason-Saxena, DIPPR-102/107 and Sutherland written
    out here from their sources; rearranged products, so round-off only (bound 1e-13)."""
    fuel = FUELS[name]
    W = (fuel.molar_mass, AIR.molar_mass)
    for T, Y in ((320.0, 0.0), (420.0, 0.35), (600.0, 0.8), (700.0, 1.0)):
        mu_v = dippr_102(T, fuel.vapour_viscosity)
        k_v = dippr_102(T, fuel.vapour_conductivity)
        mu_c = (
            AIR.mu_ref
            * (T / AIR.T_mu_ref) ** 1.5
            * (AIR.T_mu_ref + AIR.sutherland)
            / (T + AIR.sutherland)
        )
        k_c = (
            AIR.k_ref
            * (T / AIR.T_k_ref) ** 1.5
            * (AIR.T_k_ref + AIR.sutherland_k)
            / (T + AIR.sutherland_k)
        )
        x_v = (Y / W[0]) / (Y / W[0] + (1 - Y) / W[1])
        x = (x_v, 1 - x_v)
        cp_v = dippr_107(T, fuel.cp_vapour_film, fuel.molar_mass)
        mu, k, cp, cpv, rho_D = film.film_properties(T, Y, fuel.params, AIR.params)
        assert mu == pytest.approx(wilke(x, (mu_v, mu_c), W, (mu_v, mu_c)), rel=1e-13)
        assert k == pytest.approx(wilke(x, (mu_v, mu_c), W, (k_v, k_c)), rel=1e-13)
        assert cpv == pytest.approx(cp_v, rel=1e-13)
        assert cp == pytest.approx((1 - Y) * AIR.cp + Y * cp_v, rel=1e-13)
        assert rho_D == film.film_density_diffusivity(T, Y, fuel.params, AIR.params)
    # the pure limits are the pure properties exactly
    assert film.film_properties(500.0, 0.0, fuel.params, AIR.params)[0] == film.carrier_viscosity(
        500.0, AIR.params
    )


@pytest.mark.parametrize("name", sorted(FUELS))
def test_the_film_cp_v_is_the_constant_cp_v_at_400_K(name):
    """The gas model's constant ``cp_vapour`` is DIPPR-107 at 400 K (module docstring): the two
    entries of each fuel must agree (to the 1 J kg-1 K-1 the constant was rounded to)."""
    fuel = FUELS[name]
    assert fl.vapour_heat_capacity(400.0, fuel.params) == pytest.approx(fuel.cp_vapour, abs=1.5)


def test_a_custom_fuel_without_vapour_transport_names_what_is_missing():
    raw = {k: v for k, v in CUSTOM.items() if not k.startswith("vapour_")}
    with pytest.raises(ValueError, match=r"vapour_viscosity.*vapour_conductivity.*DIPPR-102"):
        Fuel.from_dict(raw)
    # a constant cp_v in the film when no DIPPR-107 coefficients are given
    fuel = Fuel.from_dict(CUSTOM)
    assert fl.vapour_heat_capacity(321.0, fuel.params) == pytest.approx(1800.0, rel=1e-15)
