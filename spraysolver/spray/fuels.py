"""Liquid fuels and the carrier-gas film properties the droplet models need.

A fuel is a frozen :class:`Fuel` (plain numbers, validated) whose :attr:`Fuel.params` float64
array (or its tuple, ``spray.droplet.as_tuples``) is what numba kernels take; every property
is a small ``@kernel`` function of ``(T, params)``, inlined by LLVM (``spraysolver.jit``).
Index constants (``W_V``, ``T_BOIL``, ...) name the slots of ``params``.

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
* vapour heat capacity ``cp_v``: one constant (the gas model is calorically perfect), the
  ideal-gas value at 400 K of DIPPR equation 107 (Perry's Table 2-156).
* binary diffusivity of the vapour in the carrier, Fuller, Schettler & Giddings (1966)
  (Poling et al., eq. 11-4.4): ``D = 1.43e-7 T^1.75 / (p/1e5 sqrt(M_vc) (V_v^(1/3) +
  V_c^(1/3))^2)`` m2 s-1 with ``M_vc = 2 / (1/M_v + 1/M_c)`` in g mol-1 and the atomic
  diffusion volumes ``V`` (C 15.9, H 2.31, H2O 13.1, air 19.7); about 5 % accuracy.
* carrier viscosity, Sutherland's law ``mu = mu_ref (T/T_ref)^1.5 (T_ref + S)/(T + S)``
  (air: 1.716e-5 Pa s, 273.15 K, S = 110.4 K; White, *Viscous Fluid Flow*, 3rd ed.,
  Table 1-2); conductivity ``k = mu cp / Pr`` with a constant Prandtl number.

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
from spraysolver.gas.thermo import R_UNIVERSAL
from spraysolver.jit import kernel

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
N_FUEL_PARAMS = 24

PSAT_ANTOINE, PSAT_CLAUSIUS = 0, 1
"""Codes in ``params[PSAT_MODEL]``."""

# slots of Carrier.params
C_W, C_CP, C_MU_REF, C_T_MU, C_SUTH, C_PR, C_DIFF_VOLUME = 0, 1, 2, 3, 4, 5, 6
C_CBRT_PR, C_CBRT_DIFF_VOLUME = 7, 8  # derived: Pr^(1/3), V_c^(1/3)
N_CARRIER_PARAMS = 9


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
    ``log10(p/Pa)`` or ``None`` for Clausius-Clapeyron; ``T_range`` the validity range (K) of
    the correlations (informative: the kernels evaluate them anywhere).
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
        return p

    @classmethod
    def from_dict(cls, raw: Mapping) -> Fuel:
        """A custom fuel from plain numbers (as a case file would give them).

        Required: ``name``, ``molar_mass`` (kg mol-1), ``T_boil``, ``T_crit`` (K),
        ``latent_heat`` (J kg-1, at ``T_latent_ref``, default ``T_boil``), ``density``
        (kg m-3: one number for a constant, or the four DIPPR-105 coefficients),
        ``cp_liquid`` (J kg-1 K-1: one number or up to five polynomial coefficients),
        ``cp_vapour`` (J kg-1 K-1), ``diffusion_volume`` (Fuller). Optional: ``antoine``
        ``[A, B, C]`` for log10(p/Pa) (else Clausius-Clapeyron), ``watson_exponent``,
        ``T_range`` ``[T_min, T_max]``, ``source``. Unknown keys are an error.
        """
        allowed = {
            "name", "molar_mass", "T_boil", "T_crit", "latent_heat", "T_latent_ref", "density",
            "cp_liquid", "cp_vapour", "diffusion_volume", "antoine", "watson_exponent",
            "T_range", "source",
        }  # fmt: skip
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise ValueError(f"unknown fuel field(s) {unknown}; allowed: {sorted(allowed)}")
        required = ["name", "molar_mass", "T_boil", "T_crit", "latent_heat", "density"]
        required += ["cp_liquid", "cp_vapour", "diffusion_volume"]
        missing = [key for key in required if key not in raw]
        if missing:
            raise ValueError(f"fuel is missing field(s) {missing}")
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
            antoine=None if antoine is None else _numbers(antoine, "antoine", 3),  # type: ignore[arg-type]
            watson_exponent=_numbers(raw.get("watson_exponent", 0.38), "watson_exponent", 1)[0],
            T_range=_numbers(raw.get("T_range", (0.0, 1.0e4)), "T_range", 2),  # type: ignore[arg-type]
            source=str(raw.get("source", "user")),
        )

    def to_dict(self) -> dict:
        """Plain-number form accepted by :meth:`from_dict`."""
        raw = asdict(self)
        raw["latent_heat"] = raw.pop("latent_heat_ref")
        if raw["antoine"] is None:
            del raw["antoine"]
        return raw


@dataclass(frozen=True)
class Carrier:
    """Carrier gas of the film: molar mass (kg mol-1), cp (J kg-1 K-1), Sutherland constants
    (Pa s, K, K), Prandtl number and Fuller diffusion volume."""

    molar_mass: float = 28.9647e-3
    cp: float = 1005.0
    mu_ref: float = 1.716e-5
    T_mu_ref: float = 273.15
    sutherland: float = 110.4
    prandtl: float = 0.71
    diffusion_volume: float = 19.7

    @property
    def params(self) -> np.ndarray:
        """The float64 array the kernels take (slots ``C_W``, ``C_CP``, ...)."""
        return np.array(
            [
                self.molar_mass,
                self.cp,
                self.mu_ref,
                self.T_mu_ref,
                self.sutherland,
                self.prandtl,
                self.diffusion_volume,
                self.prandtl ** (1.0 / 3.0),
                self.diffusion_volume ** (1.0 / 3.0),
            ]
        )

    @classmethod
    def from_gas_constant(cls, R_c: float, cv_c: float, **kwargs) -> Carrier:
        """From the gas model's ``R_c``, ``cv_c`` (J kg-1 K-1, see ``Mixture``)."""
        return cls(molar_mass=R_UNIVERSAL / R_c, cp=cv_c + R_c, **kwargs)


