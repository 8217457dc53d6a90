"""Throughput benchmarks behind ``spraysolver bench [WORKLOAD ...] [--json]``.

Each workload is a function that yields one ``Result`` per measured configuration: a flat
``record`` (at least ``workload``, ``value``, ``unit`` and the sizes used; printed as one
JSON object per line with ``--json``) and a one-line human summary. ``WORKLOADS`` maps the
command-line name to that function, so a new workload (``parcels``, ``coupled``) is one
function plus one registry line. Workload functions take their sizes and step counts as
keyword arguments; the defaults are the benchmark, small values make a fast test.

The timing rules are those of ``spraysolver.bench.common``. Everything runs on one thread
(the numba kernels are serial, and NumPy's elementwise operations are single-threaded).
"""

from __future__ import annotations

import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path
from types import ModuleType

import numpy as np

from spraysolver.bench.campaign import campaign_workload
from spraysolver.bench.common import (
    BENCH_CASES,
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    SIDES,
    BenchmarkError,
    Result,
    finite,
    load_baseline,
    machine_info,
    median_spread,
    repeated_rates,
    steps_for,
    time_steps,
)
from spraysolver.bench.coupled import coupled_workload

# --- gas ----------------------------------------------------------------------------------

GAS_SIZES = ((256, 256), (512, 512))
GAS_CFL = 0.4
GAS_SCHEME = {"flux": "hllc", "reconstruction": "mc", "integrator": "ssp-rk2"}
GAS_TARGET = 10e6
"""Target: cell-updates per second on one core."""
GAS_RATIO_TARGET = 20.0
"""Target: speed-up over the plain NumPy baseline."""


@cache
def _mixture():
    from spraysolver.gas.thermo import Mixture
    from spraysolver.materials.air import AIR_CP, AIR_MOLAR_MASS

    # air and n-decane vapour (kg/mol, J/(kg K)): gamma runs from 1.40 (Y = 0) to ~1.04 (Y = 1)
    return Mixture.from_species(AIR_MOLAR_MASS, AIR_CP, 0.14228, 1650.0)


def gas_case(nx: int, ny: int, transport: str = "inviscid"):
    """The benchmark gas: ``(Gas, U0, dt)`` with ``U0`` a copy of its initial ``U``.

    A periodic 1 m x 1 m box with a smooth state in which every variable varies: a density
    wave, a mean flow with sheared velocity perturbations, a pressure wave and a vapour
    fraction between 0.1 and 0.5 (gamma from about 1.33 to 1.18). ``dt`` is the CFL 0.4 step
    of the initial state, kept fixed. ``transport = "laminar"``: the same gas with the
    laminar fluxes (n-decane vapour properties in air), for their cost.
    """
    import dataclasses

    from spraysolver.gas.boundaries import BoundaryCondition
    from spraysolver.gas.solver import Gas
    from spraysolver.gas.thermo import primitive_to_conservative
    from spraysolver.grid import Grid
    from spraysolver.materials.air import Carrier
    from spraysolver.materials.fuels import FUELS

    grid = Grid(2, nx, ny, 0.0, 1.0, 0.0, 1.0)
    mixture = _mixture()
    bcs = {side: BoundaryCondition("periodic") for side in SIDES}
    vapour = dataclasses.replace(FUELS["n-decane"], molar_mass=0.14228, cp_vapour=1650.0)
    carrier = Carrier.from_gas_constant(mixture.R_c, mixture.cv_c)
    gas = Gas(
        grid,
        mixture,
        bcs,
        **GAS_SCHEME,
        transport=transport,
        fuel=vapour.params,
        carrier=carrier.params,
    )
    X, Y = np.meshgrid(2 * np.pi * grid.x_centres, 2 * np.pi * grid.y_centres)
    W = np.array(
        [
            1.2 * (1.0 + 0.2 * np.sin(X) * np.cos(Y)),
            60.0 + 20.0 * np.sin(Y),
            -40.0 + 20.0 * np.cos(X),
            1e5 * (1.0 + 0.05 * np.cos(X + Y)),
            0.3 + 0.2 * np.sin(X) * np.sin(Y),
        ]
    )
    U = np.empty_like(W)
    primitive_to_conservative(W, U, gas.thermo)
    gas.interior(gas.U)[...] = U
    dt = GAS_CFL / gas.max_signal_rate()
    return gas, gas.U.copy(), dt


