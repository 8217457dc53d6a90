"""The gas-scheme registries: numerical fluxes, reconstructions, integrators, transport,
boundary kinds; and the universal gas constant the case rules need.

Codes are today's (``riemann.FLUXES``, ``reconstruction.LIMITERS``, ``transport.TRANSPORT``,
``deposition.BOUNDARY_CODES``); see ``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from spraysolver.registry import Model, Registry

R_UNIVERSAL = 8.314462618
"""Molar gas constant (J mol-1 K-1), CODATA 2018 (exact)."""

FLUX_HLLC, FLUX_RUSANOV = 0, 1
FLUX = Registry(
    "flux",
    (
        Model("hllc", FLUX_HLLC, "HLLC approximate Riemann solver (Toro 2009, ch. 10)"),
        Model("rusanov", FLUX_RUSANOV, "Rusanov (local Lax-Friedrichs) flux"),
    ),
)

RECONSTRUCTION_FIRST_ORDER, RECONSTRUCTION_MINMOD, RECONSTRUCTION_VAN_LEER, RECONSTRUCTION_MC = (
    0, 1, 2, 3,
)  # fmt: skip
RECONSTRUCTION = Registry(
    "reconstruction",
    (
        Model("first-order", RECONSTRUCTION_FIRST_ORDER, "piecewise constant (Godunov)"),
        Model("minmod", RECONSTRUCTION_MINMOD, "MUSCL with the minmod limiter"),
        Model("van-leer", RECONSTRUCTION_VAN_LEER, "MUSCL with van Leer's limiter"),
        Model("mc", RECONSTRUCTION_MC, "MUSCL with the monotonised-central limiter"),
    ),
)

INTEGRATOR_SSP_RK2, INTEGRATOR_SSP_RK3 = 0, 1
INTEGRATOR = Registry(
    "integrator",
    (
        Model("ssp-rk2", INTEGRATOR_SSP_RK2, "two-stage SSP Runge-Kutta (Shu & Osher 1988)"),
        Model("ssp-rk3", INTEGRATOR_SSP_RK3, "three-stage SSP Runge-Kutta (Shu & Osher 1988)"),
    ),
)

TRANSPORT_INVISCID, TRANSPORT_LAMINAR = 0, 1
TRANSPORT = Registry(
    "transport",
    (
        Model("inviscid", TRANSPORT_INVISCID, "Euler equations"),
        Model("laminar", TRANSPORT_LAMINAR, "viscous stresses, heat conduction, vapour diffusion"),
    ),
)

SIDE_PERIODIC, SIDE_WALL, SIDE_OUTFLOW, SIDE_INFLOW = 0, 1, 2, 3
BOUNDARY = Registry(
    "boundary",
    (
        Model("periodic", SIDE_PERIODIC, "the opposite side's cells continue the domain"),
        Model("wall", SIDE_WALL, "slip wall: mirrored normal velocity"),
        Model("outflow", SIDE_OUTFLOW, "zero-gradient extrapolation"),
        Model("inflow", SIDE_INFLOW, "a fixed state given in the case"),
    ),
)
