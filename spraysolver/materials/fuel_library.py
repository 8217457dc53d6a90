"""The fuel library's data: plain numbers, readable without numba (``spray.models.FUEL``
lists the names; ``materials.fuels.FUELS`` builds the validated ``Fuel`` objects from them).

Correlations and units are those of ``spraysolver.materials.fuels``.
"""

from __future__ import annotations

import math
from typing import Any

_ALKANE_SOURCE = (
    "DIPPR-105 density and cp (Perry's 8th ed. Tables 2-32, 2-153), Antoine (NIST WebBook), "
    "L(T_boil) Majer & Svoboda 1985, vapour DIPPR-102/107 (Perry's Tables 2-312, 2-314, 2-156)"
)

LIBRARY: dict[str, dict[str, Any]] = {
    "n-heptane": {
        "name": "n-heptane",
        "molar_mass": 100.204e-3,
        "T_boil": 371.58,
        "T_crit": 540.2,
        "latent_heat_ref": 31.77e3 / 100.204e-3,
        "T_latent_ref": 371.58,
        "density": (61.38396836, 0.26211, 540.2, 0.28141),
        "cp_liquid": (3182.909, -15.41528, 0.06558109, -1.026644e-4, 6.8933e-8),
        "cp_vapour": 2115.0,
        "diffusion_volume": 7 * 15.9 + 16 * 2.31,
        "vapour_viscosity": (6.672e-8, 0.82837, 85.752, 0.0),  # 182.57-1000 K
        "vapour_conductivity": (-0.070028, 0.38068, -7049.9, -2.4005e6),  # 339.15-1000 K
        "cp_vapour_film": (1.2015e5, 4.001e5, 1676.6, 2.74e5, 756.4),
        "antoine": (4.02832 + 5.0, 1268.636, -56.199),  # Carruth & Kobayashi 1973, 299-372 K
        "T_range": (182.6, 520.0),
        "source": _ALKANE_SOURCE,
    },
    "n-decane": {
        "name": "n-decane",
        "molar_mass": 142.285e-3,
        "T_boil": 447.30,
        "T_crit": 617.7,
        "latent_heat_ref": 38.75e3 / 142.285e-3,
        "T_latent_ref": 447.30,
        "density": (60.94208835, 0.25745, 617.7, 0.28912),
        "cp_liquid": (1958.18252, -1.39094072, 7.54612222e-3),
        "cp_vapour": 2105.0,
        "diffusion_volume": 10 * 15.9 + 22 * 2.31,
        "vapour_viscosity": (2.64e-8, 0.9487, 71.0, 0.0),  # 243.51-1000 K
        "vapour_conductivity": (-668.4, 0.9323, -4.071e9, 0.0),  # 447.27-1000 K
        "cp_vapour_film": (1.672e5, 5.353e5, 1614.1, 3.782e5, 742.0),
        "antoine": (4.07857 + 5.0, 1501.268, -78.67),  # Williamham et al. 1945, 368-448 K
        "T_range": (243.5, 600.0),
        "source": _ALKANE_SOURCE,
    },
    "n-dodecane": {
        "name": "n-dodecane",
        "molar_mass": 170.338e-3,
        "T_boil": 489.47,
        "T_crit": 658.0,
        "latent_heat_ref": 43.64e3 / 170.338e-3,
        "T_latent_ref": 489.47,
        "density": (60.53982858, 0.25511, 658.0, 0.29368),
        "cp_liquid": (2983.53861, -8.03520060, 1.82079160e-2),
        "cp_vapour": 2093.0,
        "diffusion_volume": 12 * 15.9 + 26 * 2.31,
        "vapour_viscosity": (6.344e-8, 0.8287, 219.5, 0.0),  # 263.57-1000 K
        "vapour_conductivity": (5.719e-6, 1.4699, 579.4, 0.0),  # 489.47-1000 K
        "cp_vapour_film": (2.1295e5, 6.633e5, 1715.5, 4.5161e5, 777.5),
        "antoine": (4.10549 + 5.0, 1625.928, -92.839),  # Williamham et al. 1945, 400-490 K
        "T_range": (263.6, 640.0),
        "source": _ALKANE_SOURCE,
    },
    "water": {
        "name": "water",
        "molar_mass": 18.015e-3,
        "T_boil": 373.124,
        "T_crit": 647.096,
        "latent_heat_ref": 40.65e3 / 18.015e-3,
        "T_latent_ref": 373.124,
        "density": (98.343885, 0.30542, 647.13, 0.081),
        "cp_liquid": (15341.1046, -116.019983, 0.451013045, -7.83569248e-4, 5.20127671e-7),
        "cp_vapour": 1901.0,
        "diffusion_volume": 13.1,
        "vapour_viscosity": (1.7096e-8, 1.1146, 0.0, 0.0),  # 273.16-1073.15 K
        "vapour_conductivity": (6.2041e-6, 1.3973, 0.0, 0.0),  # 273.16-1073.15 K
        "cp_vapour_film": (3.3363e4, 2.679e4, 2610.5, 8.896e3, 1169.0),
        # Antoine 8.07131, 1730.63, 233.426 (mmHg, deg C; 1-100 deg C), Lange's Handbook
        "antoine": (8.07131 + math.log10(101325.0 / 760.0), 1730.63, 233.426 - 273.15),
        "T_range": (273.16, 373.15),
        "source": (
            "DIPPR-105/100/102/107 (Perry's 8th ed.), Antoine (Lange's Handbook), L(T_boil) CRC"
        ),
    },
}
"""The fuel library: case-file name -> the keyword arguments of ``materials.fuels.Fuel``."""