AIR = Carrier()
"""Dry air (molar mass 28.9647 g mol-1, cp 1005 J kg-1 K-1, Pr 0.71)."""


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
def binary_diffusivity(T: float, p: float, fuel: np.ndarray, carrier: np.ndarray) -> float:
    """D_vc(T, p) (m2 s-1), Fuller, Schettler & Giddings (1966), T in K, p in Pa."""
    M_vc = 2.0e3 / (1.0 / fuel[W_V] + 1.0 / carrier[C_W])  # g mol-1 from kg mol-1
    s = fuel[CBRT_DIFF_VOLUME] + carrier[C_CBRT_DIFF_VOLUME]  # V_v^(1/3) + V_c^(1/3)
    T_175 = T * math.sqrt(T * math.sqrt(T))  # T^1.75 without a pow call
    return 1.43e-2 * T_175 / (p * math.sqrt(M_vc) * s * s)


@kernel
def film_density_diffusivity(T: float, Y: float, fuel: np.ndarray, carrier: np.ndarray) -> float:
    """``rho D`` (kg m-1 s-1) of the vapour-carrier film at ``T`` (K) and vapour mass fraction
    ``Y``: the ideal-gas density ``p / (R T ((1 - Y)/W_c + Y/W_v))`` times the Fuller
    diffusivity ``binary_diffusivity(T, p)``. The pressure cancels:
    ``rho D = 1.43e-2 T^0.75 / (R sqrt(M_vc) s^2 ((1 - Y)/W_c + Y/W_v))`` (``s`` the sum of
    the cube roots of the diffusion volumes), one division per evaluation."""
    M_vc = 2.0e3 / (1.0 / fuel[W_V] + 1.0 / carrier[C_W])  # g mol-1 from kg mol-1
    s = fuel[CBRT_DIFF_VOLUME] + carrier[C_CBRT_DIFF_VOLUME]
    coefficient = 1.43e-2 / (R_UNIVERSAL * math.sqrt(M_vc) * s * s)
    inv_W = (1.0 - Y) * (1.0 / carrier[C_W]) + Y * (1.0 / fuel[W_V])
    return coefficient * math.sqrt(T * math.sqrt(T)) / inv_W


@kernel
def carrier_viscosity(T: float, carrier: np.ndarray) -> float:
    """mu(T) (Pa s), Sutherland's law."""
    T0 = carrier[C_T_MU]
    S = carrier[C_SUTH]
    coefficient = carrier[C_MU_REF] * (T0 + S) / (T0 * math.sqrt(T0))  # mu_ref (T0+S)/T0^1.5
    return coefficient * T * math.sqrt(T) / (T + S)


