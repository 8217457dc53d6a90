"""Readers of ``fields.nc`` in other processes, holding it open for as long as they like or
polling it, never break the run nor see a half-written record (``spraysolver.output``:
every output is published by copy-then-rename).

Before this scheme, a reader holding the file open (``xr.open_dataset`` in a notebook)
made the run fail at its next output with "NetCDF: HDF error", 4 times out of 4.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import xarray as xr
from helpers import CASES

# density wave on 48 x 48 cells: 26 outputs, ~2-5 s of run on the loaded 2-core VM, so
# that the readers see many versions of the file (the holder opens it after the first)
SETS = ["mesh.nx=48", "mesh.ny=48", "time.end=2.5e-3", "output.interval=1e-4"]

HOLDER = r"""
import json, os, sys, time
import numpy as np, xarray as xr
path, done = sys.argv[1], sys.argv[2]
while not os.path.exists(path):
    time.sleep(0.01)
ds = xr.open_dataset(path)                 # held open across many outputs
n0 = ds.sizes["time"]
while not os.path.exists(done):
    time.sleep(0.05)
rho = ds["rho"].values                     # read lazily, long after the writer moved on
print(json.dumps({"n": n0, "rho_last": rho[-1].tolist(), "time": ds["time"].values.tolist()}))
ds.close()
"""

POLLER = r"""
import json, os, sys, time
import numpy as np, xarray as xr
path, done = sys.argv[1], sys.argv[2]
seen, errors = [], []
while not os.path.exists(path):
    time.sleep(0.01)
while not os.path.exists(done):
    try:
        with xr.open_dataset(path, cache=False) as ds:
            ds = ds.load()
        ok = all(bool(np.isfinite(ds[v].values).all()) for v in ds.data_vars)
        seen.append({"n": ds.sizes["time"], "complete": ok, "t_last": float(ds.time[-1]),
                     "rho_last_sum": float(ds.rho[-1].sum())})
    except Exception as err:
        errors.append(repr(err))
    time.sleep(0.3)
print(json.dumps({"seen": seen, "errors": errors}))
"""


def run_cli(case_dir, out, *extra: str) -> subprocess.CompletedProcess:
    command = [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(case_dir),
        "--out",
        str(out),
        "--quiet",
        *[a for s in SETS for a in ("--set", s)],
        *extra,
    ]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def test_readers_in_other_processes_never_break_the_run_nor_see_partial_records(tmp_path):
    case = CASES / "density-wave-2d"
    reference = tmp_path / "undisturbed"
    assert run_cli(case, reference).returncode == 0

    out, done = tmp_path / "read", tmp_path / "done"
    readers = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(out / "fields.nc"), str(done)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for code in (HOLDER, POLLER, POLLER)
    ]
    try:
        result = run_cli(case, out)
        time.sleep(0.7)  # the pollers read the finished file at least once more
    finally:
        done.touch()
    reports = [r.communicate(timeout=120) for r in readers]
    for r, (_, err) in zip(readers, reports, strict=True):
        assert r.returncode == 0, err
    assert result.returncode == 0, result.stderr
    assert json.loads((out / "run.json").read_text())["status"] == "completed"

    with xr.open_dataset(reference / "fields.nc") as a, xr.open_dataset(out / "fields.nc") as b:
        xr.testing.assert_identical(a.load(), b.load())  # bit-identical to the undisturbed run
        final = b.load()

    # the holder kept the version it opened: complete, and equal to the final file's records
    held = json.loads(reports[0][0])
    n = held["n"]
    assert 1 <= n < final.sizes["time"]
    np.testing.assert_array_equal(held["time"], final.time.values[:n])
    np.testing.assert_array_equal(held["rho_last"], final.rho.values[n - 1])

    # every poll succeeded and saw complete records identical to the final ones
    for report in (json.loads(out_text) for out_text, _ in reports[1:]):
        assert report["errors"] == []
        assert len(report["seen"]) >= 3
        assert report["seen"][-1]["n"] == final.sizes["time"]
        for poll in report["seen"]:
            k = poll["n"] - 1
            assert poll["complete"]
            assert poll["t_last"] == float(final.time[k])
            assert poll["rho_last_sum"] == float(final.rho[k].sum())
    assert not list(out.glob(".*.writing"))  # no version left half-published


SET_POLLER = r"""
import json, os, sys, time
import numpy as np
from spraysolver.analysis.outputs import open_fields
out, done = sys.argv[1], sys.argv[2]
seen, errors = [], []
while not os.path.exists(os.path.join(out, "fields.nc")):
    time.sleep(0.01)
def read():
    try:
        with open_fields(out) as ds:
            ds = ds.load()
        ok = all(bool(np.isfinite(ds[v].values).all()) for v in ds.data_vars)
        seen.append({"n": ds.sizes["time"], "complete": ok, "times": ds.time.values.tolist(),
                     "rho_last_sum": float(ds.rho[-1].sum())})
    except Exception as err:
        errors.append(repr(err))
while not os.path.exists(done):
    read()
    time.sleep(0.05)
read()  # once more after the run: every file finished
print(json.dumps({"seen": seen, "errors": errors}))
"""


def test_readers_of_a_run_split_into_files_see_every_output_so_far(tmp_path):
    """Five outputs per file (26 outputs: six files): a reader holding ``fields.nc`` keeps
    it complete while the run fills it and moves on to the next files, and readers opening
    the whole set again and again (``open_fields``) always see every output so far, in
    order, as the finished files hold them."""
    case = CASES / "density-wave-2d"
    out, done = tmp_path / "read", tmp_path / "done"
    readers = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(path), str(done)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for code, path in ((HOLDER, out / "fields.nc"), (SET_POLLER, out), (SET_POLLER, out))
    ]
    try:
        result = run_cli(case, out, "--set", "output.records_per_file=5")
    finally:
        done.touch()
    reports = [r.communicate(timeout=120) for r in readers]
    for r, (_, err) in zip(readers, reports, strict=True):
        assert r.returncode == 0, err
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.glob("fields*.nc")) == [
        "fields.nc",
        *(f"fields_00000{k}.nc" for k in range(1, 6)),
    ]
    from spraysolver.analysis.outputs import open_fields

    with open_fields(out) as ds:
        final = ds.load()
    assert final.sizes["time"] == 26
    held = json.loads(reports[0][0])
    assert 1 <= held["n"] <= 5  # the first file, as it was when opened
    np.testing.assert_array_equal(held["time"], final.time.values[: held["n"]])
    np.testing.assert_array_equal(held["rho_last"], final.rho.values[held["n"] - 1])
    for report in (json.loads(text) for text, _ in reports[1:]):
        assert report["errors"] == []
        # how many reads fall inside the run depends on the machine's speed (a first
        # open_fields imports dask, over a second): at least one, and the read after it
        assert len(report["seen"]) >= 2 and report["seen"][-1]["n"] == 26
        for poll in report["seen"]:
            k = poll["n"] - 1
            assert poll["complete"] and poll["times"] == final.time.values[: k + 1].tolist()
            assert poll["rho_last_sum"] == float(final.rho[k].sum())
    assert not list(out.glob(".*.writing"))
