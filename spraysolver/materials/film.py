"""Film rules: the transport properties of the vapour-carrier film around a droplet.

The droplet models (``spray.droplet``) and the laminar gas transport (``gas.transport``)
take their viscosity, conductivity, heat capacity and ``rho D`` from ``film_properties``, so
both phases use the same mixture rules. Every property is a ``@kernel`` of ``(T, [Y,]
fuel params, carrier params)``, the arrays of ``materials.fuels.Fuel.params`` and
``materials.air.Carrier.params`` or their tuples (``as_tuples``, what a vectorised loop
passes).

Correlations (T in K, SI results):

* binary diffusivity of the vapour in the carrier, Fuller, Schettler & Giddings (1966)
  (Poling et al., eq. 11-4.4): ``D = 1.43e-7 T^1.75 / (p/1e5 sqrt(M_vc) (V_v^(1/3) +
  V_c^(1/3))^2)`` m2 s-1 with ``M_vc = 2 / (1/M_v + 1/M_c)`` in g mol-1 and the atomic
  diffusion volumes ``V`` (C 15.9, H 2.31, H2O 13.1, air 19.7); about 5 % accuracy.
* carrier viscosity and conductivity, Sutherland's law ``mu = mu_ref (T/T_ref)^1.5
  (T_ref + S)/(T + S)`` (air: 1.716e-5 Pa s, 273.15 K, S = 110.4 K) and the same form for
  ``k`` (air: 0.0241 W m-1 K-1, 273.15 K, S = 194 K); White, *Viscous Fluid Flow*, 3rd ed.,
  Tables 1-2 and 1-3 (2 % over 160-1000 K for mu, 170-850 K for k).
* film mixture (``film_properties``), at the vapour mole fraction
  ``x_v = (Y/W_v) / ((1 - Y)/W_c + Y/W_v)``: viscosity by Wilke's rule (Poling et al.,
  eqs. 9-5.13/14) ``mu = sum_i x_i mu_i / sum_j x_j Phi_ij``,
  ``Phi_ij = (1 + (mu_i/mu_j)^(1/2) (W_j/W_i)^(1/4))^2 / (8 (1 + W_i/W_j))^(1/2)``;
  conductivity by the Wassiljewa equation with the Mason-Saxena coefficients
  ``A_ij = Phi_ij`` (Poling et al., eqs. 10-6.1 and 10-6.4 with epsilon = 1):
  ``k = sum_i x_i k_i / sum_j x_j A_ij``; heat capacity mass-weighted
  ``cp = (1 - Y) cp_c + Y cp_v(T)``; ``rho D`` as below. The Prandtl, Schmidt and Lewis
  numbers of the droplet models follow from these (no fixed Prandtl number).

The kernels are written for the vectorised droplet loop (``spray.droplet.droplet_pass``):
``exp``, ``log`` and powers come from ``spraysolver.vecmath``, and a division by a
combination of constants is written as a product with its reciprocal (computed once,
outside the parcel loop, by LLVM), since a division costs several multiplications.
"""

from __future__ import annotations

import math

import numpy as np

from spraysolver.jit import kernel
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
    N_CARRIER_PARAMS,
    R_UNIVERSAL,
)
from spraysolver.materials.fuels import (
    CBRT_DIFF_VOLUME,
    N_FUEL_PARAMS,
    W_V,
    vapour_heat_capacity,
    vapour_transport,
)


@kernel(inline="always")
def as_tuples(fuel, carrier):
    """``(fuel, carrier)`` params arrays as tuples of numbers, for the kernels a vectorised
    loop calls (``spray.droplet.droplet_step``, the laminar face flux of ``gas.transport``).

    numba updates the reference count of an array (atomic instructions, which also stall the
    out-of-order pipeline) wherever it passes one to a function, inlined or not, and cannot
    prove most of these updates redundant; in a loop they also keep LLVM from vectorising it
    (the laminar face loop runs scalar with arrays, at 6-13x the inviscid cost). A
    tuple of numbers has no reference count, and the ``materials.fuels`` and
    ``materials.film`` kernels index either. The elements are read with literal indices (so
    that they are plain loads; ``numba.np.unsafe.ndarray.to_fixed_tuple`` copies through the
    stack and was slower); a new params slot needs one more element here.
    """
    if len(fuel) != N_FUEL_PARAMS or len(carrier) != N_CARRIER_PARAMS:
        raise ValueError("expected Fuel.params and Carrier.params")
    f, c = fuel, carrier
    return (
        (
            f[0],
            f[1],
            f[2],
            f[3],
            f[4],
            f[5],
            f[6],
            f[7],
            f[8],
            f[9],
            f[10],
            f[11],
            f[12],
            f[13],
            f[14],
            f[15],
            f[16],
            f[17],
            f[18],
            f[19],
            f[20],
            f[21],
            f[22],
            f[23],
            f[24],
            f[25],
            f[26],
            f[27],
            f[28],
            f[29],
            f[30],
            f[31],
            f[32],
            f[33],
            f[34],
            f[35],
            f[36],
        ),
        (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]),
    )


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
def carrier_conductivity(T: float, carrier: np.ndarray) -> float:
    """k(T) (W m-1 K-1), Sutherland's law for the conductivity."""
    T0 = carrier[C_T_K]
    S = carrier[C_SUTH_K]
    coefficient = carrier[C_K_REF] * (T0 + S) / (T0 * math.sqrt(T0))
    return coefficient * T * math.sqrt(T) / (T + S)


@kernel
def film_properties(T: float, Y: float, fuel: np.ndarray, carrier: np.ndarray):
    """``(mu, k, cp, cp_v, rho D)`` of the vapour-carrier film at ``T`` (K) and vapour mass
    fraction ``Y``: Wilke viscosity (Pa s), Wassiljewa/Mason-Saxena conductivity
    (W m-1 K-1), mass-weighted heat capacity and the vapour's ``cp_v(T)`` (J kg-1 K-1), and
    ``film_density_diffusivity`` (kg m-1 s-1); see the module docstring."""
    mu_v, k_v = vapour_transport(T, fuel)
    mu_c = carrier_viscosity(T, carrier)
    k_c = carrier_conductivity(T, carrier)
    W_v = fuel[W_V]
    W_c = carrier[C_W]
    n_v = Y * (1.0 / W_v)  # moles per kg of mixture
    n_c = (1.0 - Y) * (1.0 / W_c)
    inv_n = 1.0 / (n_v + n_c)
    x_v = n_v * inv_n
    x_c = n_c * inv_n
    # Wilke: Phi_vc, and Phi_cv = Phi_vc (mu_c / mu_v) (W_v / W_c)
    r = math.sqrt(mu_v / mu_c) * math.sqrt(math.sqrt(W_c / W_v))
    phi_vc = (1.0 + r) * (1.0 + r) / math.sqrt(8.0 * (1.0 + W_v / W_c))
    phi_cv = phi_vc * (mu_c / mu_v) * (W_v / W_c)
    w_v = x_v / (x_v + x_c * phi_vc)
    w_c = x_c / (x_c + x_v * phi_cv)
    cp_v = vapour_heat_capacity(T, fuel)
    cp = (1.0 - Y) * carrier[C_CP] + Y * cp_v
    rho_D = film_density_diffusivity(T, Y, fuel, carrier)
    return w_v * mu_v + w_c * mu_c, w_v * k_v + w_c * k_c, cp, cp_v, rho_D
