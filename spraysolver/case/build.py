"""From a validated case to the run's objects: grid, mixture, boundaries, gas, spray, coupler.

The physics modules (``spraysolver.gas``, ``spraysolver.spray``, ``spraysolver.coupling``)
know nothing of case files; this module translates the validated tables into their
constructors, building each object once (the fuel too) and handing them to the run
(``Simulation``) as one ``Built``. ``case.rules`` has already made the checks these
constructors would make, so a refused value is a case-file error before anything is built.

Parcel numbers (docs/theory.md section 1): every cloud and every injector gets
``N(nx) = n_ref (nx / nx_ref)^(d + b)`` parcels (``spray.scaling.ScalingRule``). Random
streams: cloud ``k`` draws from ``cloud_stream(seed, k)`` and injector ``k`` from
``injector_stream(seed, k)`` (``spray.sampling``), so adding an injector does not change
the parcels of the others.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from spraysolver.case import schema
from spraysolver.coupling.exchange import Coupler
from spraysolver.gas import initial
from spraysolver.gas.boundaries import BoundaryCondition
from spraysolver.gas.solver import Gas
from spraysolver.gas.thermo import Mixture
from spraysolver.grid import Grid
from spraysolver.materials.air import Carrier
from spraysolver.materials.fuels import FUELS, Fuel, liquid_density
from spraysolver.spray.droplet import resolve_models
from spraysolver.spray.injectors import InitialCloud
from spraysolver.spray.models import INJECTOR
from spraysolver.spray.parcels import boundary_codes, sides_from_gas
from spraysolver.spray.profiles import Profile, profile
from spraysolver.spray.sampling import cloud_stream, injector_stream
from spraysolver.spray.sizes import SizeDistribution, size_distribution
from spraysolver.spray.spray import Spray


@dataclass
class Built:
    """The objects of one case, each built once."""

    grid: Grid
    mixture: Mixture
    carrier: Carrier
    gas: Gas
    spray: Spray | None
    coupler: Coupler | None


def build(case: schema.Case) -> Built:
    """Every object of ``case``, the gas in its initial state and the initial clouds sampled."""
    mesh = case.mesh
    y = mesh.y if mesh.y is not None else [0.0, 1.0]
    grid = Grid(mesh.dim, mesh.nx, mesh.ny or 1, mesh.x[0], mesh.x[1], y[0], y[1])
    gas_cfg = case.gas
    if case.spray is not None:  # the vapour is the fuel's (same cp_v as the droplet model)
        fuel = build_fuel(case.spray)
    else:  # a passive vapour: n-heptane's transport properties, [gas.vapor]'s W and cp
        fuel = dataclasses.replace(
            FUELS["n-heptane"], molar_mass=gas_cfg.vapor.molar_mass, cp_vapour=gas_cfg.vapor.cp
        )
    vapor = (fuel.molar_mass, fuel.cp_vapour)
    mixture = Mixture.from_species(gas_cfg.carrier.molar_mass, gas_cfg.carrier.cp, *vapor)
    carrier = Carrier.from_gas_constant(mixture.R_c, mixture.cv_c)
    boundaries = build_boundaries(case.boundary, mixture)
    gas = Gas(
        grid,
        mixture,
        boundaries,
        flux=gas_cfg.flux,
        reconstruction=gas_cfg.reconstruction,
        integrator=case.time.integrator,
        transport=gas_cfg.transport,
        fuel=fuel.params,
        carrier=carrier.params,
    )
    initialise(gas, case.initial)
    spray = coupler = None
    if case.spray is not None:
        kinds = {side: bc.kind for side, bc in boundaries.items()}
        spray = build_spray(case, fuel, grid, carrier, kinds)
        c = case.coupling
        coupler = Coupler(
            gas,
            kinds,
            c.interpolation,
            c.deposition,
            c.bandwidth,
            c.bandwidth_unit,
            c.splitting,
            c.two_way,
        )
    return Built(grid, mixture, carrier, gas, spray, coupler)


def primitive_state(state: schema.State | schema.Side, mixture: Mixture) -> initial.PrimitiveState:
    """``(rho, u, v, p, Y)`` of a case-file state, converting ``T`` to ``p = rho R(Y) T``."""
    p = (
        state.p
        if state.p is not None
        else state.rho * mixture.gas_constant(state.Y_vapor) * state.T
    )
    return (state.rho, state.u, state.v, p, state.Y_vapor)


def build_boundaries(boundary: schema.Boundary, mixture: Mixture) -> dict[str, BoundaryCondition]:
    """The gas boundary condition of every side (an absent y side is periodic)."""
    sides = {}
    for name in ("x_low", "x_high", "y_low", "y_high"):
        side = getattr(boundary, name)
        if side is None:
            sides[name] = BoundaryCondition("periodic")
        elif side.type == "inflow":
            sides[name] = BoundaryCondition("inflow", primitive_state(side, mixture))
        else:
            sides[name] = BoundaryCondition(side.type)
    return sides


def initialise(
    gas: Gas, init: schema.Uniform | schema.Riemann | schema.DensityWave | schema.Sinusoid
) -> None:
    """Set the gas state to the case's ``[initial]`` condition."""
    U, grid, mix = gas.U, gas.grid, gas.mixture
    if isinstance(init, schema.Uniform):
        initial.uniform(U, grid, mix, primitive_state(init, mix))
    elif isinstance(init, schema.Riemann):
        left, right = primitive_state(init.left, mix), primitive_state(init.right, mix)
        initial.riemann(U, grid, mix, left, right, init.axis, init.position)
    elif isinstance(init, schema.DensityWave):
        state = primitive_state(init, mix)
        initial.density_wave(U, grid, mix, state, init.amplitude, tuple(init.wavenumber))
    elif isinstance(init, schema.Sinusoid):
        state = primitive_state(init, mix)
        wavenumber = tuple(init.wavenumber)
        initial.sinusoid(U, grid, mix, state, init.variable, init.amplitude, wavenumber)


