"""The air: the gas constant, the default carrier gas and the carrier's film parameters.

``R_UNIVERSAL``, ``AIR_MOLAR_MASS`` and ``AIR_CP`` are the one definition of these numbers
for the gas model (``gas.thermo.Mixture``), the case schema (``case.schema.AIR``) and the
film rules (``materials.film``). A :class:`Carrier` is the carrier gas as the film kernels
see it: its :attr:`Carrier.params` float64 array, whose slots are named by the ``C_*``
constants. This module imports no kernel, so that the case schema can use it without numba.

Carrier viscosity and conductivity follow Sutherland's law (``materials.film``) with the
constants of dry air from White, *Viscous Fluid Flow*, 3rd ed., Tables 1-2 and 1-3; the
Fuller diffusion volume of air is 19.7 (Poling, Prausnitz & O'Connell, *The Properties of
Gases and Liquids*, 5th ed., Table 11-1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

R_UNIVERSAL = 8.314462618
"""Molar gas constant (J mol-1 K-1), CODATA 2018 (exact)."""

AIR_MOLAR_MASS = 0.0289647
"""Molar mass of dry air (kg mol-1), the default carrier gas."""
AIR_CP = 1004.5
"""Heat capacity at constant pressure of dry air (J kg-1 K-1), the default carrier gas."""

# slots of Carrier.params
C_W, C_CP, C_MU_REF, C_T_MU, C_SUTH, C_DIFF_VOLUME = 0, 1, 2, 3, 4, 5
C_K_REF, C_T_K, C_SUTH_K = 6, 7, 8  # Sutherland's law of the conductivity
C_CBRT_DIFF_VOLUME = 9  # derived: V_c^(1/3)
N_CARRIER_PARAMS = 10


@dataclass(frozen=True)
class Carrier:
    """Carrier gas of the film: molar mass (kg mol-1), cp (J kg-1 K-1), Sutherland constants
    of the viscosity (Pa s, K, K) and of the conductivity (W m-1 K-1, K, K), and Fuller
    diffusion volume (defaults: dry air, White Tables 1-2 and 1-3)."""

    molar_mass: float = AIR_MOLAR_MASS
    cp: float = AIR_CP
    mu_ref: float = 1.716e-5
    T_mu_ref: float = 273.15
    sutherland: float = 110.4
    diffusion_volume: float = 19.7
    k_ref: float = 0.0241
    T_k_ref: float = 273.15
    sutherland_k: float = 194.0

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
                self.diffusion_volume,
                self.k_ref,
                self.T_k_ref,
                self.sutherland_k,
                self.diffusion_volume ** (1.0 / 3.0),
            ]
        )

    @classmethod
    def from_gas_constant(cls, R_c: float, cv_c: float, **kwargs) -> Carrier:
        """From the gas model's ``R_c``, ``cv_c`` (J kg-1 K-1, see ``Mixture``)."""
        return cls(molar_mass=R_UNIVERSAL / R_c, cp=cv_c + R_c, **kwargs)


AIR = Carrier()
"""Dry air (``AIR_MOLAR_MASS``, ``AIR_CP``; Pr = mu cp / k = 0.71 at 300 K)."""
