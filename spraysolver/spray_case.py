"""From a case's ``[spray]``, ``[parcels]`` and ``[coupling]`` tables to the run's objects.

The physics modules (``spraysolver.spray``, ``spraysolver.coupling``) know nothing of case
files; this module translates the validated tables into their constructors, and
``config._check_spray`` calls the same builders so that a refused value is reported as a
case-file error before anything runs.

Parcel numbers (docs/theory.md section 1): every cloud and every injector gets
``N(nx) = n_ref (nx / nx_ref)^(d + b)`` parcels (``spray.scaling.ScalingRule``). Random
streams: cloud ``k`` draws from ``cloud_stream(seed, k)`` and injector ``k`` from
``injector_stream(seed, k)`` (``spray.injection``), so adding an injector does not change
the parcels of the others.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from spraysolver.grid import Grid
from spraysolver.spray.droplet import resolve_models
from spraysolver.spray.fuels import FUELS, Carrier, Fuel, liquid_density
from spraysolver.spray.injection import (
    UNIFORM,
    FourierProfile,
    InitialCloud,
    Profile,
    SizeDistribution,
    TabulatedProfile,
    cloud_stream,
    injector_stream,
    size_distribution,
)
from spraysolver.spray.models import DROPLET_PARAMS, INJECTOR
from spraysolver.spray.parcels import boundary_codes, sides_from_gas
from spraysolver.spray.scaling import ScalingRule
from spraysolver.spray.spray import Spray

if TYPE_CHECKING:
    from spraysolver import config


def build_fuel(spray: config.Spray) -> Fuel:
    """The library fuel named by ``spray.fuel``, or ``spray.custom_fuel``."""
    if spray.fuel != "custom":
        return FUELS[spray.fuel]
    raw = spray.custom_fuel.model_dump(exclude_none=True)
    return Fuel.from_dict(raw)


def build_size(size: config.MonodisperseSize) -> SizeDistribution:
    """The size distribution of a ``size = {type = ...}`` table."""
    params = size.model_dump(exclude={"type"})
    return size_distribution(size.type, **params)


def build_profile(profile: config.UniformLoading) -> Profile:
    """The loading profile of a ``profile_x``/``profile_y`` table."""
    if profile.type == "fourier":
        return FourierProfile(1.0, tuple(profile.cos), tuple(profile.sin))
    if profile.type == "tabulated":
        return TabulatedProfile(profile.values)
    return UNIFORM


def scaling_rule(parcels: config.Parcels) -> ScalingRule:
    """The ``[parcels]`` rule as a ``ScalingRule``."""
    return ScalingRule(
        parcels.rule, parcels.exponent, parcels.order, parcels.n_ref, parcels.nx_ref
    )


def n_parcels_target(case: config.Case) -> float:
    """The exact (real) parcel number the rule asks for, summed over all sources."""
    if case.spray is None:
        return 0.0
    sources = len(case.spray.cloud) + len(case.spray.injector)
    return sources * scaling_rule(case.parcels).n_parcels(case.mesh.nx, case.mesh.dim)


def build_spray(case: config.Case, grid: Grid, carrier: Carrier, gas_kinds: dict) -> Spray:
    """The spray of a case (``case.spray`` must be set), initial clouds already sampled."""
    cfg = case.spray
    fuel = build_fuel(cfg)
    dim = case.mesh.dim
    n = scaling_rule(case.parcels).n_parcels(case.mesh.nx, dim)
    sampling = case.parcels.sampling
    injectors = []
    for k, inj in enumerate(cfg.injector):
        direction = (inj.direction[0], inj.direction[1] if dim == 2 else 0.0)
        if inj.type == "volume":
            x, y = _region(inj, grid)
            where = {
                "x_range": x, "y_range": y, "profile_x": build_profile(inj.profile_x),
                "profile_y": build_profile(inj.profile_y),
            }  # fmt: skip
        else:
            y_nozzle = inj.position[1] if dim == 2 else 0.5 * (grid.y0 + grid.y1)
            where = {"position": (inj.position[0], y_nozzle)}
            if inj.type == "cone":
                where["half_angle"] = inj.half_angle
        injectors.append(
            INJECTOR[inj.type].load()(
                direction=direction, speed=inj.speed,
                mass_flow_rate=inj.mass_flow_rate, start=inj.start, duration=inj.duration,
                size=build_size(inj.size), rho_l=fuel_density(fuel, inj.T), T=inj.T,
                n_parcels=n, rng=injector_stream(case.seed, k), sampling=sampling, dim=dim,
                **where,
            )  # fmt: skip
        )
    sides = boundary_codes(sides_from_gas(gas_kinds, cfg.walls), dim)
    codes = resolve_models(cfg.drag, cfg.heat, cfg.evaporation)
    given = {p.key: getattr(cfg, p.key) for p in DROPLET_PARAMS}
    params = {key: value for key, value in given.items() if value is not None}
    spray = Spray(fuel, carrier, codes, params, sides, injectors)
    for k, cloud in enumerate(cfg.cloud):
        x, y = _region(cloud, grid)
        volume = (x[1] - x[0]) * ((y[1] - y[0]) if dim == 2 else 1.0)
        rho_l = fuel_density(fuel, cloud.T)
        initial = InitialCloud(
            mass=cloud.loading * volume, size=build_size(cloud.size), rho_l=rho_l,
            x_range=x, y_range=y, dim=dim, profile_x=build_profile(cloud.profile_x),
            profile_y=build_profile(cloud.profile_y), u=cloud.u, v=cloud.v, T=cloud.T,
        )  # fmt: skip
        spray.add(initial.sample(n, cloud_stream(case.seed, k), sampling))
    return spray


def _region(source: config.Cloud | config.Injector, grid: Grid) -> tuple[tuple, tuple]:
    """The ``(x0, x1), (y0, y1)`` extent of a cloud or volume injector (default: the domain)."""
    x = tuple(source.x) if source.x is not None else (grid.x0, grid.x1)
    y = tuple(source.y) if source.y is not None else (grid.y0, grid.y1)
    return x, y


def fuel_density(fuel: Fuel, T: float) -> float:
    """Liquid density of ``fuel`` at ``T`` (kg m-3), in plain Python (no compilation)."""
    return float(liquid_density.py_func(T, fuel.params))
