"""The CF attributes that ``fields.nc`` and ``parcels.nc`` must carry, checked with
cf_xarray (which finds axes and coordinates the way CF clients do) and, where it is
installed, with the IOOS ``compliance-checker`` (a development tool, not a dependency).

The one rule the files do not follow is CF's time reference (``"s since <date>"``):
``time`` is plain seconds of simulated time, because a laboratory simulation has no
calendar date and a reference would make xarray decode the times into datetimes
(``docs/theory.md``, "Output files and CF"). The checker's messages about it are the only
ones allowed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cf_xarray  # noqa: F401  (registers the .cf accessor)
import numpy as np
import pytest
import xarray as xr
from helpers import CASES

from spraysolver.cli import main

RUNS = {
    "1d": ("sod-shock-tube", ["mesh.nx=40"]),
    "2d": ("density-wave-2d", ["mesh.nx=8", "mesh.ny=6", "time.end=5e-4"]),
    "spray": ("evaporating-cloud-1d", ["mesh.nx=16", "time.end=4e-4", "output.parcels=true",
                                       "parcels.n_ref=256", "parcels.nx_ref=16"]),
}  # fmt: skip

TIME_RULE = ("time must be in a valid units format", "does not have correct time units")
"""compliance-checker's messages about the time reference (sections 3.1 and 4.4)."""


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("cf")
    out = {}
    for key, (case, sets) in RUNS.items():
        argv = ["run", str(CASES / case), "--out", str(base / key), "--quiet"]
        for item in sets:
            argv += ["--set", item]
        assert main(argv) == 0
        out[key] = base / key
    return out


def test_fields_nc_cf_attributes(runs):
    for key in ("1d", "2d", "spray"):
        with xr.open_dataset(runs[key] / "fields.nc") as ds:
            assert ds.attrs["Conventions"] == "CF-1.10"
            assert "spraysolver" in ds.attrs["history"]
            t = ds["time"]
            assert t.dtype == np.float64  # seconds, not decoded into datetimes
            assert {k: t.attrs[k] for k in ("units", "standard_name", "axis")} == {
                "units": "s",
                "standard_name": "time",
                "axis": "T",
            }
            assert ds.x.attrs["standard_name"] == "projection_x_coordinate"
            # cf_xarray finds the axes and the time coordinate, and x/y are not taken for
            # longitude/latitude
            axes = {"T": ["time"], "X": ["x"]} | ({"Y": ["y"]} if key == "2d" else {})
            assert ds.cf.axes == axes
            assert ds.cf.coordinates == {"time": ["time"]}
            assert ds.cf["air_density"].name == "rho" and ds.cf["air_pressure"].name == "p"
            assert ds.T.attrs["standard_name"] == "air_temperature"
            assert ds.T.attrs["units_metadata"] == "temperature: on_scale"
            assert ds.n_parcels.dtype == np.int32
            if key == "2d":
                assert ds.cf["y_wind"].name == "v"
                assert ds.y.attrs["standard_name"] == "projection_y_coordinate"
            if key == "spray":
                assert ds.n_parcels.values[0] == 256  # a count, stored exactly


def test_parcels_nc_is_a_point_dsg(runs):
    with xr.open_dataset(runs["spray"] / "parcels.nc") as ds:
        assert ds.attrs["featureType"] == "point" and "history" in ds.attrs
        assert ds.row_size.dtype == np.int32
        assert int(ds.row_size.sum()) == ds.sizes["parcel"]
        # every parcel row has its time and position as coordinates (CF-1.8 section 9)
        assert {"parcel_time", "parcel_x"} <= set(ds.parcel_d.coords)
        # one time axis, the snapshots' (two would make ds.cf["T"] ambiguous and raise)
        assert ds.cf.axes == {"T": ["time"], "X": ["parcel_x"]}
        assert ds.cf["T"].name == "time" and ds.cf["time"].name == "time"
        assert "standard_name" not in ds.parcel_time.attrs and ds.parcel_time.units == "s"
        starts = np.concatenate([[0], np.cumsum(ds.row_size.values)[:-1]])
        np.testing.assert_array_equal(ds.parcel_time.values[starts], ds.time.values)
        for k, (start, n) in enumerate(zip(starts, ds.row_size.values, strict=True)):
            assert (ds.parcel_time.values[start : start + n] == ds.time.values[k]).all()


def checker() -> str:
    path = shutil.which("compliance-checker", path=str(Path(sys.executable).parent))
    if path is None:
        pytest.skip("compliance-checker is not installed (pip install compliance-checker)")
    return path


@pytest.mark.parametrize(
    "name", ["1d/fields.nc", "2d/fields.nc", "spray/fields.nc", "spray/parcels.nc"]
)
def test_compliance_checker_reports_only_the_time_reference(runs, name):
    done = subprocess.run(
        [
            checker(),
            "--test=cf:1.8",
            "-f",
            "json",
            "-o",
            "-",
            str(runs[name.split("/")[0]] / name.split("/")[1]),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    report = json.loads(done.stdout)["cf:1.8"]
    errors = [m for item in report["high_priorities"] for m in item["msgs"]]
    warnings = [m for item in report["medium_priorities"] for m in item["msgs"]]
    assert errors and all(any(rule in m for rule in TIME_RULE) for m in errors), errors
    # the files say CF-1.10, which the cf:1.8 suite flags; nothing else
    assert all("Conventions" in m for m in warnings), warnings