def numpy_baseline() -> tuple[ModuleType | None, str]:
    """The NumPy version of the gas scheme, ``spraysolver/baselines/numpy_gas.py``."""
    return load_baseline("numpy_gas")


def parcel_numpy_baseline() -> tuple[ModuleType | None, str]:
    """The NumPy version of the parcel step, ``spraysolver/baselines/numpy_parcels.py``."""
    return load_baseline("numpy_parcels")


_SPLIT = ("update_primitives", "ghost_fill", "stage", "copy", "other")


def _time_split(gas, dt: float, steps: int) -> dict[str, float | None]:
    """Fractions of a ``Gas.advance`` step spent in its parts, from instrumented steps.

    ``update_primitives`` and the stage kernel are timed by wrapping them on the instance
    for ``steps`` calls of the real ``gas.advance``; the ``U -> U0`` copy and the ghost fill
    (part of ``update_primitives``) are timed alone on arrays of the same size; ``other``
    is what remains (Python overhead of ``advance``). All ``None`` if ``Gas`` no longer has
    the parts this knows about.
    """
    from spraysolver.gas.boundaries import fill_ghosts

    names = _SPLIT
    stage = getattr(gas, "run_stage", None)
    if stage is None or not hasattr(gas, "stages"):
        return dict.fromkeys(names)
    spent = {"update_primitives": 0.0, "stage": 0.0}
    calls = {"update_primitives": 0, "stage": 0}
    update = gas.update_primitives

    def timed(name, function):
        def wrapper(*args):
            start = time.perf_counter()
            out = function(*args)
            spent[name] += time.perf_counter() - start
            calls[name] += 1
            return out

        return wrapper

    gas.update_primitives = timed("update_primitives", update)
    gas.run_stage = timed("stage", stage)
    try:
        total = time_steps(gas.advance, dt, steps)
    finally:
        del gas.update_primitives, gas.run_stage  # back to the methods
    n_stages = len(gas.stages)
    if calls["stage"] != steps * n_stages or calls["update_primitives"] < calls["stage"]:
        return dict.fromkeys(names)  # advance no longer works the way this assumes
    scratch = gas.U.copy()  # pages touched before timing
    start = time.perf_counter()
    for _ in range(steps):
        np.copyto(scratch, gas.U)
    copy = time.perf_counter() - start
    start = time.perf_counter()
    for _ in range(steps * n_stages):
        fill_ghosts(gas.W, gas.grid, gas.boundaries)
    ghosts = time.perf_counter() - start
    split = {
        "update_primitives": spent["update_primitives"] / total,
        "ghost_fill": ghosts / total,
        "stage": spent["stage"] / total,
        "copy": copy / total,
    }
    split["other"] = 1.0 - split["update_primitives"] - split["stage"] - split["copy"]
    return split


def _kernel_origin(dispatcher) -> tuple[str | None, str | None]:
    """Where a numba kernel's machine code came from in this process, and the cache dir.

    ``"cache"`` (loaded from numba's on-disk cache), ``"compiled"`` (built here) or ``None`` if the
    dispatcher does not say. A kernel from the cache that runs far below the documented
    figures may be stale: numba checks only the defining file, not inlined callees in
    other modules (see ``docs/performance.md``).
    """
    stats = getattr(dispatcher, "stats", None)
    if stats is None:
        return None, None
    origin = "cache" if sum(stats.cache_hits.values()) else "compiled"
    return origin, stats.cache_path


def _max_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    """max over variables of ``max |a - b| / max |a|`` (interior arrays ``(5, ny, nx)``)."""
    scale = np.abs(a).max(axis=(1, 2))
    return float((np.abs(b - a).max(axis=(1, 2)) / scale).max())


