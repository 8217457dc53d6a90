"""Run outputs: fields.nc (DESIGN.md names and CF attributes), run.json, failures, reruns."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
import xarray as xr
from helpers import CASES

from spraysolver.case.load import load_case, validate_case
from spraysolver.cli import main
from spraysolver.run.driver import run_simulation
from spraysolver.simulation import Simulation

GAS_FIELDS = {"rho": "kg m-3", "u": "m s-1", "p": "Pa", "T": "K", "Y_vapor": "1"}
LIQUID_FIELDS = {"liquid_mass_density": "kg m-3", "parcels_per_cell": "1"}
SERIES = ["gas_mass", "liquid_mass", "total_mass", "momentum_x", "total_energy", "n_parcels"]
GLOBAL_ATTRS = [
    "Conventions", "spraysolver_version", "case_toml", "seed", "dx", "parcel_rule",
    "n_parcels_target",
]  # fmt: skip


def run_cli(case: str, out, *sets: str) -> int:
    args = ["run", str(CASES / case), "--out", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    return main(args)


def test_fields_nc_1d_variables_attributes_and_times(tmp_path):
    assert run_cli("sod-shock-tube", tmp_path, "mesh.nx=50") == 0
    with xr.open_dataset(tmp_path / "fields.nc", cache=False) as ds:
        assert set(ds.dims) == {"time", "x"}
        np.testing.assert_allclose(ds.time, np.linspace(0.0, 6e-4, 11), rtol=1e-12, atol=0)
        assert ds.time.attrs["units"] == "s" and ds.x.attrs["units"] == "m"
        np.testing.assert_allclose(ds.x, (np.arange(50) + 0.5) / 50)
        for name, units in {**GAS_FIELDS, **LIQUID_FIELDS}.items():
            assert ds[name].dims == ("time", "x")
            assert ds[name].attrs["units"] == units and ds[name].attrs["long_name"]
        assert "v" not in ds and "momentum_y" not in ds
        for name in SERIES:
            assert ds[name].dims == ("time",) and ds[name].attrs["long_name"]
        assert ds.gas_mass.attrs["units"] == "kg m-2"  # 1D totals are per m2 of cross-section
        for attr in GLOBAL_ATTRS:
            assert attr in ds.attrs
        assert ds.attrs["Conventions"] == "CF-1.10"
        assert ds.attrs["dx"] == pytest.approx(0.02)
        # the diagnostics agree with the fields: mass = sum(rho) dx, ideal-gas law holds
        np.testing.assert_allclose(ds.gas_mass, ds.rho.sum("x") * 0.02, rtol=1e-13)
        np.testing.assert_allclose(ds.total_mass, ds.gas_mass + ds.liquid_mass, rtol=0)
        R = 8.314462618 / 0.0289647
        np.testing.assert_allclose(ds.p, ds.rho * R * ds.T, rtol=1e-13)
        # the embedded case is the full resolved case: it validates back to the same case
        embedded = validate_case(tomllib.loads(ds.attrs["case_toml"]), "<case_toml>")
        assert embedded == load_case(CASES / "sod-shock-tube", ["mesh.nx=50"])
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "completed" and record["time_s"] == 6e-4 and record["steps"] > 0


def test_fields_nc_2d_has_v_y_and_momentum_y(tmp_path):
    assert run_cli("density-wave-2d", tmp_path, "mesh.nx=8", "mesh.ny=6", "time.end=5e-4") == 0
    with xr.open_dataset(tmp_path / "fields.nc", cache=False) as ds:
        assert ds.rho.dims == ("time", "y", "x") and ds.v.attrs["units"] == "m s-1"
        assert ds.y.size == 6 and ds.attrs["dy"] == pytest.approx(1 / 6)
        assert ds.momentum_y.attrs["units"] == "kg m s-1 m-1"  # per metre of depth in 2D
        np.testing.assert_allclose(ds.momentum_y, (ds.rho * ds.v).sum(("x", "y")) / 48, rtol=1e-13)


def test_fields_nc_is_complete_and_readable_after_every_output(tmp_path):
    """Between outputs the file is closed: a reader sees every record written so far."""
    case = load_case(CASES / "sod-shock-tube", ["mesh.nx=40"])
    seen = []

    def read_back(sim: Simulation) -> None:
        with xr.open_dataset(tmp_path / "fields.nc", cache=False) as ds:
            seen.append(ds.time.size)
            assert float(ds.time[-1]) == sim.time
            np.testing.assert_array_equal(ds.rho[-1], sim.fields()["rho"][0])
        assert json.loads((tmp_path / "run.json").read_text())["status"] == "running"

    run_simulation(Simulation(case), tmp_path, on_output=read_back)
    assert seen == list(range(2, 12))


def copy_case(name: str, tmp_path, *edits: tuple[str, str]):
    """A copy of a shipped case directory (its case.toml only), with text replacements."""
    case_dir = tmp_path / name
    case_dir.mkdir()
    text = (CASES / name / "case.toml").read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    (case_dir / "case.toml").write_text(text)
    return case_dir


def test_blow_up_fails_with_reason_and_keeps_outputs(tmp_path, capsys):
    # a fixed step ~7x the stable one: the state turns non-physical within a few steps
    case_dir = copy_case(
        "sod-shock-tube", tmp_path, ("cfl = 0.8", "dt = 3.0e-4"), ("interval = 6.0e-5", "")
    )
    out = tmp_path / "out"
    assert main(["run", str(case_dir), "--out", str(out), "--quiet", "--set", "mesh.nx=50"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "run failed" in err and "non-physical gas state" in err
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and "step" in record["reason"]
    with xr.open_dataset(out / "fields.nc", cache=False) as ds:
        assert ds.time.size >= 1 and float(ds.time[0]) == 0.0


def test_rerun_with_overwrite_is_bit_identical(tmp_path):
    case_dir = copy_case("density-wave-2d", tmp_path)
    sets = ["--set", "mesh.nx=16", "--set", "mesh.ny=16", "--set", "time.end=5e-4"]
    assert main(["run", str(case_dir), "--quiet", *sets]) == 0
    with xr.open_dataset(case_dir / "output" / "fields.nc", cache=False) as ds:
        first = ds.load()
    assert main(["run", str(case_dir), "--quiet", "--overwrite", *sets]) == 0
    with xr.open_dataset(case_dir / "output" / "fields.nc", cache=False) as ds:
        xr.testing.assert_identical(first, ds.load())
