"""Output safety: unwritable directories, a full disk, and --overwrite."""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
from pathlib import Path

import xarray as xr
from helpers import CASES

from spraysolver.cli import main

CASE = CASES / "evaporating-cloud-1d"
SMALL = ["--set", "mesh.nx=16", "--set", "parcels.n_ref=64", "--set", "parcels.nx_ref=16",
         "--set", "time.end=2e-4", "--set", "output.interval=2e-5"]  # fmt: skip


def test_output_under_a_file_is_refused_and_nothing_is_written(tmp_path, capsys):
    (tmp_path / "file").write_text("not a directory")
    out = tmp_path / "file" / "run"
    assert main(["run", str(CASE), "--out", str(out), *SMALL]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and str(out) in err and "cannot write" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_unwritable_directory_is_refused(capsys):
    out = Path("/proc/spraysolver-output")  # procfs refuses new entries, even to root
    assert main(["run", str(CASE), "--out", str(out), *SMALL]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "cannot write the output here" in err
    assert not out.exists()


def run_with_file_size_limit(out: Path, limit: int, *extra: str) -> subprocess.CompletedProcess:
    """``spraysolver run`` where no file may grow beyond ``limit`` bytes: writes past it fail
    with EFBIG, as writes to a full disk fail with ENOSPC (SIGXFSZ ignored, so that the
    write returns the error instead of killing the process)."""

    def limit_files() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    command = [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(CASE),
        "--out",
        str(out),
        "--quiet",
        *SMALL,
        *extra,
    ]
    return subprocess.run(
        command, capture_output=True, text=True, preexec_fn=limit_files, timeout=600
    )


def test_a_full_disk_fails_the_run_cleanly_and_keeps_the_outputs(tmp_path):
    # 256 cells: each output adds ~16 kB: 41 outputs would pass 500 kB
    result = run_with_file_size_limit(
        tmp_path, 500_000, "--set", "mesh.nx=256", "--set", "output.interval=5e-6"
    )
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.splitlines()) == 1
    assert "not enough space" in result.stderr
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "failed" and "output error" in record["reason"]
    with xr.open_dataset(tmp_path / "fields.nc") as ds:  # still whole and readable
        assert ds.sizes["time"] >= 2
        assert ds["time"].values[-1] <= record["time_s"]


def test_overwrite_replaces_the_whole_previous_run(tmp_path):
    parcels = ["--set", "output.parcels=true"]
    assert main(["run", str(CASE), "--out", str(tmp_path), "--quiet", *SMALL, *parcels]) == 0
    assert (tmp_path / "parcels.nc").exists()
    # a second run without parcel snapshots: the old parcels.nc must not survive beside it
    assert (
        main(
            [
                "run",
                str(CASE),
                "--out",
                str(tmp_path),
                "--quiet",
                "--overwrite",
                *SMALL,
                "--set",
                "seed=9",
            ]
        )
        == 0
    )
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["checkpoint.npz", "fields.nc", "run.json"]
    with xr.open_dataset(tmp_path / "fields.nc") as ds:
        assert ds.attrs["seed"] == 9


def test_overwrite_that_writes_nothing_keeps_the_previous_run(tmp_path):
    assert main(["run", str(CASE), "--out", str(tmp_path), "--quiet", *SMALL]) == 0
    before = (tmp_path / "fields.nc").read_bytes()
    # files limited to 1 kB: the new run cannot even write its first output
    result = run_with_file_size_limit(tmp_path, 1000, "--overwrite")
    assert result.returncode == 1, result.stderr
    assert (tmp_path / "fields.nc").read_bytes() == before
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "completed"
    assert not (tmp_path / ".replaced-run").exists()
