"""The spray registries: droplet models (drag, heat transfer, evaporation), parcel walls,
injectors, size distributions, loading profiles, unit-cube samplers and the fuel library.

Codes are the constants the droplet kernels branch on (``spray.droplet``); the other
families are implemented by Python classes (``impl``) or are plain names. See
``spraysolver.registry``. This module imports no kernel.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from spraysolver.gas.models import SIDE_REFLECT, SIDE_STICK
from spraysolver.materials.fuel_library import LIBRARY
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
        Model(
            "ranz-marshall",
            HEAT_RANZ_MARSHALL,
            "Ranz-Marshall, Nu = 2 + 0.6 Re^1/2 Pr^1/3 (film Pr)",
        ),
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
            "Spalding film model, Sh = 2 + 0.6 Re^1/2 Sc^1/3, ln(1 + B_M), Raoult surface",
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

WALL_REFLECT, WALL_STICK = SIDE_REFLECT, SIDE_STICK
WALL = Registry(
    "parcel wall",
    (
        Model("reflect", WALL_REFLECT, "parcels bounce off a gas wall elastically"),
        Model("stick", WALL_STICK, "parcels stop at a gas wall and stay there"),
    ),
)


INJECTOR_POINT, INJECTOR_CONE, INJECTOR_VOLUME = 0, 1, 2
INJECTOR = Registry(
    "injector",
    (
        Model(
            "point",
            INJECTOR_POINT,
            "a nozzle: every parcel leaves along direction",
            impl="spraysolver.spray.injectors:PointInjector",
        ),
        Model(
            "cone",
            INJECTOR_CONE,
            "a nozzle with directions spread uniformly within half_angle",
            impl="spraysolver.spray.injectors:ConeInjector",
        ),
        Model(
            "volume",
            INJECTOR_VOLUME,
            "a distributed source over a region, with loading profiles",
            impl="spraysolver.spray.injectors:VolumeInjector",
        ),
    ),
)

_D_MIN = Param("d_min", "m", None, "smallest diameter", gt=0.0)
_D_MAX = Param("d_max", "m", None, "largest diameter", gt=0.0)
SIZE_MONODISPERSE, SIZE_ROSIN_RAMMLER, SIZE_LOG_NORMAL = 0, 1, 2
SIZE = Registry(
    "size distribution",
    (
        Model(
            "monodisperse",
            SIZE_MONODISPERSE,
            "every droplet has diameter d",
            params=(Param("d", "m", None, "droplet diameter", gt=0.0),),
            impl="spraysolver.spray.sizes:Monodisperse",
        ),
        Model(
            "rosin-rammler",
            SIZE_ROSIN_RAMMLER,
            "mass fraction above d is exp(-(d/X)^q), truncated (Lefebvre & McDonell 2017)",
            params=(
                Param("x_char", "m", None, "characteristic diameter X", gt=0.0),
                Param("q", "1", None, "spread exponent q", gt=0.0),
                _D_MIN,
                _D_MAX,
            ),
            impl="spraysolver.spray.sizes:RosinRammler",
        ),
        Model(
            "log-normal",
            SIZE_LOG_NORMAL,
            "ln d of the mass is normal (median ln d_mmd, deviation sigma), truncated",
            params=(
                Param("d_mmd", "m", None, "mass median diameter of the untruncated law", gt=0.0),
                Param("sigma", "1", None, "standard deviation of ln d", gt=0.0),
                _D_MIN,
                _D_MAX,
            ),
            impl="spraysolver.spray.sizes:LogNormal",
        ),
    ),
)
"""Size distributions of the mass (keyword arguments of ``impl`` = the Params' keys)."""

PROFILE_UNIFORM, PROFILE_FOURIER, PROFILE_TABULATED = 0, 1, 2
PROFILE = Registry(
    "loading profile",
    (
        Model(
            "uniform",
            PROFILE_UNIFORM,
            "the same loading everywhere",
            impl="spraysolver.spray.profiles:UniformProfile",
        ),
        Model(
            "fourier",
            PROFILE_FOURIER,
            "loading 1 + sum a_k cos(2 pi k xi) + b_k sin(2 pi k xi)",
            impl="spraysolver.spray.profiles:FourierProfile",
        ),
        Model(
            "tabulated",
            PROFILE_TABULATED,
            "piecewise-linear loading through equally spaced values",
            impl="spraysolver.spray.profiles:TabulatedProfile",
        ),
    ),
)

SAMPLING_RANDOM, SAMPLING_STRATIFIED, SAMPLING_SOBOL, SAMPLING_LATTICE = 0, 1, 2, 3
SAMPLING_LATIN_HYPERCUBE = 4
SAMPLING = Registry(
    "sampling",
    (
        Model("random", SAMPLING_RANDOM, "independent uniform points (Generator.random)"),
        Model(
            "stratified",
            SAMPLING_STRATIFIED,
            "one point in each of N equal-probability cells of the positions (x and y jointly "
            "in 2D), the other dimensions as a Latin hypercube",
        ),
        Model(
            "latin-hypercube",
            SAMPLING_LATIN_HYPERCUBE,
            "one point per stratum of each dimension separately (in 1D: stratified)",
        ),
        Model("sobol", SAMPLING_SOBOL, "Owen-scrambled Sobol' sequence (scipy.stats.qmc)"),
        Model("lattice", SAMPLING_LATTICE, "centred points and the R_k Kronecker sequence"),
    ),
)
"""Unit-cube samplers (``spray.sampling.UnitSampler``)."""

FUEL = Registry(
    "fuel",
    tuple(Model(name, code, data["source"]) for code, (name, data) in enumerate(LIBRARY.items())),
)
"""The fuel library by case-file name (``materials.fuels.FUELS`` holds the ``Fuel`` objects)."""

DROPLET_PARAMS: tuple[Param, ...] = DRAG.params() + HEAT.params() + EVAPORATION.params()
"""The droplet models' parameters: the slots, in this order, of the model-parameter array the
droplet kernels take (``droplet_parameters``). A model's coefficient is a ``Param`` of its
registry entry and its kernel reads it at ``droplet_slot(key)``."""


def droplet_slot(key: str) -> int:
    """The slot of parameter ``key`` in the droplet kernels' model-parameter array."""
    return [p.key for p in DROPLET_PARAMS].index(key)


def droplet_parameters(values: Mapping[str, float]) -> np.ndarray:
    """The model-parameter array (float64, slots of ``DROPLET_PARAMS``) from ``Param.key ->
    value``; a parameter not given takes its default, or 0 (read only by its own model, which
    the case schema requires it for)."""
    unknown = sorted(set(values) - {p.key for p in DROPLET_PARAMS})
    if unknown:
        raise ValueError(f"unknown droplet model parameter(s) {unknown}")
    out = np.zeros(max(len(DROPLET_PARAMS), 1))
    for k, param in enumerate(DROPLET_PARAMS):
        value = values.get(param.key, param.default)
        out[k] = 0.0 if value is None else float(value)
    return out

BYTES_PER_PARCEL = 7 * 8 + 4 + 1
"""State per parcel in the parcel store: 7 float64, 1 int32 and 1 int8 (``spray.parcels``)."""