def build_fuel(spray: schema.SprayTable) -> Fuel:
    """The library fuel named by ``spray.fuel``, or ``spray.custom_fuel``."""
    if spray.fuel != "custom":
        return FUELS[spray.fuel]
    raw = spray.custom_fuel.model_dump(exclude_none=True)
    return Fuel.from_dict(raw)


def build_size(size: schema.MonodisperseSize) -> SizeDistribution:
    """The size distribution of a ``size = {type = ...}`` table."""
    params = size.model_dump(exclude={"type"})
    return size_distribution(size.type, **params)


def build_profile(table: schema.Loading) -> Profile:
    """The loading profile of a ``profile_x``/``profile_y`` table: the registered profile
    (``spray.models.PROFILE``) of its ``type``, built from the table's other keys."""
    return profile(table.type, **table.model_dump(exclude={"type"}))


def build_spray(
    case: schema.Case, fuel: Fuel, grid: Grid, carrier: Carrier, gas_kinds: dict
) -> Spray:
    """The spray of a case (``case.spray`` must be set), initial clouds already sampled."""
    cfg = case.spray
    dim = case.mesh.dim
    n = case.parcels.scaling_rule().n_parcels(case.mesh.nx, dim)
    sampling = case.parcels.sampling
    injectors = []
    for k, inj in enumerate(cfg.injector):
        direction = (inj.direction[0], inj.direction[1] if dim == 2 else 0.0)
        if inj.type == "volume":
            x, y = _region(inj, grid)
            where = {
                "x_range": x,
                "y_range": y,
                "profile_x": build_profile(inj.profile_x),
                "profile_y": build_profile(inj.profile_y),
            }
        else:
            y_nozzle = inj.position[1] if dim == 2 else 0.5 * (grid.y0 + grid.y1)
            where = {"position": (inj.position[0], y_nozzle)}
            if inj.type == "cone":
                where["half_angle"] = inj.half_angle
        injectors.append(
            INJECTOR[inj.type].load()(
                direction=direction,
                speed=inj.speed,
                mass_flow_rate=inj.mass_flow_rate,
                start=inj.start,
                duration=inj.duration,
                size=build_size(inj.size),
                rho_l=fuel_density(fuel, inj.T),
                T=inj.T,
                n_parcels=n,
                rng=injector_stream(case.seed, k),
                sampling=sampling,
                dim=dim,
                **where,
            )
        )
    sides = boundary_codes(sides_from_gas(gas_kinds, cfg.walls), dim)
    codes = resolve_models(cfg.drag, cfg.heat, cfg.evaporation)
    spray = Spray(fuel, carrier, codes, cfg.model_params(), sides, injectors)
    for k, cloud in enumerate(cfg.cloud):
        x, y = _region(cloud, grid)
        volume = (x[1] - x[0]) * ((y[1] - y[0]) if dim == 2 else 1.0)
        rho_l = fuel_density(fuel, cloud.T)
        initial_cloud = InitialCloud(
            mass=cloud.loading * volume,
            size=build_size(cloud.size),
            rho_l=rho_l,
            x_range=x,
            y_range=y,
            dim=dim,
            profile_x=build_profile(cloud.profile_x),
            profile_y=build_profile(cloud.profile_y),
            u=cloud.u,
            v=cloud.v,
            T=cloud.T,
        )
        spray.add(initial_cloud.sample(n, cloud_stream(case.seed, k), sampling))
    return spray


def _region(source: schema.Cloud | schema.InjectorTable, grid: Grid) -> tuple[tuple, tuple]:
    """The ``(x0, x1), (y0, y1)`` extent of a cloud or volume injector (default: the domain)."""
    x = tuple(source.x) if source.x is not None else (grid.x0, grid.x1)
    y = tuple(source.y) if source.y is not None else (grid.y0, grid.y1)
    return x, y


def fuel_density(fuel: Fuel, T: float) -> float:
    """Liquid density of ``fuel`` at ``T`` (kg m-3), in plain Python (no compilation)."""
    return float(liquid_density.py_func(T, fuel.params))
