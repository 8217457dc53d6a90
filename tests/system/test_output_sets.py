"""Outputs published in files of bounded size (``spraysolver.output``, read back with
``spraysolver.analysis.outputs``): ``fields.nc`` holds the first outputs, then
``fields_000001.nc``, ...; together they hold what one file would, a resumed run continues
them bit for bit (a killed run's extra files included), and ``--overwrite`` replaces all.

Publishing an output copies only the file it goes into, so its cost is bounded by the file's
size, not by the outputs before it (measured by ``benchmarks/output_writing.py``)."""

from __future__ import annotations

import filecmp
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from helpers import CASES, shipped_case

from spraysolver import output
from spraysolver.analysis import plot_fields
from spraysolver.analysis.outputs import open_fields, open_parcels, set_paths
from spraysolver.cli import main
from spraysolver.run.driver import run_simulation
from spraysolver.run.handler import Interrupted
from spraysolver.simulation import Simulation

CASE = CASES / "evaporating-cloud-1d"
# 21 outputs with parcel snapshots, about 2 s of stepping
SMALL = ["mesh.nx=32", "parcels.n_ref=512", "parcels.nx_ref=32", "time.end=1e-3",
         "output.interval=5e-5", "output.parcels=true"]  # fmt: skip
SPLIT = [*SMALL, "output.records_per_file=4"]  # 4 + 4 + 4 + 4 + 4 + 1 outputs
FILES = ["fields.nc", *(f"fields_00000{k}.nc" for k in range(1, 6))]


def run_cli(out: Path, overrides: list[str], *extra: str) -> int:
    argv = ["run", str(CASE), "--out", str(out), "--quiet", *extra]
    return main([*argv, *(a for item in overrides for a in ("--set", item))])


def loaded(ds: xr.Dataset) -> xr.Dataset:
    with ds:
        return ds.load()


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The same run in one file (the default: it fits in 64 MiB) and split four per file."""
    base = tmp_path_factory.mktemp("sets")
    assert run_cli(base / "one", SMALL) == 0
    assert run_cli(base / "split", SPLIT) == 0
    return {"one": base / "one", "split": base / "split"}


def test_a_split_run_holds_every_output_once_in_order(runs):
    split = runs["split"]
    assert [p.name for p in set_paths(split / "fields.nc")] == FILES
    assert [p.name for p in set_paths(split / "parcels.nc")] == [
        n.replace("fields", "parcels") for n in FILES
    ]
    assert [p.name for p in set_paths(runs["one"] / "fields.nc")] == ["fields.nc"]
    counts = []
    for k, path in enumerate(set_paths(split / "fields.nc")):
        with xr.open_dataset(path) as ds:  # each file is a complete CF file on its own
            counts.append(ds.sizes["time"])
            assert ds.attrs["output_file_index"] == k and ds.attrs["Conventions"] == "CF-1.10"
            assert "fields_000001.nc" in ds.attrs["output_files"]
            assert ds.x.attrs["standard_name"] == "projection_x_coordinate"
    assert counts == [4, 4, 4, 4, 4, 1]
    one = loaded(xr.open_dataset(runs["one"] / "fields.nc"))
    whole = loaded(open_fields(split))
    xr.testing.assert_equal(whole, one)  # the numbers; the attributes name the split
    assert np.all(np.diff(whole.time.values) > 0)
    # the documented xarray-only way reads the same
    pattern = xr.open_mfdataset(
        str(split / "fields*.nc"),
        combine="nested",
        concat_dim="time",
        data_vars="minimal",
        coords="minimal",
        compat="override",
    )
    xr.testing.assert_equal(loaded(pattern), one)
    parcels = loaded(open_parcels(split))
    xr.testing.assert_equal(parcels, loaded(xr.open_dataset(runs["one"] / "parcels.nc")))
    with plot_fields.open_fields(split / "fields.nc") as ds:  # the plots draw every output
        assert ds.sizes["time"] == 21


def test_interrupted_split_run_resumes_bit_for_bit(tmp_path, runs):
    """SIGINT after the 7th output (in the second file): the resumed run's files are the
    uninterrupted run's, file by file."""
    calls = []

    def interrupt(sim):
        calls.append(sim.time)
        if len(calls) == 7:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted):
        run_simulation(Simulation(shipped_case(CASE.name, *SPLIT)), tmp_path, on_output=interrupt)
    assert [p.name for p in set_paths(tmp_path / "fields.nc")] == FILES[:2]
    run_simulation(Simulation(shipped_case(CASE.name, *SPLIT)), tmp_path, resume=True)
    assert_same_files(tmp_path, runs["split"])


class _Killed(BaseException):
    """Stands for SIGKILL: no handler of the run sees it (no checkpoint, no status)."""


def test_killed_split_run_resumes_from_an_older_checkpoint(tmp_path, runs):
    """Killed after the 19th output (20 records: files of 4, 4, 4, 4, 4) with its last
    checkpoint after the 14th (15 records): the resumed run continues the 4th file after its
    3rd record, and the 5th file, all of it written after the checkpoint, is written anew."""
    calls = []

    def kill(sim):
        calls.append(sim.time)
        if len(calls) == 19:
            raise _Killed

    every = "output.checkpoint_every=7"  # checkpoints after outputs 7 and 14
    with pytest.raises(_Killed):
        case = shipped_case(CASE.name, *SPLIT, every)
        run_simulation(Simulation(case), tmp_path, on_output=kill)
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "running"
    assert [p.name for p in set_paths(tmp_path / "fields.nc")] == FILES[:5]
    run_simulation(Simulation(shipped_case(CASE.name, *SPLIT, every)), tmp_path, resume=True)
    assert_same_files(tmp_path, runs["split"])


