"""The state check before every step names the first non-physical cell and variable."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import shipped_case

from spraysolver.run.driver import run_simulation
from spraysolver.simulation import RunFailure, Simulation


def sim_2d() -> Simulation:
    return Simulation(shipped_case("density-wave-2d", "mesh.nx=8", "mesh.ny=6"))


def test_negative_pressure_is_named_with_cell_and_position():
    sim = sim_2d()
    U = sim.gas.interior(sim.gas.U)
    U[3, 4, 2] = 0.1 * (0.5 * U[1, 4, 2] ** 2 / U[0, 4, 2])  # energy below kinetic: p < 0
    with pytest.raises(RunFailure) as err:
        sim.stable_dt()
    message = str(err.value)
    assert "p = -" in message and "cell (i=2, j=4)" in message
    assert f"x = {sim.grid.x_centres[2]:.6g} m" in message and "step 0" in message


def test_negative_density_and_pressure_together_are_caught():
    """rho < 0 with p < 0 gives a real sound speed (gamma p / rho > 0): checked explicitly."""
    sim = sim_2d()
    sim.gas.interior(sim.gas.U)[:, 1, 5] *= -1.0
    with pytest.raises(RunFailure, match=r"rho = -[0-9.]+ in cell \(i=5, j=1\)"):
        sim.stable_dt()


def test_non_finite_state_is_caught():
    sim = sim_2d()
    sim.gas.interior(sim.gas.U)[2, 0, 0] = np.nan
    with pytest.raises(RunFailure, match=r"cell \(i=0, j=0\)"):
        sim.stable_dt()


def small_spray() -> Simulation:
    """evaporating-cloud-1d on 16 cells with 64 parcels."""
    overrides = ("mesh.nx=16", "parcels.n_ref=64", "parcels.nx_ref=16")
    return Simulation(shipped_case("evaporating-cloud-1d", *overrides))


def test_non_finite_parcel_is_named_with_index_and_position():
    sim = small_spray()
    sim.spray.parcels.T[17] = np.nan
    with pytest.raises(RunFailure) as err:
        sim.stable_dt()
    x = sim.spray.parcels.x[17]
    assert f"T = nan in parcel 17 (x = {x:.6g} m)" in str(err.value)


def test_a_failed_run_dumps_the_last_good_state(tmp_path):
    import json

    import xarray as xr

    sim = small_spray()
    original = sim.step

    def step(dt):  # the 30th step produces a negative pressure in cell 3
        original(dt)
        if sim.steps == 30:
            sim.gas.interior(sim.gas.U)[3, 0, 3] = -1.0

    sim.step = step
    with pytest.raises(RunFailure, match="last_good.nc"):
        run_simulation(sim, tmp_path)
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "failed" and "p = -" in record["reason"]
    with xr.open_dataset(tmp_path / "last_good.nc") as ds:
        # the state at the start of step 30, the step that went bad (run.json's time is
        # its end)
        assert 0.0 < ds["time"].values[0] < record["time_s"]
        assert np.all(ds["p"].values > 0.0) and np.all(np.isfinite(ds["rho"].values))
    with xr.open_dataset(tmp_path / "fields.nc") as ds:
        assert ds.sizes["time"] >= 1  # what was written stays readable
