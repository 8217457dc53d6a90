"""Liquid fuels: their properties as ``@kernel`` functions of the temperature.

A fuel is a frozen :class:`Fuel` (plain numbers, validated) whose :attr:`Fuel.params` float64
array (or its tuple, ``materials.film.as_tuples``) is what numba kernels take; every property
is a small ``@kernel`` function of ``(T, params)``, inlined by LLVM (``spraysolver.jit``).
Index constants (``W_V``, ``T_BOIL``, ...) name the slots of ``params``; the vapour's film
properties mixed with the carrier's (viscosity, conductivity, ``rho D``) are in ``materials.film``.

Correlations (T in K, SI results):

* liquid density, DIPPR equation 105 (Perry's Chemical Engineers' Handbook, 8th ed., Table
  2-32; coefficients converted to kg m-3): ``rho_l = A / B^(1 + (1 - T/C)^D)``, with
  ``1 - T/C`` clipped at 0 (so ``rho_l`` is finite up to and beyond ``C = T_crit``);
  a constant density is ``A = rho, B = 1``.
* liquid heat capacity, a polynomial ``cp_l = c0 + c1 T + ... + c4 T^4`` (J kg-1 K-1):
  DIPPR equation 100 of Perry's Table 2-153 for n-decane, n-dodecane and water; for
  n-heptane (DIPPR equation 114 in Perry's) a quartic least-squares fit of that equation
  over 200-460 K (largest deviation 0.16 %).
* latent heat, Watson (1943) relation from a reference value (Poling, Prausnitz & O'Connell,
  *The Properties of Gases and Liquids*, 5th ed., eq. 7-12.1):
  ``L(T) = L_ref ((T_c - T) / (T_c - T_ref))^n``, ``n = 0.38``, zero at and above ``T_c``.
  The references are the enthalpies of vaporization at the normal boiling point of Majer &
  Svoboda (1985), as tabulated in the NIST Chemistry WebBook and the CRC Handbook.
  Watson's relation is accurate to a few per cent over ~150 K (5 % for n-dodecane between
  T_boil and 298 K).
* saturation pressure, Antoine ``log10(p_sat / Pa) = A - B / (T + C)`` (NIST WebBook
  coefficients, given there for bar, here + 5 for Pa), or, for a fuel without Antoine
  coefficients, Clausius-Clapeyron with a constant latent heat ``L(T_boil)``:
  ``p_sat = p_atm exp(L W_v / R (1/T_boil - 1/T))`` (exact at ``T_boil`` by construction).
* vapour heat capacity: in the gas model and every enthalpy one constant ``cp_v`` (the gas
  is calorically perfect), the ideal-gas value at 400 K of DIPPR equation 107; in the film
  (the transfer numbers of the droplet models) its value at the film temperature, DIPPR
  equation 107 (Aly & Lee 1981; Perry's 8th ed., Table 2-156, 200-1500 K for the alkanes,
  100-2273 K for water): ``cp_v(T) = C1 + C2 ((C3/T)/sinh(C3/T))^2 + C4 ((C5/T)/cosh(C5/T))^2``
  (J kmol-1 K-1 in Perry's, divided by the molar mass here); a fuel without these
  coefficients uses its constant ``cp_v`` in the film too.
* vapour viscosity and thermal conductivity, DIPPR equation 102
  ``C1 T^C2 / (1 + C3/T + C4/T^2)`` (Pa s, W m-1 K-1) with the coefficients of Perry's 8th
  ed., Tables 2-312 (viscosity) and 2-314 (conductivity); ranges (K): n-heptane 182-1000
  (viscosity), 339-1000 (conductivity); n-decane 243-1000, 447-1000; n-dodecane 264-1000,
  489-1000; water 273-1073 for both. Perry's quotes errors below 5 % (viscosity) and 5-10 %
  (conductivity). Below its range a conductivity correlation is extrapolated (the film of an
  alkane droplet sits well above the droplet temperature, but may start below ``T_boil``).
  The DIPPR-102 coefficients of the four fuels equal, digit for digit, those of Perry's
  Tables 2-312 and 2-314 as tabulated by the ``chemicals`` package (``chemicals.viscosity.
  mu_data_Perrys_8E_2_312``, ``chemicals.thermal_conductivity.k_data_Perrys_8E_2_314``), and
  the DIPPR-107 ``cp_v(T)`` agrees with that package's TRC ideal-gas fits within 1 % at
  400-900 K (checked 2026-12-15; ``chemicals`` is not a dependency).

The kernels are written for the vectorised droplet loop (``spray.droplet.droplet_pass``):
``exp``, ``log`` and powers come from ``spraysolver.vecmath``, and a division by a
combination of constants is written as a product with its reciprocal (computed once,
outside the parcel loop, by LLVM), since a division costs several multiplications.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from spraysolver import vecmath
from spraysolver.jit import kernel
from spraysolver.materials.air import R_UNIVERSAL
from spraysolver.materials.fuel_library import LIBRARY

P_ATM = 101325.0
"""Standard atmosphere (Pa): the pressure of the normal boiling point."""

# slots of Fuel.params
W_V, T_BOIL, T_CRIT, L_REF, T_L_REF, WATSON_N = 0, 1, 2, 3, 4, 5
RHO_A, RHO_B, RHO_C, RHO_D = 6, 7, 8, 9
CP_L0 = 10  # five polynomial coefficients, slots 10..14
ANT_A, ANT_B, ANT_C, PSAT_MODEL = 15, 16, 17, 18
CP_V, DIFF_VOLUME = 19, 20
# derived constants, computed once in Python (``Fuel.params``) instead of once per parcel
LN_RHO_B, CBRT_DIFF_VOLUME, CLAUSIUS_A = 21, 22, 23  # ln B, V_v^(1/3), L(T_boil) W_v / R
MU_V0, K_V0 = 24, 28  # four DIPPR-102 coefficients each: vapour viscosity, conductivity
CPV0 = 32  # five DIPPR-107 coefficients of the film cp_v(T), C1, C2, C4 in J kg-1 K-1
N_FUEL_PARAMS = 37

PSAT_ANTOINE, PSAT_CLAUSIUS = 0, 1
"""Codes in ``params[PSAT_MODEL]``."""


def _numbers(value, name: str, length: int | None = None) -> tuple[float, ...]:
    """A number or a sequence of numbers as a tuple of finite floats, or ValueError."""
    items = [value] if isinstance(value, int | float) else value
    try:
        out = tuple(float(x) for x in items)
    except (TypeError, ValueError):
        raise ValueError(f"fuel field '{name}' must be a number or a list of numbers") from None
    if not all(math.isfinite(x) for x in out):
        raise ValueError(f"fuel field '{name}' must be finite")
    if length is not None and len(out) != length:
        raise ValueError(f"fuel field '{name}' needs {length} numbers, got {len(out)}")
    return out


@dataclass(frozen=True)
class Fuel:
    """A single-component liquid fuel; see the module docstring for the correlations.

    ``density`` holds DIPPR-105 ``(A kg m-3, B, C K, D)``; ``cp_liquid`` up to five polynomial
    coefficients (J kg-1 K-1, ascending powers of T in K); ``antoine`` ``(A, B K, C K)`` for
    ``log10(p/Pa)`` or ``None`` for Clausius-Clapeyron; ``vapour_viscosity`` (Pa s) and
    ``vapour_conductivity`` (W m-1 K-1) one to four DIPPR-102 coefficients (one number: a
    constant); ``cp_vapour_film`` the five DIPPR-107 coefficients (J kmol-1 K-1, K) of the
    film's vapour heat capacity, or ``None`` for the constant ``cp_vapour``; ``T_range`` the
    validity range (K) of the correlations (informative: the kernels evaluate them anywhere).
    """

    name: str
    molar_mass: float  # kg mol-1
    T_boil: float  # K, at 101325 Pa
    T_crit: float  # K
    latent_heat_ref: float  # J kg-1 at T_latent_ref
    T_latent_ref: float  # K
    density: tuple[float, float, float, float]
    cp_liquid: tuple[float, ...]
    cp_vapour: float  # J kg-1 K-1
    diffusion_volume: float  # Fuller atomic diffusion volume of the vapour molecule
    vapour_viscosity: tuple[float, ...]  # DIPPR-102, Pa s
    vapour_conductivity: tuple[float, ...]  # DIPPR-102, W m-1 K-1
    cp_vapour_film: tuple[float, float, float, float, float] | None = None  # DIPPR-107
    antoine: tuple[float, float, float] | None = None
    watson_exponent: float = 0.38
    T_range: tuple[float, float] = (0.0, 1.0e4)
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        positive = {
            "molar_mass": self.molar_mass,
            "T_boil": self.T_boil,
            "T_crit": self.T_crit,
            "latent_heat_ref": self.latent_heat_ref,
            "T_latent_ref": self.T_latent_ref,
            "cp_vapour": self.cp_vapour,
            "diffusion_volume": self.diffusion_volume,
            "watson_exponent": self.watson_exponent,
        }
        for key, value in positive.items():
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"fuel '{self.name}': '{key}' must be a positive number")
        if self.T_crit <= self.T_boil:
            raise ValueError(f"fuel '{self.name}': 'T_crit' must exceed 'T_boil'")
        if self.T_latent_ref >= self.T_crit:
            raise ValueError(f"fuel '{self.name}': 'T_latent_ref' must be below 'T_crit'")
        if len(self.density) != 4 or self.density[0] <= 0 or self.density[1] <= 0:
            raise ValueError(f"fuel '{self.name}': 'density' needs A > 0, B > 0, C, D")
        if not 1 <= len(self.cp_liquid) <= 5:
            raise ValueError(f"fuel '{self.name}': 'cp_liquid' takes 1 to 5 coefficients")
        if self.antoine is not None and len(self.antoine) != 3:
            raise ValueError(f"fuel '{self.name}': 'antoine' needs (A, B, C)")
        for key in ("vapour_viscosity", "vapour_conductivity"):
            if not 1 <= len(getattr(self, key)) <= 4:
                raise ValueError(f"fuel '{self.name}': '{key}' takes 1 to 4 DIPPR-102 numbers")
        if self.cp_vapour_film is not None and len(self.cp_vapour_film) != 5:
            raise ValueError(f"fuel '{self.name}': 'cp_vapour_film' needs 5 DIPPR-107 numbers")
        lo, hi = self.T_range
        if not lo < hi:
            raise ValueError(f"fuel '{self.name}': 'T_range' must be increasing")
        check = np.array([max(lo, 1.0), min(hi, self.T_crit - 1e-9)])
        params = self.params
        A, B, C, D = self.density
        for T in check:
            rho = A / B ** (1.0 + max(1.0 - T / C, 0.0) ** D)  # plain Python: no compilation
            if not (rho > 0 and liquid_heat_capacity.py_func(T, params) > 0):
                raise ValueError(
                    f"fuel '{self.name}': density and cp_liquid must be positive over T_range"
                )
            mu, k = vapour_transport.py_func(T, params)
            if not (mu > 0 and k > 0 and vapour_heat_capacity.py_func(T, params) > 0):
                raise ValueError(
                    f"fuel '{self.name}': vapour_viscosity, vapour_conductivity and "
                    "cp_vapour_film must be positive over T_range"
                )

    @property
    def params(self) -> np.ndarray:
        """The float64 array the kernels take (slots named by the module constants; the
        derived slots from ``LN_RHO_B`` on hold constants the kernels would otherwise
        recompute for every parcel)."""
        p = np.zeros(N_FUEL_PARAMS)
        p[W_V] = self.molar_mass
        p[T_BOIL] = self.T_boil
        p[T_CRIT] = self.T_crit
        p[L_REF] = self.latent_heat_ref
        p[T_L_REF] = self.T_latent_ref
        p[WATSON_N] = self.watson_exponent
        p[RHO_A : RHO_D + 1] = self.density
        p[CP_L0 : CP_L0 + len(self.cp_liquid)] = self.cp_liquid
        if self.antoine is None:
            p[PSAT_MODEL] = PSAT_CLAUSIUS
        else:
            p[ANT_A : ANT_C + 1] = self.antoine
            p[PSAT_MODEL] = PSAT_ANTOINE
        p[CP_V] = self.cp_vapour
        p[DIFF_VOLUME] = self.diffusion_volume
        p[LN_RHO_B] = math.log(self.density[1])
        p[CBRT_DIFF_VOLUME] = self.diffusion_volume ** (1.0 / 3.0)
        ratio = (self.T_crit - self.T_boil) / (self.T_crit - self.T_latent_ref)  # Watson
        L_boil = self.latent_heat_ref * ratio**self.watson_exponent
        p[CLAUSIUS_A] = L_boil * self.molar_mass / R_UNIVERSAL
        p[MU_V0 : MU_V0 + len(self.vapour_viscosity)] = self.vapour_viscosity
        p[K_V0 : K_V0 + len(self.vapour_conductivity)] = self.vapour_conductivity
        if self.cp_vapour_film is None:  # constant: C1 = cp_v, C2 = C4 = 0 (C3, C5 any > 0)
            p[CPV0 : CPV0 + 5] = (self.cp_vapour, 0.0, 1.0, 0.0, 1.0)
        else:
            C1, C2, C3, C4, C5 = self.cp_vapour_film
            per_kg = 1.0 / (1e3 * self.molar_mass)  # J kmol-1 K-1 -> J kg-1 K-1
            p[CPV0 : CPV0 + 5] = (C1 * per_kg, C2 * per_kg, C3, C4 * per_kg, C5)
        return p

    @classmethod
    def from_dict(cls, raw: Mapping) -> Fuel:
        """A custom fuel from plain numbers (as a case file would give them).

        Required: ``name``, ``molar_mass`` (kg mol-1), ``T_boil``, ``T_crit`` (K),
        ``latent_heat`` (J kg-1, at ``T_latent_ref``, default ``T_boil``), ``density``
        (kg m-3: one number for a constant, or the four DIPPR-105 coefficients),
        ``cp_liquid`` (J kg-1 K-1: one number or up to five polynomial coefficients),
        ``cp_vapour`` (J kg-1 K-1), ``diffusion_volume`` (Fuller), ``vapour_viscosity``
        (Pa s) and ``vapour_conductivity`` (W m-1 K-1): one number (a constant) or up to four
        DIPPR-102 coefficients. Optional: ``cp_vapour_film`` (five DIPPR-107 coefficients,
        J kmol-1 K-1 and K; else ``cp_vapour`` in the film too), ``antoine`` ``[A, B, C]``
        for log10(p/Pa) (else Clausius-Clapeyron), ``watson_exponent``, ``T_range``
        ``[T_min, T_max]``, ``source``. Unknown keys are an error.
        """
        allowed = {
            "name", "molar_mass", "T_boil", "T_crit", "latent_heat", "T_latent_ref", "density",
            "cp_liquid", "cp_vapour", "diffusion_volume", "antoine", "watson_exponent",
            "T_range", "source", "vapour_viscosity", "vapour_conductivity", "cp_vapour_film",
        }  # fmt: skip
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise ValueError(f"unknown fuel field(s) {unknown}; allowed: {sorted(allowed)}")
        required = ["name", "molar_mass", "T_boil", "T_crit", "latent_heat", "density"]
        required += ["cp_liquid", "cp_vapour", "diffusion_volume"]
        required += ["vapour_viscosity", "vapour_conductivity"]
        missing = [key for key in required if key not in raw]
        if missing:
            raise ValueError(
                f"fuel is missing field(s) {missing} (vapour_viscosity Pa s and "
                "vapour_conductivity W m-1 K-1: one number or DIPPR-102 [C1, C2, C3, C4])"
            )
        scalars = {}
        for key in ["molar_mass", "T_boil", "T_crit", "latent_heat", "cp_vapour"]:
            (scalars[key],) = _numbers(raw[key], key, 1)
        (diffusion_volume,) = _numbers(raw["diffusion_volume"], "diffusion_volume", 1)
        density = _numbers(raw["density"], "density")
        if len(density) == 1:
            density = (density[0], 1.0, 1.0, 1.0)
        elif len(density) != 4:
            raise ValueError("fuel field 'density' takes 1 or 4 numbers")
        antoine = raw.get("antoine")
        cp_film = raw.get("cp_vapour_film")
        return cls(
            name=str(raw["name"]),
            molar_mass=scalars["molar_mass"],
            T_boil=scalars["T_boil"],
            T_crit=scalars["T_crit"],
            latent_heat_ref=scalars["latent_heat"],
            T_latent_ref=_numbers(raw.get("T_latent_ref", scalars["T_boil"]), "T_latent_ref", 1)[0],
            density=density,  # type: ignore[arg-type]
            cp_liquid=_numbers(raw["cp_liquid"], "cp_liquid"),
            cp_vapour=scalars["cp_vapour"],
            diffusion_volume=diffusion_volume,
            vapour_viscosity=_numbers(raw["vapour_viscosity"], "vapour_viscosity"),
            vapour_conductivity=_numbers(raw["vapour_conductivity"], "vapour_conductivity"),
            cp_vapour_film=None if cp_film is None else _numbers(cp_film, "cp_vapour_film", 5),  # type: ignore[arg-type]
            antoine=None if antoine is None else _numbers(antoine, "antoine", 3),  # type: ignore[arg-type]
            watson_exponent=_numbers(raw.get("watson_exponent", 0.38), "watson_exponent", 1)[0],
            T_range=_numbers(raw.get("T_range", (0.0, 1.0e4)), "T_range", 2),  # type: ignore[arg-type]
            source=str(raw.get("source", "user")),
        )

    def to_dict(self) -> dict:
        """Plain-number form accepted by :meth:`from_dict`."""
        raw = asdict(self)
        raw["latent_heat"] = raw.pop("latent_heat_ref")
        for key in ("antoine", "cp_vapour_film"):
            if raw[key] is None:
                del raw[key]
        return raw


# ---------------------------------------------------------------- property kernels

_LN10 = math.log(10.0)


@kernel
def liquid_density(T: float, fuel: np.ndarray) -> float:
    """rho_l(T) (kg m-3), DIPPR-105 ``A / B^(1 + (1 - T/C)^D)``, as
    ``A exp(-(1 + e) ln B)`` with ``e = density_exponent(T)``."""
    return density_from_exponent(density_exponent(T, fuel), fuel)


@kernel
def density_exponent(T: float, fuel: np.ndarray) -> float:
    """``e = (1 - T/C)^D`` of DIPPR-105 (``1 - T/C`` clipped at 0): ``rho_l = A B^-(1 + e)``,
    so that a density ratio ``rho_l(T1)/rho_l(T2) = exp((e2 - e1) ln B)`` needs no power."""
    return vecmath.pow(max(1.0 - T * (1.0 / fuel[RHO_C]), 0.0), fuel[RHO_D])


@kernel
def density_from_exponent(e: float, fuel: np.ndarray) -> float:
    """rho_l (kg m-3) from ``e = density_exponent(T)``: ``A exp(-(1 + e) ln B)``."""
    return fuel[RHO_A] * vecmath.exp(-(1.0 + e) * fuel[LN_RHO_B])


@kernel
def liquid_heat_capacity(T: float, fuel: np.ndarray) -> float:
    """cp_l(T) (J kg-1 K-1), quartic polynomial in T."""
    # scalar reads, not a slice: a view of ``fuel`` would cost two atomic reference-count
    # updates per call in a numba loop
    c = CP_L0
    return fuel[c] + T * (fuel[c + 1] + T * (fuel[c + 2] + T * (fuel[c + 3] + T * fuel[c + 4])))


@kernel
def latent_heat(T: float, fuel: np.ndarray) -> float:
    """L(T) (J kg-1), Watson: ``L_ref ((T_c - T)/(T_c - T_ref))^n``, 0 for T >= T_c."""
    ratio = max(fuel[T_CRIT] - T, 0.0) * (1.0 / (fuel[T_CRIT] - fuel[T_L_REF]))
    return fuel[L_REF] * vecmath.pow(ratio, fuel[WATSON_N])


@kernel
def saturation_pressure(T: float, fuel: np.ndarray) -> float:
    """p_sat(T) (Pa): Antoine ``10^(A - B/(T + C))`` or Clausius-Clapeyron about T_boil."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        return vecmath.exp(_LN10 * (fuel[ANT_A] - fuel[ANT_B] / (T + fuel[ANT_C])))
    return P_ATM * vecmath.exp(fuel[CLAUSIUS_A] * (1.0 / fuel[T_BOIL] - 1.0 / T))


