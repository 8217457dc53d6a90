"""The droplet-model registries: drag laws, heat transfer, evaporation, parcel walls.

Codes are the constants the droplet kernels branch on (``spray.droplet``); see
``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from spraysolver.registry import Model, Param, Registry

DRAG_NONE, DRAG_STOKES, DRAG_SCHILLER_NAUMANN = 0, 1, 2
DRAG = Registry(
    "drag",
    (
        Model("none", DRAG_NONE, "no drag: the droplet keeps its velocity"),
        Model("stokes", DRAG_STOKES, "Stokes drag, C_D = 24/Re"),
        Model(
            "schiller-naumann",
            DRAG_SCHILLER_NAUMANN,
            "Schiller-Naumann, C_D = 24/Re (1 + 0.15 Re^0.687) for Re < 1000, 0.44 above",
        ),
    ),
)

HEAT_NONE, HEAT_RANZ_MARSHALL = 0, 1
HEAT = Registry(
    "heat",
    (
        Model("none", HEAT_NONE, "no heat transfer"),
        Model("ranz-marshall", HEAT_RANZ_MARSHALL, "Ranz-Marshall, Nu = 2 + 0.552 Re^1/2 Pr^1/3"),
    ),
)

EVAP_NONE, EVAP_D2_LAW, EVAP_SPALDING, EVAP_ABRAMZON_SIRIGNANO = 0, 1, 2, 3
EVAPORATION = Registry(
    "evaporation",
    (
        Model("none", EVAP_NONE, "no evaporation"),
        Model(
            "d2-law",
            EVAP_D2_LAW,
            "d2-law, d(d^2)/dt = -K",
            params=(
                Param("d2_rate", "m2 s-1", None, "d2-law constant K of d(d^2)/dt = -K", gt=0.0),
            ),
        ),
        Model(
            "spalding",
            EVAP_SPALDING,
            "Spalding film model, Sh = 2 + 0.552 Re^1/2 Sc^1/3",
            flags=frozenset({"film"}),
        ),
        Model(
            "abramzon-sirignano",
            EVAP_ABRAMZON_SIRIGNANO,
            "Abramzon-Sirignano film model with blowing-corrected film thicknesses",
            flags=frozenset({"film"}),
        ),
    ),
)

WALL_REFLECT, WALL_STICK = 1, 2
WALL = Registry(
    "parcel wall",
    (
        Model("reflect", WALL_REFLECT, "parcels bounce off a gas wall elastically"),
        Model("stick", WALL_STICK, "parcels stop at a gas wall and stay there"),
    ),
)

INJECTOR_CONE, INJECTOR_POINT, INJECTOR_VOLUME = 0, 1, 2
INJECTOR = Registry(
    "injector",
    (
        Model("cone", INJECTOR_CONE, "a nozzle spreading directions within half_angle",
              impl="spraysolver.spray.injection:ConeInjector"),
        Model("point", INJECTOR_POINT, "a nozzle releasing along direction",
              impl="spraysolver.spray.injection:PointInjector"),
        Model("volume", INJECTOR_VOLUME, "release throughout a region",
              impl="spraysolver.spray.injection:VolumeInjector"),
    ),
)  # fmt: skip

SIZE = Registry(
    "size distribution",
    (
        Model("monodisperse", 0, "every droplet of diameter d",
              impl="spraysolver.spray.injection:Monodisperse"),
        Model("rosin-rammler", 1, "Rosin-Rammler mass distribution, truncated",
              impl="spraysolver.spray.injection:RosinRammler"),
        Model("log-normal", 2, "log-normal mass distribution, truncated",
              impl="spraysolver.spray.injection:LogNormal"),
    ),
)  # fmt: skip

PROFILE = Registry(
    "loading profile",
    (
        Model("uniform", 0, "the same loading across the region"),
        Model("fourier", 1, "a Fourier series about the mean loading",
              impl="spraysolver.spray.injection:FourierProfile"),
        Model("tabulated", 2, "piecewise linear through tabulated values",
              impl="spraysolver.spray.injection:TabulatedProfile"),
    ),
)  # fmt: skip

SAMPLING = Registry(
    "sampling",
    (
        Model("random", 0, "pseudo-random"),
        Model("stratified", 1, "one point per stratum"),
        Model("sobol", 2, "scrambled Sobol' sequence"),
        Model("lattice", 3, "a deterministic lattice"),
    ),
)

FUEL = Registry(
    "fuel",
    (
        Model("n-heptane", 0, "n-heptane from the fuel library"),
        Model("n-decane", 1, "n-decane from the fuel library"),
        Model("n-dodecane", 2, "n-dodecane from the fuel library"),
        Model("water", 3, "water from the fuel library"),
        Model("custom", 4, "a liquid given by its correlations in [spray.custom_fuel]"),
    ),
)

BYTES_PER_PARCEL = 7 * 8 + 4 + 1
"""State per parcel in the parcel store: 7 float64, 1 int32 and 1 int8 (``spray.parcels``)."""
