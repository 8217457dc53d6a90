"""``spraysolver bench coupled``: the whole coupled step of ``cases/spray-jet-2d`` at size.

The case is run at ``nx x ny`` cells with about ``n_parcels`` parcels already in the domain
(a jet-shaped cloud: positions along the spray axis, Rosin-Rammler-like sizes, velocities
decaying from the injection speed), so that every step does full-size work from the first.
Each step of ``Simulation.step`` is timed and split by wrapping the parts it calls:

* ``gas``: both gas half steps of the Strang splitting (``Gas.advance``);
* ``parcels``: the parcel kernel (interpolation, droplet ODEs, deposition, motion);
* ``boundaries``: parcel boundary conditions and compaction; ``injection``: the injector;
* ``dt``: the time-step computation (``Simulation.stable_dt``), done once per step;
* ``other``: the rest (midpoint gas state, ``U += S dt``, Python overhead).

Measured in the same run for the target: the standalone gas step
(``Gas.advance(dt)`` once, as ``spraysolver bench gas`` does) and the standalone parcel
kernel on the same parcels, as ``spraysolver bench parcels`` does; ``ratio_to_parts`` is
the coupled step time over their sum (target <= 1.5). Deposition alone (the standalone
5-field ``deposit`` kernel on the same parcels) and one output (``fields()`` + ``series()``)
are reported beside the split.
"""

from __future__ import annotations

import copy
import time
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from spraysolver.bench.common import BENCH_CASES, Result, median_spread

CASE = BENCH_CASES / "spray-jet-2d"
TARGET_RATIO = 1.5
"""Target: the coupled step costs at most this times the standalone gas + parcel steps."""


def jet_parcels(sim, n_parcels: int, seed: int = 7) -> None:
    """Fill ``sim`` with ``n_parcels`` parcels shaped like the developed spray of the case."""
    from spraysolver.spray.parcels import ParcelBatch

    rng = np.random.default_rng(seed)
    g = sim.grid
    injector = sim.spray.injectors[0]
    x0, y0 = injector.position
    s = rng.uniform(0.0, 0.8 * (g.x1 - x0), n_parcels)  # distance along the axis
    spread = np.tan(injector.half_angle) * s
    y = np.clip(y0 + spread * rng.uniform(-1.0, 1.0, n_parcels), g.y0, g.y1)
    speed = injector.speed * np.exp(-s / 0.02)
    d = 15e-6 * (-np.log1p(-rng.uniform(0.0, 0.99, n_parcels))) ** (1 / 3.0) + 2e-6
    mass = injector.total_mass / n_parcels
    rho_l = 680.0
    count = mass / (rho_l * np.pi / 6 * d**3)
    v = speed * (y - y0) / np.maximum(s, 1e-6)
    sim.spray.add(ParcelBatch(x0 + s, y, speed, v, d, np.full(n_parcels, 300.0), count))


def _timed(name: str, function, timers: dict):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        result = function(*args, **kwargs)
        timers[name] += time.perf_counter() - t0
        return result

    return wrapper