@kernel
def saturation_slope(T: float, fuel: np.ndarray) -> float:
    """d ln(p_sat)/dT (K-1) of ``saturation_pressure``: ``ln 10 B/(T + C)^2`` (Antoine) or
    ``L(T_b) W_v/(R T^2)`` (Clausius-Clapeyron)."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        s = T + fuel[ANT_C]
        return _LN10 * fuel[ANT_B] / (s * s)
    return fuel[CLAUSIUS_A] / (T * T)


@kernel
def saturation_temperature(p_sat: float, fuel: np.ndarray) -> float:
    """The inverse of ``saturation_pressure``: the temperature (K) at which it equals
    ``p_sat`` (Pa), e.g. the boiling point at pressure ``p_sat``."""
    if fuel[PSAT_MODEL] == PSAT_ANTOINE:
        return fuel[ANT_B] / (fuel[ANT_A] - vecmath.log(p_sat) / _LN10) - fuel[ANT_C]
    return 1.0 / (1.0 / fuel[T_BOIL] - vecmath.log(p_sat / P_ATM) / fuel[CLAUSIUS_A])


@kernel
def liquid_enthalpy(T: float, fuel: np.ndarray) -> float:
    """h_l(T) = cp_v T - L(T) (J kg-1): the liquid enthalpy consistent with the gas model's
    vapour enthalpy ``h_v = cp_v T`` (zero at 0 K), so that ``h_v - h_l = L``."""
    return fuel[CP_V] * T - latent_heat(T, fuel)


@kernel
def vapour_transport(T: float, fuel: np.ndarray) -> tuple[float, float]:
    """``(mu_v, k_v)``: vapour viscosity (Pa s) and conductivity (W m-1 K-1), DIPPR-102
    ``C1 T^C2 / (1 + C3/T + C4/T^2)`` (one ``log`` shared by both powers)."""
    ln_T = vecmath.log(T)
    inv_T = 1.0 / T
    m, k = MU_V0, K_V0
    mu = fuel[m] * vecmath.exp(fuel[m + 1] * ln_T)
    mu /= 1.0 + inv_T * (fuel[m + 2] + inv_T * fuel[m + 3])
    kv = fuel[k] * vecmath.exp(fuel[k + 1] * ln_T)
    kv /= 1.0 + inv_T * (fuel[k + 2] + inv_T * fuel[k + 3])
    return mu, kv


@kernel
def vapour_heat_capacity(T: float, fuel: np.ndarray) -> float:
    """cp_v(T) (J kg-1 K-1) of the film, DIPPR-107 ``C1 + C2 (a/sinh a)^2 + C4 (b/cosh b)^2``,
    ``a = C3/T``, ``b = C5/T``, written with ``exp(-a)``, ``exp(-b)`` (``a/sinh a =
    2 a e^-a / (1 - e^-2a)``, ``b/cosh b = 2 b e^-b / (1 + e^-2b)``)."""
    c = CPV0
    inv_T = 1.0 / T
    a = fuel[c + 2] * inv_T
    b = fuel[c + 4] * inv_T
    ea = vecmath.exp(-a)
    eb = vecmath.exp(-b)
    sa = 2.0 * a * ea / (1.0 - ea * ea)
    sb = 2.0 * b * eb / (1.0 + eb * eb)
    return fuel[c] + fuel[c + 1] * sa * sa + fuel[c + 3] * sb * sb


# ---------------------------------------------------------------- the library

FUELS: dict[str, Fuel] = {name: Fuel(**data) for name, data in LIBRARY.items()}
"""The fuel library by case-file name (data in ``materials.fuel_library``)."""
