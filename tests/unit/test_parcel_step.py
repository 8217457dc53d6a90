"""The fused parcel step equals its parts, the gas receives exactly what parcels lose, and
the chunked deposition does not depend on the thread count."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import shipped_case

from spraysolver.coupling.deposition import boundary_codes, deposit
from spraysolver.coupling.interpolation import interpolate
from spraysolver.coupling.models import DEPOSITION, INTERPOLATION
from spraysolver.coupling.parcel_step import CHUNK, StepInputs, parcel_step_kernel
from spraysolver.gas.thermo import ENERGY, MOM_X, MOM_Y, RHO, RHO_Y
from spraysolver.materials.air import AIR
from spraysolver.materials.fuels import FUELS, liquid_density, liquid_enthalpy
from spraysolver.simulation import Simulation
from spraysolver.spray.droplet import advance_droplets, resolve_models
from spraysolver.spray.models import droplet_parameters
from spraysolver.spray.parcels import ALIVE, DEAD
from spraysolver.threads import set_threads

FUEL = FUELS["n-heptane"]
CODES = resolve_models("schiller-naumann", "ranz-marshall", "spalding")


def hot_wave(nx: int = 16, ny: int = 12) -> Simulation:
    """A 2D periodic gas with non-uniform density and velocity, heated to ~600 K."""
    case = shipped_case("density-wave-2d", f"mesh.nx={nx}", f"mesh.ny={ny}", "initial.p=1.7e5")
    sim = Simulation(case)
    sim.gas.update_primitives()
    return sim


def parcels(n: int, seed: int = 5) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {
        "x": rng.uniform(0.0, 1.0, n),
        "y": rng.uniform(0.0, 1.0, n),
        "u": rng.normal(0.0, 50.0, n),
        "v": rng.normal(0.0, 50.0, n),
        "d": rng.uniform(2e-6, 40e-6, n),
        "T": rng.uniform(290.0, 330.0, n),
        "count": rng.uniform(1e3, 1e5, n),
        "status": np.full(n, ALIVE, dtype=np.int8),
    }


def run_fused(sim, state, dt, interpolation="linear", deposition="linear"):
    grid_args = sim.grid.geometry
    S = np.zeros_like(sim.gas.source)
    bc = boundary_codes({s: "periodic" for s in ("x_low", "x_high", "y_low", "y_high")})
    inv_volume_dt = 1.0 / (sim.grid.cell_volume * dt)
    kernel = parcel_step_kernel(interpolation, deposition, CODES)
    parcels = tuple(state[k] for k in ("x", "y", "u", "v", "d", "T", "count", "status"))
    droplet = (FUEL.params, AIR.params, droplet_parameters({}))
    kernel(
        StepInputs(
            sim.gas.W,
            sim.gas.thermo,
            S,
            inv_volume_dt,
            grid_args,
            bc,
            (1.5, 1.5),
            dt,
            droplet,
            False,
            0.0,
        ),
        parcels,
    )
    return S


@pytest.mark.parametrize("interpolation", INTERPOLATION.names)
def test_fused_step_equals_interpolate_advance_deposit(interpolation):
    sim, dt = hot_wave(), 2e-5
    fused = parcels(500)
    parts = {k: v.copy() for k, v in fused.items()}
    S = run_fused(sim, fused, dt, interpolation)

    grid_args = sim.grid.geometry
    code = INTERPOLATION.code(interpolation)
    gas = {}
    for k, name in enumerate(("rho", "u", "v", "p", "Y")):
        gas[name] = np.empty(500)
        interpolate(sim.gas.W[k], parts["x"], parts["y"], gas[name], grid_args, code)
    R = (1 - gas["Y"]) * sim.gas.thermo[0] + gas["Y"] * sim.gas.thermo[2]
    T_g = gas["p"] / (gas["rho"] * R)
    exchange = np.empty((5, 500))
    u0, v0, x0, y0 = parts["u"].copy(), parts["v"].copy(), parts["x"].copy(), parts["y"].copy()
    state = (parts["u"], parts["v"], parts["d"], parts["T"])
    seen = (gas["rho"], gas["u"], gas["v"], T_g, gas["p"], gas["Y"])
    model = droplet_parameters({})
    advance_droplets(
        state, parts["count"], seen, dt, FUEL.params, AIR.params, CODES, model, exchange
    )
    expected = np.zeros_like(S)
    bc = boundary_codes({s: "periodic" for s in ("x_low", "x_high", "y_low", "y_high")})
    scale = 1.0 / (sim.grid.cell_volume * dt)
    for k, row in ((RHO, 0), (MOM_X, 1), (MOM_Y, 2), (ENERGY, 3), (RHO_Y, 0)):
        deposit(expected[k], exchange[row] * scale, x0, y0, grid_args, bc, 1, (1.5, 1.5))
    # the same operations in the same order: identical to the last bit
    np.testing.assert_array_equal(S, expected)
    for name in ("u", "v", "d", "T"):
        np.testing.assert_array_equal(fused[name], parts[name])
    np.testing.assert_array_equal(fused["x"], x0 + 0.5 * (u0 + parts["u"]) * dt)
    np.testing.assert_array_equal(fused["y"], y0 + 0.5 * (v0 + parts["v"]) * dt)


@pytest.mark.parametrize("deposition", ["nearest", "linear", "quadratic", "epanechnikov"])
def test_gas_receives_exactly_what_the_parcels_lose(deposition):
    sim, dt = hot_wave(), 1e-3  # long enough for the smallest droplets to vanish
    state = parcels(2000)
    rho_l = liquid_density(300.0, FUEL.params)  # only for the bookkeeping of removed mass

    def liquid(s):
        rho = np.array([liquid_density(t, FUEL.params) for t in s["T"]])
        m = s["count"] * rho * np.pi / 6 * s["d"] ** 3
        h = np.array([liquid_enthalpy(t, FUEL.params) for t in s["T"]])
        e = h + 0.5 * (s["u"] ** 2 + s["v"] ** 2)
        return m.sum(), (m * s["u"]).sum(), (m * s["v"]).sum(), (m * e).sum()

    before = liquid(state)
    S = run_fused(sim, state, dt, deposition=deposition)
    after = liquid(state)
    gained = sim.gas.interior(S).sum(axis=(1, 2)) * sim.grid.cell_volume * dt
    assert (state["status"] == DEAD).any() and rho_l > 0
    np.testing.assert_allclose(gained[RHO], before[0] - after[0], rtol=1e-12)
    np.testing.assert_allclose(gained[RHO_Y], gained[RHO], rtol=0)
    for k, i in ((MOM_X, 1), (MOM_Y, 2), (ENERGY, 3)):
        np.testing.assert_allclose(gained[k], before[i] - after[i], rtol=1e-11)
    assert np.all(state["d"][state["status"] == DEAD] == 0.0)


def chunked_expected(sim, state0, dt, kind, bc, h):
    """The source array the chunked step must give: each chunk's exchanges deposited by
    the serial ``deposit`` into a zeroed array, those arrays added up in chunk order."""
    parts = {k: v.copy() for k, v in state0.items()}
    n = parts["x"].size
    gas = {}
    for k, name in enumerate(("rho", "u", "v", "p", "Y")):
        gas[name] = np.empty(n)
        interpolate(sim.gas.W[k], parts["x"], parts["y"], gas[name], sim.grid.geometry, 1)
    R = (1 - gas["Y"]) * sim.gas.thermo[0] + gas["Y"] * sim.gas.thermo[2]
    seen = (gas["rho"], gas["u"], gas["v"], gas["p"] / (gas["rho"] * R), gas["p"], gas["Y"])
    exchange = np.empty((5, n))
    state = (parts["u"], parts["v"], parts["d"], parts["T"])
    advance_droplets(
        state,
        parts["count"],
        seen,
        dt,
        FUEL.params,
        AIR.params,
        CODES,
        droplet_parameters({}),
        exchange,
    )
    scale = 1.0 / (sim.grid.cell_volume * dt)
    total = np.zeros_like(sim.gas.source)
    for start in range(0, n, CHUNK):
        chunk = slice(start, start + CHUNK)
        part = np.zeros_like(total)
        for k, row in ((RHO, 0), (MOM_X, 1), (MOM_Y, 2), (ENERGY, 3), (RHO_Y, 0)):
            x, y = state0["x"][chunk], state0["y"][chunk]
            deposit(part[k], exchange[row, chunk] * scale, x, y, sim.grid.geometry, bc,
                    DEPOSITION.code(kind), h)  # fmt: skip
        total += part
    return total


@pytest.mark.parametrize(
    ("kind", "sides", "h"),
    [
        ("nearest", "periodic", (1.5, 1.5)),
        ("linear", "periodic", (1.5, 1.5)),
        ("linear", "wall", (1.5, 1.5)),
        ("quadratic", "outflow", (1.5, 1.5)),
        ("epanechnikov", "periodic", (1.5, 2.5)),
        ("epanechnikov", "wall", (1.0, 1.3)),
        ("epanechnikov", "periodic", (2.0, 9.0)),  # wider than the 12 rows: every window is all
        ("epanechnikov", "wall", (2.0, 7.0)),  # folded more than once
    ],
)
@pytest.mark.parametrize("order", ["random", "by cell"])
def test_chunked_deposition_is_the_chunks_added_in_order_for_any_threads(kind, sides, h, order):
    """Several chunks of parcels (random positions, or sorted by cell as the coupled step
    keeps them), every boundary folding, on 1 and 2 threads: the source is, bit for bit, the
    chunks' serial deposits summed in chunk order (so it cannot depend on the thread count),
    and the chunk windows lose nothing at the edges of the mesh."""
    sim, dt = hot_wave(), 2e-5
    state0 = parcels(3 * CHUNK + 1000, seed=11)
    if order == "by cell":
        cell = np.floor(state0["y"] * 12) * 16 + np.floor(state0["x"] * 16)
        key = np.argsort(cell, kind="stable")
        state0 = {k: v[key] for k, v in state0.items()}
    bc = boundary_codes(dict.fromkeys(("x_low", "x_high", "y_low", "y_high"), sides))
    expected = chunked_expected(sim, state0, dt, kind, bc, h)
    kernel = parcel_step_kernel("linear", kind, CODES)
    droplet = (FUEL.params, AIR.params, droplet_parameters({}))
    inv_volume_dt = 1.0 / (sim.grid.cell_volume * dt)
    for threads in (1, 2):
        set_threads(threads)
        state = {k: v.copy() for k, v in state0.items()}
        S = np.zeros_like(sim.gas.source)
        arrays = tuple(state[k] for k in ("x", "y", "u", "v", "d", "T", "count", "status"))
        kernel(
            StepInputs(
                sim.gas.W,
                sim.gas.thermo,
                S,
                inv_volume_dt,
                sim.grid.geometry,
                bc,
                h,
                dt,
                droplet,
                False,
                0.0,
            ),
            arrays,
        )
        np.testing.assert_array_equal(S, expected)
    set_threads(None)
    if order == "by cell" and h[1] < 3:  # cell order keeps the windows to a few rows
        assert kernel.window_rows <= 12 + 4 * (2 * (int(np.ceil(h[1])) + 1) + 2)