def coupled_workload(
    *, nx: int = 256, ny: int = 256, n_parcels: int = 1_000_000, steps: int = 3
) -> Iterator[Result]:
    """The coupled step of spray-jet-2d at ``nx x ny`` with ``n_parcels`` parcels."""
    from spraysolver.case.load import load_case
    from spraysolver.coupling.deposition import deposit
    from spraysolver.coupling.models import DEPOSITION
    from spraysolver.simulation import Simulation

    record: dict[str, object] = {
        "workload": "coupled", "value": None, "unit": "parcel-steps/s", "case": CASE.name,
        "nx": nx, "ny": ny, "n_parcels": n_parcels, "steps": steps,
    }  # fmt: skip
    if not (Path(CASE) / "case.toml").is_file():
        record["unavailable"] = f"{CASE / 'case.toml'} not found"
        yield Result(record, f"coupled: unavailable: {record['unavailable']}")
        return
    sim = Simulation(load_case(CASE, [f"mesh.nx={nx}", f"mesh.ny={ny}"]))
    jet_parcels(sim, n_parcels)
    dt, _ = sim.stable_dt()
    warm = time.perf_counter()
    sim.step(dt)  # compilation or cache loading, and the first injection
    warmup = time.perf_counter() - warm

    timers: dict[str, float] = defaultdict(float)
    gas, spray, coupler = sim.gas, sim.spray, sim.coupler
    gas.advance = _timed("gas", gas.advance, timers)
    coupler._kernel.advance = _timed("parcels", coupler._kernel.advance, timers)
    spray.parcels.sort_by_cell = _timed("sort", spray.parcels.sort_by_cell, timers)
    spray.apply_boundaries = _timed("boundaries", spray.apply_boundaries, timers)
    spray.inject = _timed("injection", spray.inject, timers)
    walls, parcel_steps = [], 0
    for _ in range(steps):
        n = spray.parcels.n
        t0 = time.perf_counter()
        dt, _ = _timed("dt", sim.stable_dt, timers)()
        sim.step(dt)
        walls.append(time.perf_counter() - t0)
        parcel_steps += n
    total = sum(walls)
    timers["parcels"] -= timers["sort"]  # the sort is timed inside the parcel step
    step_s = median_spread(walls)
    split = {f"split_{k}": v / total for k, v in sorted(timers.items())}
    split["split_other"] = 1.0 - sum(split.values())

    # the standalone parts on the same state
    gas_alone = _standalone_gas(sim, gas.U.copy(), dt, steps)
    parcels_alone = _standalone_parcels(sim, dt, steps)
    p = spray.parcels
    A = np.zeros_like(gas.U[0])
    amounts = np.ones(p.n)
    kind = DEPOSITION.code(sim.case.coupling.deposition)
    args = (sim.grid.geometry, coupler._bc, kind, coupler._h)
    deposit(A, amounts, p.x, p.y, *args)  # compile / load
    t0 = time.perf_counter()
    for _ in range(5):  # the five source components
        deposit(A, amounts, p.x, p.y, *args)
    deposition = time.perf_counter() - t0
    sim.fields(), sim.series()  # first call: loading the diagnostics' kernels
    t0 = time.perf_counter()
    sim.fields(), sim.series()
    output = time.perf_counter() - t0

    parts = gas_alone + parcels_alone
    value = parcel_steps / total
    record.update(
        {
            "value": value,
            "step_s": step_s["median"],
            "step_s_min": step_s["min"],
            "step_s_max": step_s["max"],
            "warmup_s": warmup,
            **split,
            "gas_alone_s": gas_alone,
            "parcels_alone_s": parcels_alone,
            "ratio_to_parts": step_s["median"] / parts,
            "target_ratio": TARGET_RATIO,
            "meets_target": step_s["median"] / parts <= TARGET_RATIO,
            "deposition_alone_s": deposition,
            "output_s": output,
            "coupling": f"{sim.case.coupling.interpolation} interpolation, "
            f"{sim.case.coupling.deposition} deposition, {coupler.splitting} splitting",
        }
    )
    text = (
        f"coupled spray-jet-2d {nx}x{ny}, {n_parcels:.0e} parcels: {step_s['median']:.3g} s "
        f"per step, {value / 1e6:.3g} M parcel-steps/s; split "
        + ", ".join(f"{k[6:]} {v:.0%}" for k, v in split.items())
        + f"; standalone gas {gas_alone:.3g} s + parcels {parcels_alone:.3g} s, ratio "
        f"{record['ratio_to_parts']:.2f} (target <= {TARGET_RATIO}); deposition alone "
        f"{deposition:.3g} s, one output {output:.3g} s"
    )
    yield Result(record, text)


def _standalone_gas(sim, U: np.ndarray, dt: float, steps: int) -> float:
    """Median time of one full ``Gas.advance(dt)`` from the same state (s)."""
    advance = type(sim.gas).advance
    times = []
    for _ in range(steps):
        np.copyto(sim.gas.U, U)
        t0 = time.perf_counter()
        advance(sim.gas, dt)
        times.append(time.perf_counter() - t0)
    np.copyto(sim.gas.U, U)
    return median_spread(times)["median"]


def _standalone_parcels(sim, dt: float, steps: int) -> float:
    """Median time of the parcel kernel alone on copies of the same parcels (s)."""
    from spraysolver.coupling.parcel_step import StepInputs, parcel_step_kernel

    c, spray = sim.case.coupling, sim.spray
    kernel = parcel_step_kernel(c.interpolation, c.deposition, spray.codes)
    W = sim.gas.update_primitives()
    S = np.zeros_like(sim.gas.U)
    times = []
    for _ in range(steps):
        p = copy.deepcopy(spray.parcels)
        t0 = time.perf_counter()
        parcels = (p.x, p.y, p.u, p.v, p.d, p.T, p.count, p.status)
        droplet = (spray.fuel_params, spray.carrier_params, spray.model_params)
        inputs = StepInputs(
            W,
            sim.gas.thermo,
            S,
            1.0 / (sim.grid.cell_volume * dt),
            sim.grid.geometry,
            sim.coupler._bc,
            sim.coupler._h,
            dt,
            droplet,
            True,
            0.0,
        )
        kernel(inputs, parcels)
        times.append(time.perf_counter() - t0)
    return median_spread(times)["median"]