@kernel
def film_conductivity(mu: float, cp: float, carrier: np.ndarray) -> float:
    """k = mu cp / Pr (W m-1 K-1)."""
    return mu * cp / carrier[C_PR]


# ---------------------------------------------------------------- the library

_ALKANE_SOURCE = (
    "DIPPR-105 density and cp (Perry's 8th ed. Tables 2-32, 2-153), Antoine (NIST WebBook), "
    "L(T_boil) Majer & Svoboda 1985"
)

FUELS: dict[str, Fuel] = {
    "n-heptane": Fuel(
        name="n-heptane",
        molar_mass=100.204e-3,
        T_boil=371.58,
        T_crit=540.2,
        latent_heat_ref=31.77e3 / 100.204e-3,
        T_latent_ref=371.58,
        density=(61.38396836, 0.26211, 540.2, 0.28141),
        cp_liquid=(3182.909, -15.41528, 0.06558109, -1.026644e-4, 6.8933e-8),
        cp_vapour=2115.0,
        diffusion_volume=7 * 15.9 + 16 * 2.31,
        antoine=(4.02832 + 5.0, 1268.636, -56.199),  # Carruth & Kobayashi 1973, 299-372 K
        T_range=(182.6, 520.0),
        source=_ALKANE_SOURCE,
    ),
    "n-decane": Fuel(
        name="n-decane",
        molar_mass=142.285e-3,
        T_boil=447.30,
        T_crit=617.7,
        latent_heat_ref=38.75e3 / 142.285e-3,
        T_latent_ref=447.30,
        density=(60.94208835, 0.25745, 617.7, 0.28912),
        cp_liquid=(1958.18252, -1.39094072, 7.54612222e-3),
        cp_vapour=2105.0,
        diffusion_volume=10 * 15.9 + 22 * 2.31,
        antoine=(4.07857 + 5.0, 1501.268, -78.67),  # Williamham et al. 1945, 368-448 K
        T_range=(243.5, 600.0),
        source=_ALKANE_SOURCE,
    ),
    "n-dodecane": Fuel(
        name="n-dodecane",
        molar_mass=170.338e-3,
        T_boil=489.47,
        T_crit=658.0,
        latent_heat_ref=43.64e3 / 170.338e-3,
        T_latent_ref=489.47,
        density=(60.53982858, 0.25511, 658.0, 0.29368),
        cp_liquid=(2983.53861, -8.03520060, 1.82079160e-2),
        cp_vapour=2093.0,
        diffusion_volume=12 * 15.9 + 26 * 2.31,
        antoine=(4.10549 + 5.0, 1625.928, -92.839),  # Williamham et al. 1945, 400-490 K
        T_range=(263.6, 640.0),
        source=_ALKANE_SOURCE,
    ),
    "water": Fuel(
        name="water",
        molar_mass=18.015e-3,
        T_boil=373.124,
        T_crit=647.096,
        latent_heat_ref=40.65e3 / 18.015e-3,
        T_latent_ref=373.124,
        density=(98.343885, 0.30542, 647.13, 0.081),
        cp_liquid=(15341.1046, -116.019983, 0.451013045, -7.83569248e-4, 5.20127671e-7),
        cp_vapour=1901.0,
        diffusion_volume=13.1,
        # Antoine 8.07131, 1730.63, 233.426 (mmHg, deg C; 1-100 deg C), Lange's Handbook
        antoine=(8.07131 + math.log10(101325.0 / 760.0), 1730.63, 233.426 - 273.15),
        T_range=(273.16, 373.15),
        source="DIPPR-105/100 (Perry's 8th ed.), Antoine (Lange's Handbook), L(T_boil) CRC",
    ),
}
"""The fuel library by case-file name."""


def get_fuel(spec: str | Mapping) -> Fuel:
    """A library fuel by name, or a custom fuel from a table of plain numbers."""
    if isinstance(spec, str):
        try:
            return FUELS[spec]
        except KeyError:
            raise ValueError(f"unknown fuel '{spec}'; known: {sorted(FUELS)}") from None
    return Fuel.from_dict(spec)
