"""The two-way coupled step: conservation, one-way coupling, frozen mass, reruns."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from helpers import case_from_dict, interior, simulate

from spraysolver.case.errors import ConfigError
from spraysolver.coupling.models import DEPOSITION
from spraysolver.run.driver import run_simulation
from spraysolver.simulation import Simulation
from spraysolver.spray.spray import liquid_totals

DEPOSITIONS = DEPOSITION.names

# Relative round-off budget of a whole run: each step adds a few ulps (1e-16) of the totals
# to the drift (a random walk over ~100-300 steps stays far below 1e-12); the issue's
# requirement is 1e-10.
CONSERVED = 1e-10


def spray_box(dim: int = 1, walls: bool = False, **spray) -> dict:
    """A closed box (periodic or walled) of hot moving air with an evaporating, heating,
    moving polydisperse cloud; ``spray`` overrides keys of the [spray] table."""
    side = "wall" if walls else "periodic"
    mesh = {"dim": dim, "nx": 24, "x": [0.0, 0.02]}
    boundary = {"x_low": side, "x_high": side}
    cloud = {
        "loading": 0.2, "x": [0.004, 0.012],
        "profile_x": {"type": "fourier", "cos": [-0.6]},
        "size": {"type": "rosin-rammler", "x_char": 15e-6, "q": 3.0, "d_min": 4e-6,
                 "d_max": 40e-6},
        "u": -30.0, "T": 300.0,
    }  # fmt: skip
    if dim == 2:
        mesh.update(ny=12, y=[0.0, 0.01])
        boundary.update(y_low=side, y_high=side)
        cloud.update(y=[0.002, 0.008], v=20.0)
    table = {"fuel": "n-decane", "cloud": [cloud], **spray}
    return {
        "seed": 5,
        "mesh": mesh,
        "time": {"end": 4e-4, "cfl": 0.5},
        "initial": {
            "type": "uniform",
            "rho": 0.5,
            "u": 20.0,
            "v": 10.0 if dim == 2 else 0.0,
            "T": 900.0,
        },
        "boundary": boundary,
        "spray": table,
        "parcels": {"rule": "fixed-total", "n_ref": 400, "sampling": "random"},
    }


NOZZLE = {
    "type": "point", "position": [0.01], "direction": [1.0], "speed": 10.0,
    "mass_flow_rate": 1.0, "duration": 1e-4, "size": {"type": "monodisperse", "d": 1e-5},
}  # fmt: skip
"""A point injector in ``spray_box(1)``; variations of it are refused."""
AWAY = {k: v for k, v in NOZZLE.items() if k != "position"}


def totals(sim) -> np.ndarray:
    """Gas + liquid mass, momentum and total energy of a simulation."""
    s = sim.series()
    keys = ["total_mass", "momentum_x", "total_energy"]
    keys += ["momentum_y"] if sim.grid.dim == 2 else []
    return np.array([s[k] for k in keys])


def with_coupling(raw: dict, **coupling) -> dict:
    raw["coupling"] = coupling
    return raw


@pytest.mark.parametrize("deposition", DEPOSITIONS)
@pytest.mark.parametrize("dim", [1, 2])
def test_periodic_box_conserves_mass_momentum_energy(dim, deposition):
    raw = with_coupling(spray_box(dim), deposition=deposition)
    sim = simulate(case_from_dict(raw), end=0.0)
    before = totals(sim)
    sim.advance_to(raw["time"]["end"])
    after = totals(sim)
    liquid = sim.series()["liquid_mass"]
    # the run did exchange a lot: a third or more of the liquid evaporated
    assert liquid < 0.8 * raw["spray"]["cloud"][0]["loading"] * 0.008 * (0.006 if dim == 2 else 1)
    assert sim.series()["vapor_mass"] > 0.0
    # relative to each total; momenta relative to at least mass x the 20 m/s gas speed
    scale = np.abs(before)
    scale[1:] = np.maximum(scale[1:], before[0] * 20.0)
    assert np.all(np.abs(after - before) <= CONSERVED * scale), (after - before) / scale


@pytest.mark.parametrize("deposition", DEPOSITIONS)
def test_walled_box_conserves_mass_and_energy(deposition):
    # reflecting walls: specular reflection keeps the parcels' kinetic energy; the gas
    # momentum is changed by the wall pressure, so only mass and energy are conserved
    raw = with_coupling(spray_box(2, walls=True), deposition=deposition)
    sim = simulate(case_from_dict(raw), end=0.0)
    before = totals(sim)[[0, 2]]
    sim.advance_to(raw["time"]["end"])
    after = totals(sim)[[0, 2]]
    np.testing.assert_allclose(after, before, rtol=CONSERVED, atol=0)


def test_one_way_coupling_leaves_the_gas_untouched():
    two = simulate(case_from_dict(spray_box(1)))
    one = simulate(case_from_dict(with_coupling(spray_box(1), two_way=False)))
    alone = spray_box(1)
    del alone["spray"], alone["parcels"]
    gas_only = simulate(case_from_dict(alone))
    # the same gas steps (the spray limits are off), so the gas is identical to the bit
    np.testing.assert_array_equal(interior(one), interior(gas_only))
    assert not np.array_equal(interior(two), interior(gas_only))
    # and the droplets still evaporate in the one-way run (they just do not act back)
    assert (
        one.series()["liquid_mass"]
        < 0.9 * simulate(case_from_dict(spray_box(1)), end=0.0).series()["liquid_mass"]
    )


def test_no_evaporation_keeps_the_liquid_mass_exactly():
    raw = spray_box(2, evaporation="none")
    sim = simulate(case_from_dict(raw), end=0.0)
    m0 = sim.spray.masses().copy()
    T0 = sim.spray.parcels.T.copy()
    sim.advance_to(raw["time"]["end"])
    p = sim.spray.parcels
    assert p.n == m0.size  # nobody vanished (closed periodic box)
    # T changed (so rho_l(T) and d changed) but the mass of every parcel did not: each
    # step recomputes d from the frozen mass, exact up to the cube / cube-root round trip,
    # a few ulps (2 ulps = 4.4e-16) per step
    assert np.max(np.abs(p.T - T0)) > 50.0
    np.testing.assert_allclose(sim.spray.masses(), m0, rtol=4.4e-16 * sim.steps, atol=0)
    assert sim.series()["vapor_mass"] == 0.0


def test_same_case_and_seed_give_bit_identical_fields(tmp_path):
    import xarray as xr

    raw = with_coupling(spray_box(2), deposition="quadratic")
    data = []
    for k in range(2):
        run_simulation(Simulation(case_from_dict(raw)), tmp_path / f"run{k}")
        with xr.open_dataset(tmp_path / f"run{k}" / "fields.nc") as ds:
            data.append(ds.load())
    xr.testing.assert_identical(data[0], data[1])
    other = dict(raw, seed=6)
    run_simulation(Simulation(case_from_dict(other)), tmp_path / "other")
    with xr.open_dataset(tmp_path / "other" / "fields.nc") as ds:
        assert not np.array_equal(ds["Y_vapor"].values, data[0]["Y_vapor"].values)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"evaporation": "d2-law"}, "spray.d2_rate"),
        ({"fuel": "custom"}, "spray.custom_fuel"),
        ({"cloud": []}, "spray"),
        ({"injector": [{**NOZZLE, "type": "volume"}]}, "spray.injector[0].position"),
        ({"injector": [{**NOZZLE, "x": [0.0, 0.01]}]}, "spray.injector[0].x"),
        ({"injector": [AWAY]}, "spray.injector[0].position"),
        ({"injector": [{**AWAY, "type": "volume", "x": [0.0, 0.03]}]}, "spray.injector[0].x"),
    ],
)
def test_inconsistent_spray_tables_are_refused(change, key):
    raw = spray_box(1)
    raw["spray"].update(change)
    with pytest.raises(ConfigError) as err:
        case_from_dict(raw)
    assert err.value.key == key


@pytest.mark.parametrize(
    "parcels",
    [
        {"n_ref": 1e308, "nx_ref": 1},  # N overflows to inf
        {"rule": "power", "exponent": 1e6, "nx_ref": 2},  # (nx/nx_ref)^(d+b) overflows
        {"n_ref": 1e13},  # finite, but would not fit in memory
    ],
)
def test_parcel_numbers_that_cannot_exist_are_refused(parcels):
    raw = spray_box(1)
    raw["parcels"] = {**raw["parcels"], "rule": "fixed-per-cell", **parcels}
    with pytest.raises(ConfigError) as err:
        case_from_dict(raw)
    assert err.value.key == "parcels.n_ref"


def test_parcel_keys_without_a_spray_are_refused():
    raw = spray_box(1)
    del raw["spray"]
    with pytest.raises(ConfigError) as err:
        case_from_dict(raw)
    assert err.value.key == "parcels"


def test_parcel_snapshots_are_a_ragged_array_of_every_output(tmp_path):
    import xarray as xr

    raw = spray_box(2)
    raw["output"] = {"interval": 1e-4, "parcels": True}
    counts = []
    sim = Simulation(case_from_dict(raw))
    run_simulation(sim, tmp_path, on_output=lambda s: counts.append(s.spray.parcels.n))
    with xr.open_dataset(tmp_path / "parcels.nc") as ds:
        rows = ds["row_size"].values
        assert list(ds["time"].values) == pytest.approx([0.0, 1e-4, 2e-4, 3e-4, 4e-4])
        assert list(rows[1:]) == counts and rows[0] == 400  # 400 parcels at t = 0
        assert ds["parcel_d"].size == rows.sum()
        assert ds["parcel_d"].attrs["units"] == "m"
        last = slice(rows[:-1].sum(), None)
        np.testing.assert_array_equal(ds["parcel_d"].values[last], sim.spray.parcels.d)


# values below the acoustic step (CFL 0.5 at c + |u| ~ 620 m/s) for these droplets
@pytest.mark.parametrize(("limit", "value"), [("parcel_cfl", 0.01), ("lifetime_fraction", 0.05)])
def test_spray_time_step_limits_hold_and_are_reported(tmp_path, limit, value):
    import json

    raw = spray_box(1)
    raw["time"][limit] = value
    sim = Simulation(case_from_dict(raw))
    worst = []

    def check():  # before every step: what the limit promises for the coming step
        dt, _ = sim.stable_dt()
        p = sim.spray.parcels
        if limit == "parcel_cfl":
            worst.append(np.max(np.abs(p.u)) * dt / sim.grid.dx)
        elif sim.steps > 0:  # the lifetime is known after the first step
            worst.append(dt / sim.coupler.lifetime)

    original = sim.step

    def step(dt):
        check()
        original(dt)

    sim.step = step
    run_simulation(sim, tmp_path)
    assert max(worst) <= value * (1 + 1e-12)
    name = limit.replace("_cfl", "-cfl").replace("_fraction", "")
    limits = json.loads((tmp_path / "run.json").read_text())["dt_limits"]
    assert limits[name] > 0  # the spray limit did set steps
    assert sum(limits.values()) == sim.steps


def test_ballistic_injector_penetration_and_injected_mass():
    # a point injector into still gas, no drag, heat or evaporation: parcel k flies at the
    # injection speed from its release time, so the liquid is spread evenly between the
    # nozzle and the tip at speed * t, and 95 % of it lies within 0.95 speed t
    speed, rate = 40.0, 2.0
    raw = {
        "mesh": {"dim": 1, "nx": 50, "x": [0.0, 0.1]},
        "time": {"end": 1e-3},
        "initial": {"type": "uniform", "rho": 1.2, "T": 300.0},
        "boundary": {"x_low": "wall", "x_high": "outflow"},
        "spray": {"drag": "none", "heat": "none", "evaporation": "none",
                  "injector": [{"type": "point", "position": [0.01], "direction": [1.0],
                                "speed": speed, "mass_flow_rate": rate, "duration": 2e-3,
                                "size": {"type": "monodisperse", "d": 20e-6}}]},
        "parcels": {"rule": "fixed-total", "n_ref": 4000, "sampling": "lattice"},
    }  # fmt: skip
    sim = Simulation(case_from_dict(raw))
    for t in (2.5e-4, 5e-4, 1e-3):
        sim.advance_to(t)
        s = sim.series()
        parcel_mass = rate * 2e-3 / 4000
        # released mass never lags rate * t by more than half a parcel (spray.injectors.Injector)
        assert abs(s["injected_mass"] - rate * t) <= 0.5 * parcel_mass * (1 + 1e-9)
        assert s["liquid_mass"] == pytest.approx(s["injected_mass"], rel=1e-12)
        # a parcel enters at the start of the step it is due in: <= one step of flight
        # (speed * dt ~ 0.2 mm at this CFL) plus one parcel spacing (speed * 0.5 us)
        dt = sim.stable_dt()[0]
        assert abs(s["penetration"] - 0.95 * speed * t) <= speed * (dt + 0.5e-6)


@pytest.mark.parametrize("deposition", DEPOSITIONS)
@pytest.mark.parametrize("dim", [1, 2])
def test_volume_injector_adds_exactly_what_it_releases(dim, deposition):
    # a periodic box fed by a smooth distributed source of monodisperse droplets: gas +
    # liquid change by exactly the mass, momentum and energy the injector released
    raw = with_coupling(spray_box(dim), deposition=deposition)
    injector = {
        "type": "volume",
        "x": [0.002, 0.018],
        "profile_x": {"type": "fourier", "cos": [-1.0]},
        "direction": [1.0, 1.0] if dim == 2 else [1.0],
        "speed": 5.0,
        "mass_flow_rate": 0.4 if dim == 2 else 50.0,  # about 1 kg m-3 of liquid over the region
        "duration": 3e-4,
        "T": 310.0,
        "size": {"type": "monodisperse", "d": 15e-6},
    }
    if dim == 2:
        injector.update(y=[0.001, 0.009], profile_y={"type": "fourier", "sin": [0.5]})
    raw["spray"] = {"fuel": "n-decane", "injector": [injector]}
    case = case_from_dict(raw)
    assert case_from_dict(tomllib.loads(case.to_toml())) == case  # the resolved case loads back
    sim = simulate(case, end=0.0)
    before = totals(sim)
    sim.advance_to(raw["time"]["end"])
    after = totals(sim)
    tally = sim.spray.injected
    assert tally.parcels == 400 and sim.series()["vapor_mass"] > 0.0  # all released, evaporating
    # specific energy of one injected droplet (all alike: same d, T and velocity)
    u_inj = 5.0 / np.sqrt(2.0) if dim == 2 else 5.0
    v_inj = u_inj if dim == 2 else 0.0
    droplet = [np.array([value]) for value in (15e-6, 310.0, u_inj, v_inj, 1.0)]
    one = liquid_totals(*droplet, sim.spray.fuel_params)
    released = [tally.mass, tally.momentum_x, tally.mass * one[3] / one[0]]
    released += [tally.momentum_y] if dim == 2 else []
    assert tally.momentum_x == pytest.approx(tally.mass * u_inj, rel=1e-13)
    scale = np.abs(before)
    scale[1:] = np.maximum(scale[1:], before[0] * 20.0)  # momenta: at least mass x 20 m/s
    change = after - before - np.array(released)
    assert np.all(np.abs(change) <= CONSERVED * scale), change / scale
