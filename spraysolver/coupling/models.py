"""The coupling registries: interpolation gas -> parcels, deposition parcels -> gas, operator
splitting, and the unit of the deposition bandwidth.

Codes are today's (``interpolation.INTERPOLATIONS``, ``deposition.DEPOSITIONS``); see
``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from spraysolver.registry import Model, Param, Registry

INTERPOLATION_CELL, INTERPOLATION_LINEAR = 0, 1
INTERPOLATION = Registry(
    "interpolation",
    (
        Model("cell", INTERPOLATION_CELL, "the value of the cell holding the parcel"),
        Model("linear", INTERPOLATION_LINEAR, "bilinear between the nearest cell centres"),
    ),
)

DEPOSITION_NEAREST, DEPOSITION_LINEAR, DEPOSITION_QUADRATIC, DEPOSITION_EPANECHNIKOV = 0, 1, 2, 3
DEPOSITION = Registry(
    "deposition",
    (
        Model("nearest", DEPOSITION_NEAREST, "all of a parcel's source into its cell"),
        Model("linear", DEPOSITION_LINEAR, "cloud-in-cell (tent) weights"),
        Model("quadratic", DEPOSITION_QUADRATIC, "triangular-shaped-cloud weights"),
        Model(
            "epanechnikov",
            DEPOSITION_EPANECHNIKOV,
            "Epanechnikov kernel of half-width bandwidth",
            params=(
                Param("bandwidth", "", 2.0, "Epanechnikov half-width, in bandwidth_unit", gt=0.0),
            ),
        ),
    ),
)

SPLITTING_STRANG, SPLITTING_LIE = 0, 1
SPLITTING = Registry(
    "splitting",
    (
        Model("strang", SPLITTING_STRANG, "gas half step, parcels, gas half step (2nd order)"),
        Model("lie", SPLITTING_LIE, "gas step, then parcels (1st order)"),
    ),
)

BANDWIDTH_CELLS, BANDWIDTH_METRES = 0, 1
BANDWIDTH_UNIT = Registry(
    "bandwidth unit",
    (
        Model("cells", BANDWIDTH_CELLS, "cell widths: the kernel shrinks under refinement"),
        Model("m", BANDWIDTH_METRES, "metres: the kernel is fixed under refinement"),
    ),
)
