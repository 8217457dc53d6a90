"""The rules over several keys of a case, applied after the schema's types and ranges.

``check_consistency`` raises the first refusal as a ``ConfigError`` without file (the caller,
``case.load``, names the file); ``RULES`` says the same in words for the case reference.
The checks the physics constructors would make (size ranges, loading profiles, parcel
numbers) are made here on the tables, so that checking a case builds nothing and loads no
kernel; only a ``custom`` fuel is built to be checked (its correlations are evaluated).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

from spraysolver.case.errors import ConfigError, allowed, or_list, short_text, toml_value
from spraysolver.case.schema import (
    MODEL_KEYS,
    PERIODIC_SIDE,
    Case,
    Cloud,
    DensityWave,
    InjectorTable,
    ParcelsTable,
    Riemann,
    Side,
    Sinusoid,
    State,
    chosen_params,
    owners,
)
from spraysolver.materials.air import R_UNIVERSAL
from spraysolver.spray.models import BYTES_PER_PARCEL

BYTES_PER_CELL = 8 * 5 * 6
"""Memory estimate per cell: about six 5-variable float64 arrays (state, primitives, sources,
stage copy, output fields and slack)."""

MAX_OUTPUTS = 100_000
"""Most outputs a run may write. Each output writes a copy of the file it goes into with the
new record, renames it over the file (``output.FieldWriter``; a file holds at most 64 MiB)
and rewrites the checkpoint: at least 15 ms even for a 16-cell mesh on a local disk
(``docs/performance.md``, "Publishing outputs"), so 1e5 outputs already cost hours of pure
I/O; a finer ``output.interval`` is a mistake, not a study."""

MAX_NESTING = 16
"""Deepest nesting of tables and arrays a case (or campaign) file may have: the deepest
key of the schema is 4 levels down (``spray.injector[0].size.type``); anything much deeper is
not a case, and would exhaust the interpreter's recursion limit (1000 frames) in parsing,
copying and validation."""


RULES = (
    "`mesh.ny` and `mesh.y` are required when `mesh.dim = 2` and refused when `mesh.dim = 1`;"
    " so are `boundary.y_low`, `boundary.y_high` and a non-zero `v` in any state.",
    "`mesh.x` (and `mesh.y`) must have x1 > x0, a finite length and a cell size a float can hold.",
    f"The mesh must fit in half of the machine's memory, at about {BYTES_PER_CELL} bytes per cell.",
    "`time.cfl` and `time.dt` exclude each other; with neither, the CFL number is 0.5.",
    f"`time.end / output.interval` gives at most {MAX_OUTPUTS} outputs; `spraysolver run`"
    " refuses to start when they would not fit in the free space of the output directory.",
    f"Tables and arrays nest at most {MAX_NESTING} levels deep; integers have at most 4300 digits.",
    "Periodic sides come in pairs: `x_low` is periodic exactly when `x_high` is (the same for y).",
    "An inflow side needs `rho` and exactly one of `p` and `T`; other sides take no state keys.",
    "Every initial state gives exactly one of `p` and `T`.",
    'A `riemann` `position` lies strictly inside the domain along `axis`; `axis = "y"` needs 2D.',
    "A `density-wave` has one `wavenumber` per dimension and periodic boundaries.",
    "A `sinusoid` has one `wavenumber` per dimension, not all zero; its `T` stays above 0 K"
    " and its `Y_vapor` in [0, 1].",
    "Each species needs `cp` > R = R_universal / `molar_mass` (so that gamma > 1).",
    "`[parcels]`, `[coupling]`, `time.parcel_cfl`, `time.lifetime_fraction` and"
    " `output.parcels` need a `[spray]` table, which needs at least one cloud or injector.",
    "With a `[spray]`, the vapour species is the fuel's: `gas.vapor` is refused.",
    '`spray.custom_fuel` is required exactly when `spray.fuel = "custom"`.',
    "A model parameter is given only when a model that takes it is chosen, and is required"
    " then if it has no default: "
    + "; ".join(
        f"`{table}.{param.key}` for `{key}` "
        + " or ".join(f"`{name}`" for name in owners(registry, param.key))
        for table, key, registry in MODEL_KEYS
        for param in registry.params()
    )
    + "; `coupling.bandwidth_unit` goes with `coupling.bandwidth`.",
    "`parcels.exponent` is required for (and only for) rule `power`, `parcels.order` for"
    " `target-order` (the same in a campaign's rules).",
    "A size distribution's `d_min` is below its `d_max`; a loading profile stays >= 0 and a"
    " tabulated one is not all zero.",
    "A cloud lies inside the domain; in 1D it takes no `y`, `v` or `profile_y`.",
    "An injector's `position` ([x] in 1D, [x, y] in 2D) lies inside the domain, its"
    " `direction` has the same length and is not zero; `half_angle` is for cones only.",
    f"The parcels must fit in half of the machine's memory, at about"
    f" {BYTES_PER_PARCEL * 2} bytes per parcel.",
)
"""The rules ``check_consistency`` applies, in words (rendered in the case reference)."""


def _state_checks(state: State | Side, key: str, dim: int) -> None:
    if state.p is None and state.T is None:
        raise ConfigError("", f"{key}.p", "required key is missing; give one of p (Pa) or T (K)")
    if state.p is not None and state.T is not None:
        raise ConfigError("", f"{key}.T", "not allowed together with p; give p (Pa) or T (K)")
    if dim == 1 and state.v != 0.0:
        raise ConfigError("", f"{key}.v", "only allowed when mesh.dim = 2")


def _check_extent(name: str, extent: list[float], cells: int) -> None:
    key = f"mesh.{name}"
    if not extent[1] > extent[0]:
        raise ConfigError(
            "", key, f"must be [{name}0, {name}1] with {name}1 > {name}0 (got {short_text(extent)})"
        )
    length = extent[1] - extent[0]
    if not math.isfinite(length) or not length / cells >= sys.float_info.min:
        raise ConfigError(
            "",
            key,
            f"{name}1 - {name}0 = {length:g} m gives a cell size a float cannot hold; "
            "use a finite length of at least 1e-300 m per cell",
        )


def check_consistency(case: Case) -> None:
    """Rules that involve several keys; raise ``ConfigError`` (without file) on the first."""
    mesh = case.mesh
    if mesh.dim == 1:
        for name in ("ny", "y"):
            if getattr(mesh, name) is not None:
                raise ConfigError("", f"mesh.{name}", "only allowed when mesh.dim = 2")
        for side in ("y_low", "y_high"):
            if getattr(case.boundary, side) is not None:
                raise ConfigError("", f"boundary.{side}", "only allowed when mesh.dim = 2")
    else:
        if mesh.ny is None:
            raise ConfigError("", "mesh.ny", "required when mesh.dim = 2 (an integer >= 2)")
        if mesh.y is None:
            raise ConfigError("", "mesh.y", "required when mesh.dim = 2 ([y0, y1] in m)")
    _check_extent("x", mesh.x, mesh.nx)
    if mesh.y is not None:
        _check_extent("y", mesh.y, mesh.ny)
    cells = mesh.nx * (mesh.ny or 1)
    need = cells * BYTES_PER_CELL
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if need > 0.5 * have:
        count = "mesh.nx" if mesh.dim == 1 else "mesh.nx * mesh.ny"
        raise ConfigError(
            "",
            "mesh.nx",
            f"{count} = {cells:.3g} cells need about {need / 2**30:.3g} GiB, more than half of "
            f"this machine's {have / 2**30:.1f} GiB; use fewer cells",
        )
    if case.time.dt is not None and case.time.cfl is not None:
        raise ConfigError("", "time.dt", "give time.cfl or time.dt, not both")
    _check_outputs(case)
    _check_boundaries(case)
    _check_initial(case)
    _check_spray(case)


OUTPUT_FIELDS, OUTPUT_SERIES = 8, 12
"""Upper bounds of the fields and domain totals in one ``fields.nc`` record (2D with a spray)."""


def outputs_of(case: Case) -> int:
    """Outputs a run writes: ``t = 0``, every ``output.interval``, and ``time.end`` (of a
    validated case: ``_check_outputs`` refuses a ratio that overflows)."""
    return math.floor(_intervals(case)) + 2


def _intervals(case: Case) -> float:
    """``time.end / output.interval``, rounded up by 1e-9 so that an end on an output time
    counts it; ``inf`` when it overflows (an interval of 1e-320 s, an end of 1e308 s)."""
    return case.time.end / case.output_interval * (1 + 1e-9)


def output_bytes(case: Case) -> int:
    """Estimate of the bytes a run writes (``fields.nc``, ``parcels.nc``): per output
    8 bytes x (``OUTPUT_FIELDS`` x cells + ``OUTPUT_SERIES``), plus 7 float64 per target
    parcel for parcel snapshots; HDF5 metadata and the checkpoint come on top."""
    cells = case.mesh.nx * (case.mesh.ny or 1)
    per_output = 8 * (OUTPUT_FIELDS * cells + OUTPUT_SERIES)
    if case.output.parcels and case.spray is not None:
        per_output += 8 * 7 * int(case.n_parcels_target())
    return outputs_of(case) * per_output


def _check_outputs(case: Case) -> None:
    """Refuse more than ``MAX_OUTPUTS`` outputs (the disk they need is checked against the
    output directory before a run starts, ``spraysolver.outdir.check_disk``); a ratio
    ``time.end / output.interval`` that overflows is refused the same way, as infinitely
    many outputs."""
    n = outputs_of(case) if math.isfinite(_intervals(case)) else math.inf
    if n > MAX_OUTPUTS:
        raise ConfigError(
            "",
            "output.interval",
            f"time.end / output.interval = {case.time.end:g} / {case.output_interval:g} s "
            f"gives {n:.3g} outputs; at most {MAX_OUTPUTS} are allowed (each output costs "
            "about 15 ms of I/O even on a tiny mesh); use a larger interval",
        )


def _check_boundaries(case: Case) -> None:
    dim = case.mesh.dim
    pairs = [("x_low", "x_high")] + ([("y_low", "y_high")] if dim == 2 else [])
    for low, high in pairs:
        a = getattr(case.boundary, low) or PERIODIC_SIDE
        b = getattr(case.boundary, high) or PERIODIC_SIDE
        if (a.type == "periodic") != (b.type == "periodic"):
            raise ConfigError(
                "",
                f"boundary.{high}",
                f'must be "periodic" exactly when boundary.{low} is '
                f"(got {toml_value(b.type)} with {toml_value(a.type)})",
            )
    for name in ("x_low", "x_high", "y_low", "y_high"):
        side = getattr(case.boundary, name)
        if side is None:
            continue
        key = f"boundary.{name}"
        if side.type == "inflow":
            if side.rho is None:
                raise ConfigError(
                    "", f"{key}.rho", "required for an inflow (a finite number > 0, kg m-3)"
                )
            _state_checks(side, key, dim)
        else:
            given = side.model_fields_set - {"type"}
            if given:
                extra = sorted(given)[0]
                raise ConfigError("", f"{key}.{extra}", 'only allowed when type = "inflow"')


def _check_sinusoid(init: Sinusoid, dim: int) -> None:
    """One wavenumber per dimension, not all zero; the perturbed state stays physical."""
    if len(init.wavenumber) != dim or not any(init.wavenumber):
        raise ConfigError(
            "", "initial.wavenumber", f"needs {dim} integer(s), not all zero, when mesh.dim = {dim}"
        )
    if init.variable == "v" and dim == 1:
        raise ConfigError("", "initial.variable", '"v" is only allowed when mesh.dim = 2')
    a = abs(init.amplitude)
    if init.variable == "T" and init.T is not None and not init.T - a > 0.0:
        raise ConfigError(
            "", "initial.amplitude", f"must be below T = {init.T} K (got {init.amplitude})"
        )
    if init.variable == "T" and init.T is None:
        raise ConfigError("", "initial.T", 'required for variable = "T" (give T, not p)')
    if init.variable == "Y_vapor" and not 0.0 <= init.Y_vapor - a <= init.Y_vapor + a <= 1.0:
        raise ConfigError(
            "",
            "initial.amplitude",
            f"Y_vapor +- amplitude must stay in [0, 1] (Y_vapor = {init.Y_vapor}, "
            f"amplitude = {init.amplitude})",
        )


def _check_initial(case: Case) -> None:
    init = case.initial
    dim = case.mesh.dim
    if isinstance(init, Riemann):
        _state_checks(init.left, "initial.left", dim)
        _state_checks(init.right, "initial.right", dim)
        if dim == 1 and init.axis == "y":
            raise ConfigError("", "initial.axis", 'must be "x" when mesh.dim = 1')
        lo, hi = case.mesh.x if init.axis == "x" else case.mesh.y
        if not lo < init.position < hi:
            raise ConfigError(
                "",
                "initial.position",
                f"must lie inside the domain, between {lo} and {hi} m (got {init.position})",
            )
    else:
        _state_checks(init, "initial", dim)
    if isinstance(init, DensityWave):
        if len(init.wavenumber) != dim:
            raise ConfigError(
                "", "initial.wavenumber", f"needs {dim} integer(s) when mesh.dim = {dim}"
            )
        for name in ("x_low", "y_low"):
            side = getattr(case.boundary, name)
            if side is not None and side.type != "periodic":
                raise ConfigError(
                    "", f"boundary.{name}", 'must be "periodic" for a density-wave initial state'
                )
    if isinstance(init, Sinusoid):
        _check_sinusoid(init, dim)
    for species, key in ((case.gas.carrier, "gas.carrier"), (case.gas.vapor, "gas.vapor")):
        R = R_UNIVERSAL / species.molar_mass
        if not species.cp > R:
            raise ConfigError(
                "",
                f"{key}.cp",
                f"must exceed the gas constant R = {R:.6g} J kg-1 K-1 of molar_mass "
                f"{species.molar_mass} kg mol-1 (got {species.cp})",
            )


_SPRAY_ONLY = (
    ("time", "parcel_cfl"),
    ("time", "lifetime_fraction"),
    ("output", "parcels"),
)


def _check_region(
    case: Case, key: str, source: Cloud | InjectorTable, planar: tuple[str, ...]
) -> None:
    """A cloud's or volume injector's region lies in the domain; ``planar`` keys only in 2D."""
    dim = case.mesh.dim
    if dim == 1:
        for name in planar:
            if name in source.model_fields_set:
                raise ConfigError("", f"{key}.{name}", "only allowed when mesh.dim = 2")
    for axis in ("x", "y") if dim == 2 else ("x",):
        extent = getattr(source, axis)
        domain = getattr(case.mesh, axis)
        if extent is not None and not domain[0] <= extent[0] < extent[1] <= domain[1]:
            raise ConfigError(
                "",
                f"{key}.{axis}",
                f"must be [{axis}0, {axis}1] with {axis}1 > {axis}0 inside the domain "
                f"{short_text(domain)} (got {short_text(extent)})",
            )


def _check_spray(case: Case) -> None:
    spray, dim = case.spray, case.mesh.dim
    if spray is None:
        for table in ("parcels", "coupling"):
            if getattr(case, table).model_fields_set:
                raise ConfigError("", table, "only allowed with a [spray] table")
        for table, key in _SPRAY_ONLY:
            if key in getattr(case, table).model_fields_set:
                raise ConfigError("", f"{table}.{key}", "only allowed with a [spray] table")
        return
    if "vapor" in case.gas.model_fields_set:
        raise ConfigError(
            "", "gas.vapor", "not allowed with a [spray]: the vapour is spray.fuel's vapour"
        )
    if not spray.cloud and not spray.injector:
        raise ConfigError("", "spray", "needs at least one [[spray.cloud]] or [[spray.injector]]")
    if (spray.fuel == "custom") != (spray.custom_fuel is not None):
        if spray.custom_fuel is None:
            raise ConfigError("", "spray.custom_fuel", 'required when spray.fuel = "custom"')
        raise ConfigError("", "spray.custom_fuel", 'only allowed when spray.fuel = "custom"')
    _check_params(case, "spray")
    _check_parcels(case)
    for n, cloud in enumerate(spray.cloud):
        _check_region(case, f"spray.cloud[{n}]", cloud, ("y", "v", "profile_y"))
    for n, injector in enumerate(spray.injector):
        key = f"spray.injector[{n}]"
        if injector.type == "volume":
            _check_region(case, key, injector, ("y", "profile_y"))
            if injector.position is not None:
                raise ConfigError(
                    "", f"{key}.position", 'only allowed when type = "point" or "cone"'
                )
        else:
            for name in ("x", "y", "profile_x", "profile_y"):
                if name in injector.model_fields_set:
                    raise ConfigError("", f"{key}.{name}", 'only allowed when type = "volume"')
            if injector.position is None:
                raise ConfigError("", f"{key}.position", 'required when type = "point" or "cone"')
        for name in ("position", "direction"):
            value = getattr(injector, name)
            if value is not None and len(value) != dim:
                shape = "[x]" if dim == 1 else "[x, y]"
                raise ConfigError(
                    "", f"{key}.{name}", f"needs {dim} number(s), {shape}, when mesh.dim = {dim}"
                )
        inside = [case.mesh.x] + ([case.mesh.y] if dim == 2 else [])
        nozzle = injector.position or []
        if not all(lo <= c <= hi for c, (lo, hi) in zip(nozzle, inside, strict=False)):
            raise ConfigError(
                "",
                f"{key}.position",
                f"must lie inside the domain (got {short_text(injector.position)})",
            )
        if not any(c != 0.0 for c in injector.direction):
            raise ConfigError("", f"{key}.direction", "must not be zero")
        if injector.type != "cone" and "half_angle" in injector.model_fields_set:
            raise ConfigError("", f"{key}.half_angle", 'only allowed when type = "cone"')
    if spray.fuel == "custom":
        from spraysolver.case.build import build_fuel  # evaluates the fuel's correlations

        try:
            build_fuel(spray)
        except ValueError as err:
            raise ConfigError("", "spray.custom_fuel", str(err)) from None
    for kind, sources in (("cloud", spray.cloud), ("injector", spray.injector)):
        for n, source in enumerate(sources):
            _check_size(source.size, f"spray.{kind}[{n}].size")
            for axis in ("profile_x", "profile_y"):
                _check_profile(getattr(source, axis), f"spray.{kind}[{n}].{axis}")
    rule = case.parcels.scaling_rule()
    try:
        parcels = rule.n_int(case.mesh.nx, dim)
    except (ValueError, OverflowError):
        raise ConfigError(
            "",
            "parcels.n_ref",
            f"N(nx) = n_ref (nx / nx_ref)^(d + b) must be a finite number of parcels (got "
            f"n_ref = {rule.n_ref:g}, nx = {case.mesh.nx}, nx_ref = {rule.nx_ref}, "
            f"b = {rule.exponent_b(dim):g})",
        ) from None
    parcels *= len(spray.cloud) + len(spray.injector)
    need = parcels * BYTES_PER_PARCEL * 2
    have = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    if need > 0.5 * have:
        raise ConfigError(
            "",
            "parcels.n_ref",
            f"{parcels:.3g} parcels need about {need / 2**30:.3g} GiB, more than half of this "
            f"machine's {have / 2**30:.1f} GiB; use fewer parcels",
        )


def _check_parcels(case: Case) -> None:
    check_rule_keys(case.parcels, "parcels", "parcels.rule")
    _check_params(case, "coupling")
    coupling = case.coupling
    if "bandwidth_unit" in coupling.model_fields_set and (
        "bandwidth" not in chosen_params(coupling, "coupling")
    ):
        raise ConfigError(
            "", "coupling.bandwidth_unit", 'only allowed when coupling.deposition = "epanechnikov"'
        )


def check_rule_keys(rule: ParcelsTable, key: str, rule_key: str) -> None:
    """``exponent`` is given exactly for rule ``power``, ``order`` for ``target-order``: the one
    check of a parcel rule's keys, for a case's ``[parcels]`` (``key = "parcels"``) and a
    campaign's rules (``key = "rule[0]"``, ``rule_key = "rule"``)."""
    for name, kind in (("exponent", "power"), ("order", "target-order")):
        given = getattr(rule, name) is not None
        if given != (rule.rule == kind):
            need = "only allowed" if given else "required"
            raise ConfigError("", f"{key}.{name}", f'{need} when {rule_key} = "{kind}"')


