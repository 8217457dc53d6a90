"""The gas-model registries: numerical fluxes, reconstructions, Runge-Kutta integrators,
transport models and the boundary side kinds (the air is ``materials.air``).

Codes are the constants the finite-volume kernels branch on (``gas.riemann``,
``gas.reconstruction``, ``gas.transport``, ``gas.finite_volume``); see
``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from spraysolver.registry import Model, Registry

FLUX_HLLC, FLUX_RUSANOV = 0, 1
FLUX = Registry(
    "flux",
    (
        Model("hllc", FLUX_HLLC, "HLLC (Toro, Spruce & Speares 1994), Davis wave speeds"),
        Model("rusanov", FLUX_RUSANOV, "local Lax-Friedrichs (Rusanov 1961)"),
    ),
)

LIMITER_NONE, LIMITER_MINMOD, LIMITER_VAN_LEER, LIMITER_MC = 0, 1, 2, 3
RECONSTRUCTION = Registry(
    "reconstruction",
    (
        Model("first-order", LIMITER_NONE, "piecewise constant, s = 0 (Godunov's scheme)"),
        Model("minmod", LIMITER_MINMOD, "MUSCL with the minmod limiter (Roe 1986)"),
        Model("van-leer", LIMITER_VAN_LEER, "MUSCL with van Leer's harmonic limiter (1974)"),
        Model("mc", LIMITER_MC, "MUSCL with the monotonized-central limiter (van Leer 1977)"),
    ),
)

INTEGRATOR_SSP_RK2, INTEGRATOR_SSP_RK3 = 0, 1
INTEGRATOR = Registry(  # data: Shu-Osher stages (a_s, b_s), Gottlieb & Shu 1998
    "integrator",
    (
        Model(
            "ssp-rk2",
            INTEGRATOR_SSP_RK2,
            "SSP-RK2 (Heun), Shu-Osher a = (0, 1/2), b = (1, 1/2); CFL coefficient 1",
            data=((0.0, 1.0), (0.5, 0.5)),
        ),
        Model(
            "ssp-rk3",
            INTEGRATOR_SSP_RK3,
            "SSP-RK3, Shu-Osher a = (0, 3/4, 1/3), b = (1, 1/4, 2/3); CFL coefficient 1",
            data=((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0)),
        ),
    ),
)

TRANSPORT_INVISCID, TRANSPORT_LAMINAR = 0, 1
TRANSPORT = Registry(
    "transport",
    (
        Model("inviscid", TRANSPORT_INVISCID, "Euler equations: no diffusive flux"),
        Model(
            "laminar",
            TRANSPORT_LAMINAR,
            "Navier-Stokes stresses, Fourier conduction and Fick vapour diffusion",
        ),
    ),
)

SIDE_PERIODIC, SIDE_WALL, SIDE_OUTFLOW, SIDE_INFLOW, SIDE_REFLECT, SIDE_STICK = range(6)
BOUNDARY = Registry(
    "boundary",
    (
        Model(
            "periodic",
            SIDE_PERIODIC,
            "the domain repeats: gas ghosts copy the opposite end, parcels wrap",
            flags=frozenset({"gas", "parcel"}),
        ),
        Model(
            "wall",
            SIDE_WALL,
            "slip wall: ghosts mirror the interior with the normal velocity negated",
            flags=frozenset({"gas"}),
        ),
        Model(
            "outflow",
            SIDE_OUTFLOW,
            "transmissive: gas ghosts copy the last cell, parcels leave and are tallied",
            flags=frozenset({"gas", "parcel"}),
        ),
        Model("inflow", SIDE_INFLOW, "ghosts hold a fixed state", flags=frozenset({"gas"})),
        Model(
            "reflect",
            SIDE_REFLECT,
            "parcels bounce off the side elastically",
            flags=frozenset({"parcel"}),
        ),
        Model(
            "stick", SIDE_STICK, "parcels stop at the side and stay", flags=frozenset({"parcel"})
        ),
    ),
)
"""Side kinds, one set of codes for the gas ghosts (flag ``gas``), the parcels' boundary
handling (flag ``parcel``) and the deposition's folding (periodic or mirrored)."""
GAS_SIDES = tuple(m.name for m in BOUNDARY.with_flag("gas"))
"""The gas side kinds (a case's ``[boundary]`` types)."""
PARCEL_SIDES = tuple(m.name for m in BOUNDARY.with_flag("parcel"))
"""The parcel side kinds."""
SIDES = ("x_low", "x_high", "y_low", "y_high")
"""The sides in the order of every kernel's side-code array."""
