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