def _check_params(case: Case, table: str) -> None:
    """A model parameter is given only with a model that takes it, and is required with it
    when it has no default (``Param.default is None``)."""
    holder = getattr(case, table)
    for owner, key, registry in MODEL_KEYS:
        if owner != table:
            continue
        for param in registry.params():
            models = owners(registry, param.key)
            names = or_list([toml_value(m) for m in models])
            given = param.key in holder.model_fields_set
            if getattr(holder, key) in models:
                if not given and param.default is None:
                    field = type(holder).model_fields[param.key]
                    raise ConfigError(
                        "",
                        f"{table}.{param.key}",
                        f"required when {table}.{key} = {names} ({allowed(field)}, {param.units})",
                    )
            elif given:
                raise ConfigError(
                    "", f"{table}.{param.key}", f"only allowed when {table}.{key} = {names}"
                )


def _check_size(size: object, key: str) -> None:
    """A truncated distribution needs ``d_min < d_max`` (``spray.sizes.SizeDistribution``; the
    schema already holds every diameter finite and > 0)."""
    d_min, d_max = getattr(size, "d_min", 0.0), getattr(size, "d_max", 1.0)
    if not d_min < d_max:
        raise ConfigError("", key, f"need 0 < d_min < d_max < inf, got [{d_min}, {d_max}]")


