"""The coupling registries: gas -> parcel interpolation, parcel -> gas deposition, and the
operator splitting of the coupled step.

Codes are the constants the coupling kernels branch on (``coupling.interpolation``,
``coupling.deposition``); see ``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from spraysolver.registry import Model, Param, Registry

INTERP_CELL, INTERP_LINEAR = 0, 1
INTERPOLATION = Registry(
    "interpolation",
    (
        Model("cell", INTERP_CELL, "the value of the cell containing the parcel (first order)"),
        Model(
            "linear",
            INTERP_LINEAR,
            "bilinear between the four surrounding cell centres (CIC; Hockney & Eastwood 1988)",
        ),
    ),
)

DEPOSIT_NEAREST, DEPOSIT_LINEAR, DEPOSIT_QUADRATIC, DEPOSIT_EPANECHNIKOV = 0, 1, 2, 3
DEPOSITION = Registry(
    "deposition",
    (
        Model("nearest", DEPOSIT_NEAREST, "nearest grid point: all to the containing cell"),
        Model("linear", DEPOSIT_LINEAR, "cloud in cell: a box cloud of one cell, 2 cells/axis"),
        Model("quadratic", DEPOSIT_QUADRATIC, "triangular-shaped cloud, 3 cells per axis"),
        Model(
            "epanechnikov",
            DEPOSIT_EPANECHNIKOV,
            "compact Epanechnikov cloud 3/(4h) (1 - (u/h)^2) of half-width h (Epanechnikov 1969)",
            params=(
                Param(
                    "bandwidth",
                    "in bandwidth_unit",
                    2.0,
                    "half-width h of the Epanechnikov cloud",
                    gt=0.0,
                ),
            ),
        ),
    ),
)

SPLIT_STRANG, SPLIT_LIE = 0, 1
SPLITTING = Registry(
    "splitting",
    (
        Model(
            "strang",
            SPLIT_STRANG,
            "G(h/2) P(h) G(h/2), parcels at the midpoint of their path: second order (Strang 1968)",
        ),
        Model("lie", SPLIT_LIE, "G(h) P(h), parcels at their start: first order"),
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