def gas_workload(
    sizes: tuple[tuple[int, int], ...] = GAS_SIZES,
    steps: int | None = None,
    baseline_steps: int | None = None,
    repeats: int = 3,
    seconds: float = 1.0,
    baseline_seconds: float = 1.0,
) -> Iterator[Result]:
    """2D gas step (HLLC, MUSCL-MC, SSP-RK2, periodic), numba ``Gas`` vs the NumPy baseline.

    Per size: the numba solver runs ``steps`` steps per repeat (default: about ``seconds``
    of steps, from a probe), the baseline ``baseline_steps`` (default: about
    ``baseline_seconds``, from its warm-up step). Value: median cell-updates per second
    (cells x steps / seconds). ``max_rel_diff`` compares both states after
    ``baseline_steps`` steps from the same initial state: the two must compute the same
    scheme for the ratio to mean anything.
    """
    baseline, unavailable = numpy_baseline()
    for nx, ny in sizes:
        cells = nx * ny
        start = time.perf_counter()
        gas, U0, dt = gas_case(nx, ny)
        gas.advance(dt)
        warmup = time.perf_counter() - start
        n_steps = steps or steps_for(gas.advance, dt, seconds)
        numba_stats = repeated_rates(gas.advance, gas.U, U0, dt, n_steps, repeats, cells)
        np.copyto(gas.U, U0)
        split = _time_split(gas, dt, max(2, n_steps // 3))
        origin, cache_dir = _kernel_origin(getattr(gas, "_stage", None))

        base = dict.fromkeys(("median", "min", "max", "spread"))
        b_steps = b_warmup = max_diff = None
        if baseline is not None:
            solver = baseline.NumpyGas(
                nx,
                ny,
                gas.grid.dx,
                gas.grid.dy,
                gas.thermo,
                limiter=GAS_SCHEME["reconstruction"],
                flux=GAS_SCHEME["flux"],
                integrator=GAS_SCHEME["integrator"],
                boundaries="periodic",
            )
            np.copyto(solver.U, U0)
            b_warmup = time_steps(solver.advance, dt, 1)
            b_steps = baseline_steps or max(2, math.ceil(baseline_seconds / b_warmup))
            base = repeated_rates(solver.advance, solver.U, U0, dt, b_steps, repeats, cells)
            np.copyto(gas.U, U0)
            time_steps(gas.advance, dt, b_steps)
            max_diff = _max_relative_difference(gas.interior(gas.U), solver.interior(solver.U))
        ratio = numba_stats["median"] / base["median"] if base["median"] else None

        record = {
            "workload": "gas",
            "value": numba_stats["median"],
            "unit": "cell-updates/s",
            "nx": nx,
            "ny": ny,
            "cells": cells,
            "steps": n_steps,
            "repeats": repeats,
            "value_min": numba_stats["min"],
            "value_max": numba_stats["max"],
            "spread": numba_stats["spread"],
            "ns_per_cell_update": 1e9 / numba_stats["median"],
            "warmup_s": warmup,
            "stage_kernel_origin": origin,
            "numba_cache_dir": cache_dir,
            "dt_s": dt,
            "cfl": GAS_CFL,
            **GAS_SCHEME,
            "boundaries": "periodic",
            "baseline": "numpy" if baseline is not None else None,
            "baseline_unavailable": unavailable or None,
            "baseline_value": base["median"],
            "baseline_min": base["min"],
            "baseline_max": base["max"],
            "baseline_spread": base["spread"],
            "baseline_steps": b_steps,
            "baseline_warmup_s": b_warmup,
            "ratio": ratio,
            "max_rel_diff": max_diff,
            **{f"split_{name}": fraction for name, fraction in split.items()},
            "target_value": GAS_TARGET,
            "target_ratio": GAS_RATIO_TARGET,
            "meets_target": numba_stats["median"] >= GAS_TARGET
            and ratio is not None
            and ratio >= GAS_RATIO_TARGET,
        }
        yield Result(record, _gas_text(record))


def _gas_text(r: dict) -> str:
    text = f"gas {r['nx']}x{r['ny']}: {r['value'] / 1e6:.2f} M cell-updates/s"
    if r["ratio"] is not None:
        text += f" (numpy {r['baseline_value'] / 1e6:.3f} M, ratio {r['ratio']:.1f}x)"
    else:
        text += f" (numpy baseline unavailable: {r['baseline_unavailable']})"
    text += (
        f"; spread {100 * r['spread']:.0f}% over {r['repeats']} x {r['steps']} steps"
        f"; warm-up {r['warmup_s']:.2f} s"
    )
    if r["stage_kernel_origin"]:
        how = {"cache": "loaded from numba cache", "compiled": "compiled"}
        text += f" (stage kernel {how[r['stage_kernel_origin']]})"
    if r["split_stage"] is not None:
        pct = {k: f"{max(0.0, 100 * r[f'split_{k}']):.0f}%" for k in _SPLIT}  # no "-0%"
        text += (
            f"; time: stage kernel {pct['stage']}, update_primitives"
            f" {pct['update_primitives']} (ghost fill {pct['ghost_fill']}),"
            f" copy {pct['copy']}, other {pct['other']}"
        )
    met = "met" if r["meets_target"] else "not met"
    text += f"; target >= {r['target_value'] / 1e6:.0f} M and >= {r['target_ratio']:.0f}x: {met}"
    return text


# --- startup ------------------------------------------------------------------------------

STARTUP_CASE = BENCH_CASES / "sod-shock-tube"
STARTUP_NX = 50
STARTUP_TARGET = 3.0
"""Target: wall seconds of a small ``spraysolver run`` with a warm numba cache."""


def _run_case(case_dir: Path, nx: int, out: Path) -> tuple[float, dict]:
    """Wall seconds of one ``python -m spraysolver run`` subprocess, and its ``run.json``."""
    command = [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(case_dir),
        "--set",
        f"mesh.nx={nx}",
        "--out",
        str(out),
        "--quiet",
    ]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise BenchmarkError(f"{' '.join(command)} exited {done.returncode}: {tail}")
    try:
        info = json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        info = {}
    return wall, info


def startup_workload(
    case_dir: Path = STARTUP_CASE, nx: int = STARTUP_NX, repeats: int = 3
) -> Iterator[Result]:
    """Wall time of a small ``spraysolver run`` in a fresh interpreter, numba cache warm.

    One untimed warm-up run first (it fills the numba cache if it was cold; its time is
    reported as ``first_run_s``), then ``repeats`` timed runs; value: the median. The
    in-process run time from ``run.json`` (``run_wall_s``) shows how much of it is the
    time loop rather than interpreter start, imports and cache loading.
    """
    case_dir = Path(case_dir)
    record: dict[str, object] = {
        "workload": "startup",
        "value": None,
        "unit": "s",
        "case": case_dir.name,
        "nx": nx,
        "ny": 1,
    }
    if not (case_dir / "case.toml").is_file():
        record["unavailable"] = f"{case_dir / 'case.toml'} not found"
        yield Result(record, f"startup: unavailable: {record['unavailable']}")
        return
    with tempfile.TemporaryDirectory(prefix="spraysolver-bench-") as tmp:
        first, _ = _run_case(case_dir, nx, Path(tmp) / "warmup")
        walls, infos = [], []
        for k in range(repeats):
            wall, info = _run_case(case_dir, nx, Path(tmp) / f"run{k}")
            walls.append(wall)
            infos.append(info)
    stats = median_spread(walls)
    in_run = [i["wall_time_s"] for i in infos if "wall_time_s" in i]
    record.update(
        value=stats["median"],
        repeats=repeats,
        value_min=stats["min"],
        value_max=stats["max"],
        first_run_s=first,
        run_wall_s=statistics.median(in_run) if in_run else None,
        steps=infos[-1].get("steps") if infos else None,
        target_value=STARTUP_TARGET,
        meets_target=stats["median"] < STARTUP_TARGET,
    )
    text = (
        f"startup {case_dir.name} nx={nx}: {stats['median']:.2f} s"
        f" (median of {repeats}, min {stats['min']:.2f}, max {stats['max']:.2f};"
        f" first run {first:.2f} s"
    )
    if record["run_wall_s"] is not None:
        text += f"; run.json wall time {record['run_wall_s']:.2f} s"
    met = "met" if record["meets_target"] else "not met"
    text += f"); target < {STARTUP_TARGET:.0f} s: {met}"
    yield Result(record, text)


# --- parcels -----------------------------------------------------------------------------

PARCEL_MODELS = ("schiller-naumann", "ranz-marshall", "spalding")
PARCEL_TARGET = 20e6
"""Target: parcel-steps per second on one core."""


def parcel_case(nx: int, ny: int, n_parcels: int, seed: int = 1):
    """The benchmark spray: the benchmark gas with ``n_parcels`` n-heptane droplets.

    Uniformly random positions, diameters 10-50 um at 300 K, velocities differing from the
    gas by O(10 m/s); ``dt = 1e-5`` s. Returns ``(gas, state, dt)`` with the parcel arrays.
    """
    from spraysolver.spray.parcels import ALIVE

    gas, _, _ = gas_case(nx, ny)
    gas.update_primitives()
    rng = np.random.default_rng(seed)
    state = {
        "x": rng.uniform(0.0, 1.0, n_parcels),
        "y": rng.uniform(0.0, 1.0, n_parcels),
        "u": rng.normal(60.0, 10.0, n_parcels),
        "v": rng.normal(-40.0, 10.0, n_parcels),
        "d": rng.uniform(10e-6, 50e-6, n_parcels),
        "T": np.full(n_parcels, 300.0),
        "count": np.ones(n_parcels),
        "status": np.full(n_parcels, ALIVE, dtype=np.int8),
    }
    return gas, state, 1e-5


PARCEL_BYTES_MOVED = 7 * 8 + 1 + 6 * 8
"""Bytes of parcel state one parcel step must move to and from memory: it reads
``x, y, u, v, d, T, count`` and ``status`` and writes back ``x, y, u, v, d, T`` (the gas and
source fields, 2 x 2.6 MB on 256 x 256, stay in the caches)."""


def memory_bandwidth(n_bytes: int = 256 * 2**20, repeats: int = 5) -> float:
    """Sustained memory bandwidth (bytes/s) of this core: the best of ``repeats`` copies of
    an array far larger than the caches, counting the bytes read plus the bytes written."""
    src = np.ones(n_bytes // 8)
    dst = np.empty_like(src)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(dst, src)
        best = min(best, time.perf_counter() - t0)
    return 2 * src.nbytes / best


def parcels_workload(
    *,
    nx: int = 256,
    ny: int = 256,
    n_parcels: int = 1_000_000,
    steps: int = 3,
    repeats: int = 3,
    baseline_steps: int = 1,
) -> Iterator[Result]:
    """One parcel step: linear interpolation, Schiller-Naumann drag, Spalding
    evaporation, Ranz-Marshall heating, linear (CIC) deposition, move; numba kernel vs the
    plain-NumPy version of the same work (``spraysolver/baselines/numpy_parcels.py``).

    Both run on the same parcels and ``dt``, every repeat from the initial state; the baseline
    ``baseline_steps`` steps per repeat (it is slow). ``max_rel_diff`` is the largest
    difference, relative to the largest magnitude of each array, of the parcel state
    (``u, v, d, T, x, y``) and of each deposited source component after one step of each
    from the same state: both must do the same work for the ratio to mean anything."""
    from spraysolver.coupling.deposition import boundary_codes
    from spraysolver.coupling.parcel_step import StepInputs, parcel_step_kernel
    from spraysolver.materials.air import AIR
    from spraysolver.materials.fuels import FUELS, liquid_density
    from spraysolver.spray.droplet import resolve_models
    from spraysolver.spray.models import droplet_parameters
    from spraysolver.spray.parcels import FLOAT_FIELDS, SORT_BYTES_PER_PARCEL, Parcels

    gas, state0, dt = parcel_case(nx, ny, n_parcels)
    kernel = parcel_step_kernel("linear", "linear", resolve_models(*PARCEL_MODELS))
    grid_args = gas.grid.geometry
    bc = boundary_codes(dict.fromkeys(SIDES, "periodic"))
    fuel, carrier = FUELS["n-heptane"].params, AIR.params
    droplet = (fuel, carrier, droplet_parameters({}))
    S = np.zeros_like(gas.source)
    scale = 1.0 / (gas.grid.cell_volume * dt)
    rho_l = liquid_density(300.0, fuel)  # for the tally of parcels that vanish
    store = Parcels(n_parcels)
    store.add(*(state0[k] for k in FLOAT_FIELDS))
    store.sort_by_cell(gas.grid)  # the coupled step keeps the parcels near cell order
    state0 = dict(zip((*FLOAT_FIELDS, "status"), (a.copy() for a in store.arrays), strict=True))

    def wrap(state):
        # periodic wrap, as Parcels.apply_boundaries does after every step
        np.mod(state["x"], 1.0, out=state["x"])
        np.mod(state["y"], 1.0, out=state["y"])

    def step(state):
        # the store's arrays are the state's, so a sort the step makes is the state's too;
        # then the periodic wrap of a run's step (Parcels.apply_boundaries)
        inputs = StepInputs(
            gas.W, gas.thermo, S, scale, grid_args, bc, (1.0, 1.0), dt, droplet, False, 0.0
        )
        kernel.advance(state["store"], gas.grid, inputs)
        state["store"].apply_boundaries(gas.grid, bc, rho_l)

    def fresh():
        state = {"store": store}
        store.n = 0
        store.add(*(state0[k] for k in FLOAT_FIELDS))
        state.update(zip((*FLOAT_FIELDS, "status"), store.arrays, strict=True))
        return state

    baseline, unavailable = parcel_numpy_baseline()

    def baseline_step(state):
        baseline.parcel_step(
            gas.W,
            gas.thermo,
            S,
            scale,
            grid_args,
            state["x"],
            state["y"],
            state["u"],
            state["v"],
            state["d"],
            state["T"],
            state["count"],
            state["status"],
            dt,
            fuel,
            carrier,
        )
        wrap(state)

    def rates_of(advance, n_steps, start):
        rates = []
        for _ in range(repeats):
            state = start()
            t0 = time.perf_counter()
            for _ in range(n_steps):
                advance(state)
            rates.append(n_parcels * n_steps / (time.perf_counter() - t0))
        return median_spread(rates)

    def copied():
        return {k: v.copy() for k, v in state0.items()}

    start = time.perf_counter()
    step(fresh())
    warmup = time.perf_counter() - start
    stats = rates_of(step, steps, fresh)
    window_bytes = kernel.window_rows * S.shape[2] * 5 * 8

    base = dict.fromkeys(("median", "min", "max", "spread"))
    max_diff = None
    if baseline is not None:
        S.fill(0.0)
        numba_state = fresh()
        step(numba_state)
        numba_S = S.copy()
        S.fill(0.0)
        numpy_state = copied()
        baseline_step(numpy_state)  # also the baseline's warm-up
        diffs = [
            np.abs(numpy_state[k] - numba_state[k]).max() / np.abs(numba_state[k]).max()
            for k in ("u", "v", "d", "T", "x", "y")
        ]
        interior = gas.interior(numba_S)
        diffs.append(_max_relative_difference(interior, gas.interior(S)))
        max_diff = float(max(diffs))
        base = rates_of(baseline_step, baseline_steps, copied)
    ratio = stats["median"] / base["median"] if base["median"] else None
    bandwidth = memory_bandwidth()
    bound_ns = PARCEL_BYTES_MOVED / bandwidth * 1e9
    droplet_ns = droplet_pass_ns(state0, gas, dt, droplet)
    record = {
        "workload": "parcels",
        "value": stats["median"],
        "unit": "parcel-steps/s",
        "nx": nx,
        "ny": ny,
        "n_parcels": n_parcels,
        "steps": steps,
        "repeats": repeats,
        "value_min": stats["min"],
        "value_max": stats["max"],
        "spread": stats["spread"],
        "ns_per_parcel_step": 1e9 / stats["median"],
        "warmup_s": warmup,
        "models": "linear interpolation + " + " + ".join(PARCEL_MODELS) + " + linear deposition",
        "bytes_state_per_parcel": Parcels.BYTES_PER_PARCEL,
        "bytes_sort_per_parcel": SORT_BYTES_PER_PARCEL,
        "bytes_windows_per_parcel": window_bytes / n_parcels,
        "bytes_per_parcel": Parcels.BYTES_PER_PARCEL
        + SORT_BYTES_PER_PARCEL
        + window_bytes / n_parcels,
        "bytes_moved_per_parcel_step": PARCEL_BYTES_MOVED,
        "memory_bandwidth_GBps": bandwidth / 1e9,
        "bandwidth_bound_ns": bound_ns,
        "times_bandwidth_bound": 1e9 / stats["median"] / bound_ns,
        "baseline": "numpy" if baseline is not None else None,
        "baseline_unavailable": unavailable or None,
        "baseline_value": base["median"],
        "baseline_min": base["min"],
        "baseline_max": base["max"],
        "baseline_spread": base["spread"],
        "baseline_steps": baseline_steps if baseline is not None else None,
        "baseline_ns_per_parcel_step": 1e9 / base["median"] if base["median"] else None,
        "ratio": ratio,
        "max_rel_diff": max_diff,
        "target_value": PARCEL_TARGET,
        "meets_target": stats["median"] >= PARCEL_TARGET,
        "droplet_pass_ns": droplet_ns,
        "droplet_pass_floor_value": 1e9 / droplet_ns,
        "droplet_pass_share": droplet_ns * stats["median"] / 1e9,
    }
    text = (
        f"parcels {n_parcels:.0e} on {nx}x{ny}: {stats['median'] / 1e6:.3g} M parcel-steps/s "
        f"({record['ns_per_parcel_step']:.0f} ns per parcel-step; {record['models']}); "
        f"{record['bytes_per_parcel']:.0f} B per parcel (state {Parcels.BYTES_PER_PARCEL}, "
        f"sort {SORT_BYTES_PER_PARCEL}, deposition windows "
        f"{record['bytes_windows_per_parcel']:.1f}); "
    )
    if ratio is not None:
        text += (
            f"numpy {base['median'] / 1e6:.3g} M ({record['baseline_ns_per_parcel_step']:.0f} ns"
            f" per parcel-step), ratio {ratio:.1f}x, max rel diff {max_diff:.1e}; "
        )
    else:
        text += f"numpy baseline unavailable: {unavailable}; "
    text += (
        f"{PARCEL_BYTES_MOVED} B moved per parcel-step at {bandwidth / 1e9:.3g} GB/s: "
        f"{record['times_bandwidth_bound']:.0f}x the memory-bandwidth bound of {bound_ns:.1f} ns; "
        f"the droplet pass alone {droplet_ns:.0f} ns per droplet (a floor of "
        f"{1e3 / droplet_ns:.2f} M/s on one thread); "
        f"target >= 20 M: {'met' if record['meets_target'] else 'not met'}"
    )
    yield Result(record, text)


DROPLET_BLOCK = 4096
"""Droplets per call of ``droplet_pass_ns`` (0.5 MB of arrays: they stay in the L2 cache,
and the call overhead is spread over enough droplets to vanish)."""


def droplet_pass_ns(state0: dict, gas, dt: float, droplet: tuple, repeats: int = 5) -> float:
    """Nanoseconds per droplet of the droplet pass alone (``spray.droplet.droplet_kernel``,
    the models of ``PARCEL_MODELS``) on the first ``DROPLET_BLOCK`` parcels of the benchmark,
    each seeing the gas of its own cell: the best of ``repeats`` timings of 20 calls, each
    from the same state. What the whole parcel step could reach if gathering, depositing and
    moving cost nothing."""
    from spraysolver.spray.droplet import N_EXCHANGE, droplet_kernel, resolve_models

    n = min(DROPLET_BLOCK, state0["x"].size)
    i = np.minimum((state0["x"][:n] * gas.grid.nx).astype(int), gas.grid.nx - 1) + gas.grid.gx
    j = np.minimum((state0["y"][:n] * gas.grid.ny).astype(int), gas.grid.ny - 1) + gas.grid.gy
    rho, u, v, p, Y = (gas.W[k, j, i].copy() for k in range(5))
    thermo = gas.thermo
    T_g = p / (rho * ((1.0 - Y) * thermo[0] + Y * thermo[2]))
    seen = (rho, u, v, T_g, p, Y)
    advance = droplet_kernel(*resolve_models(*PARCEL_MODELS))
    count, exchange = state0["count"][:n], np.empty((N_EXCHANGE, n))
    steps = np.full(n, dt)
    best = np.inf
    for _ in range(repeats + 1):  # the first call compiles or loads the kernel
        states = [tuple(state0[k][:n].copy() for k in ("u", "v", "d", "T")) for _ in range(20)]
        start = time.perf_counter()
        for state in states:
            advance(state, count, seen, steps, *droplet, exchange)
        best = min(best, (time.perf_counter() - start) / (20 * n))
    return best * 1e9


def gas_laminar_workload(
    sizes: tuple[tuple[int, int], ...] = ((256, 256),), repeats: int = 3, seconds: float = 1.0
) -> Iterator[Result]:
    """The gas step of ``gas_workload`` with ``transport = "laminar"``, and its cost as a
    ratio to the inviscid step measured in the same run (same case, same fixed dt)."""
    for nx, ny in sizes:
        cells = nx * ny
        rates = {}
        for transport in ("inviscid", "laminar"):
            gas, U0, dt = gas_case(nx, ny, transport)
            gas.advance(dt)  # compile or load
            n_steps = steps_for(gas.advance, dt, seconds)
            rates[transport] = repeated_rates(gas.advance, gas.U, U0, dt, n_steps, repeats, cells)
        laminar, inviscid = rates["laminar"]["median"], rates["inviscid"]["median"]
        record = {
            "workload": "gas-laminar",
            "value": laminar,
            "unit": "cell-updates/s",
            "nx": nx,
            "ny": ny,
            "cells": cells,
            "repeats": repeats,
            "spread": rates["laminar"]["spread"],
            "inviscid_value": inviscid,
            "inviscid_spread": rates["inviscid"]["spread"],
            "cost_ratio": inviscid / laminar,
            **GAS_SCHEME,
        }
        text = (
            f"gas-laminar {nx}x{ny}: {laminar / 1e6:.2f} M cell-updates/s, inviscid "
            f"{inviscid / 1e6:.2f} M in the same run: the laminar step costs "
            f"{inviscid / laminar:.2f}x (spreads {100 * rates['laminar']['spread']:.0f}%, "
            f"{100 * rates['inviscid']['spread']:.0f}%)"
        )
        yield Result(record, text)


# --- registry and entry point ---------------------------------------------------------------


WORKLOADS: dict[str, Callable[[], Iterator[Result]]] = {
    "gas": gas_workload,
    "gas-laminar": gas_laminar_workload,
    "coupled": coupled_workload,
    "parcels": parcels_workload,
    "startup": startup_workload,
    "campaign": campaign_workload,
}
"""Command-line name of each workload and the function that measures it."""


THREADED = ("gas", "parcels", "coupled")
"""Workloads measured once per thread count, 1 to ``usable_cores()``."""
SPEEDUP_TARGET = 1.8
"""Target: two threads at least this times one thread (gas on 512 x 512, parcels)."""


def threaded(workload: Callable[[], Iterator[Result]]) -> Iterator[Result]:
    """``workload`` on 1, 2, ... ``usable_cores()`` threads, each record with its
    ``threads``, and from 2 threads on its ``speedup`` over the one-thread value of the same
    configuration (``nx``, ``ny``, ``n_parcels``) measured earlier in this run and the
    ``parallel_efficiency`` (speedup / threads)."""
    from spraysolver.threads import set_threads, usable_cores

    single: dict[tuple, float] = {}
    try:
        for n in range(1, usable_cores() + 1):
            set_threads(n)
            for result in workload():
                record = {**result.record, "threads": n}
                key = tuple(record.get(k) for k in ("nx", "ny", "n_parcels"))
                value = record.get("value")
                text = f"{result.text}; {n} thread{'s' if n > 1 else ''}"
                if n == 1:
                    single[key] = value
                elif value and single.get(key):
                    speedup = value / single[key]
                    record.update(
                        {
                            "speedup": speedup,
                            "parallel_efficiency": speedup / n,
                            "target_speedup": SPEEDUP_TARGET if n == 2 else None,
                            "meets_speedup_target": speedup >= SPEEDUP_TARGET if n == 2 else None,
                        }
                    )
                    text += f": {speedup:.2f}x one thread, efficiency {speedup / n:.0%}"
                yield Result(record, text)
    finally:
        set_threads(None)


def run_benchmarks(workloads: list[str], as_json: bool = False) -> int:
    """Run the named workloads (all if none) and print one line per result; exit status.

    2 (before anything runs) if a name is unknown, 1 if a workload could not be measured
    (the others still run), else 0.
    """
    names = list(dict.fromkeys(workloads)) or list(WORKLOADS)
    unknown = [name for name in names if name not in WORKLOADS]
    if unknown:
        print(
            f"spraysolver: error: unknown workload {', '.join(map(repr, unknown))};"
            f" available: {', '.join(WORKLOADS)}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    status = EXIT_OK
    for name in names:
        try:
            workload = WORKLOADS[name]
            results = threaded(workload) if name in THREADED else workload()
            for result in results:
                if as_json:
                    record = {k: finite(v) for k, v in result.record.items()}
                    record.update(machine_info())
                    print(json.dumps(record, allow_nan=False), flush=True)
                else:
                    print(result.text, flush=True)
        except BenchmarkError as err:
            print(f"spraysolver: bench {name} failed: {err}", file=sys.stderr)
            status = EXIT_FAILED
    return status