FOURIER_NODES = 4097
"""Points of [0, 1] at which a Fourier loading profile must be >= 0 (as
``spray.profiles.FourierProfile`` checks it)."""


def _check_profile(profile: object, key: str) -> None:
    """A Fourier profile ``1 + sum_k cos[k] cos(2 pi k xi) + sin[k] sin(2 pi k xi)`` stays >= 0
    at ``FOURIER_NODES`` points (evaluated as ``spray.profiles.FourierProfile.pdf`` does, so the
    two agree to the bit); a tabulated one is not all zero."""
    kind = profile.type
    if kind == "fourier":
        kmax = max(len(profile.cos), len(profile.sin))
        a, b = np.zeros(kmax), np.zeros(kmax)
        a[: len(profile.cos)] = profile.cos
        b[: len(profile.sin)] = profile.sin
        a0 = 1.0  # the mean, as case.build.build_profile gives it
        w = 2.0 * np.pi * np.linspace(0.0, 1.0, FOURIER_NODES)[..., None] * np.arange(1, kmax + 1)
        if np.min(1.0 + (np.cos(w) @ a + np.sin(w) @ b) / a0) < 0.0:
            raise ConfigError("", key, "Fourier loading profile must have a0 > 0 and stay >= 0")
    elif kind == "tabulated" and not sum(profile.values) > 0:
        raise ConfigError("", key, "tabulated loading needs >= 2 non-negative values, not all zero")