def assert_same_files(out: Path, reference: Path) -> None:
    """The same set of files, each with the same numbers (attributes aside: the case)."""
    for first in ("fields.nc", "parcels.nc"):
        got, want = set_paths(out / first), set_paths(reference / first)
        assert [p.name for p in got] == [p.name for p in want]
        for a, b in zip(got, want, strict=True):
            xr.testing.assert_equal(loaded(xr.open_dataset(a)), loaded(xr.open_dataset(b)))
    assert not list(out.glob(".*.writing"))


def test_overwrite_replaces_every_file_of_a_split_run(tmp_path, capsys):
    assert run_cli(tmp_path, SPLIT) == 0
    capsys.readouterr()
    assert run_cli(tmp_path, SMALL) == 2  # refused: it names the files of the run there
    assert "fields_000005.nc" in capsys.readouterr().err
    assert run_cli(tmp_path, SMALL, "--overwrite") == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["checkpoint.npz", "fields.nc", "parcels.nc", "run.json"]


def test_the_default_file_holds_what_fits_in_its_byte_bound(tmp_path, monkeypatch):
    """Without ``records_per_file`` a file takes records while they fit in ``SET_BYTES``
    (three 2D records of 8 fields on 8 x 8 cells here), so that no output copies more."""
    x = (np.arange(8) + 0.5) / 8
    names = ["rho", "u", "v", "p", "T", "Y_vapor", "liquid_mass_density", "parcels_per_cell"]
    record = 8 * (8 * 64 + 1 + 1)
    monkeypatch.setattr(output, "SET_BYTES", 3 * record + 100)
    writer = output.FieldWriter(tmp_path / "fields.nc", x, x, names, ["gas_mass"], {})
    for k in range(8):
        writer.append(float(k), {n: np.full((8, 8), k + 0.5) for n in names}, {"gas_mass": k})
    sizes = []
    for path in set_paths(tmp_path / "fields.nc"):
        with netCDF4.Dataset(path) as ds:
            sizes.append(len(ds.dimensions["time"]))
    assert sizes == [3, 3, 2]
    with open_fields(tmp_path) as ds:
        np.testing.assert_array_equal(ds.time.values, np.arange(8.0))
        np.testing.assert_array_equal(ds.rho.values[:, 0, 0], np.arange(8) + 0.5)


# a 256^2 density wave: 26 outputs of 3 MiB, four per file, so that publishing an output
# copies up to 12 MiB (tens of ms) and a poller catches the run in the middle of one
WAVE = CASES / "density-wave-2d"
WAVE_SETS = ["mesh.nx=256", "mesh.ny=256", "time.end=5e-4", "output.interval=2e-5",
             "output.records_per_file=4"]  # fmt: skip


def wave_command(out: Path, *extra: str) -> list[str]:
    sets = [a for item in WAVE_SETS for a in ("--set", item)]
    return [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(WAVE),
        "--out",
        str(out),
        "--quiet",
        *sets,
        *extra,
    ]


def kill_while_publishing(out: Path) -> bool:
    """Start the run and SIGKILL it while it writes a new version of a file (a hidden
    ``.*.writing`` copy exists) once it is in its third file; whether it was caught there
    (the copy is still there after the kill)."""
    process = subprocess.Popen(wave_command(out), stderr=subprocess.PIPE, text=True)
    try:
        while process.poll() is None:
            names = os.listdir(out) if out.is_dir() else []
            if "fields_000002.nc" in names and any(n.endswith(".writing") for n in names):
                process.send_signal(signal.SIGKILL)
                break
    finally:
        process.wait(timeout=600)
    return process.returncode == -signal.SIGKILL and any(out.glob(".*.writing"))


def test_kill_9_while_publishing_leaves_every_file_whole_and_resume_is_bit_identical(tmp_path):
    reference = tmp_path / "reference"
    done = subprocess.run(wave_command(reference), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    want = set_paths(reference / "fields.nc")
    assert len(want) == 7  # 26 records, four per file
    for attempt in range(5):  # the poller may miss the copy, which lasts tens of ms
        out = tmp_path / f"killed{attempt}"
        if kill_while_publishing(out):
            break
    else:
        pytest.fail("never caught the run while it published an output")
    got = set_paths(out / "fields.nc")
    assert len(got) >= 3
    for a, b in zip(got, want, strict=False):  # every published file opens, whole
        with xr.open_dataset(a) as part, xr.open_dataset(b) as full:
            n = part.sizes["time"]
            assert n >= 1 and all(np.isfinite(part[v].values).all() for v in part.data_vars)
            xr.testing.assert_identical(part.load(), full.isel(time=slice(0, n)).load())
    resumed = subprocess.run(
        wave_command(out, "--resume"), capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr
    got = set_paths(out / "fields.nc")
    assert [p.name for p in got] == [p.name for p in want]
    for a, b in zip(got, want, strict=True):  # byte for byte
        assert filecmp.cmp(a, b, shallow=False), a.name
    assert not list(out.glob(".*.writing"))
