"""Checkpoints, interruptions and resumed runs: the continued output equals an uninterrupted
run's bit for bit, with no duplicated or missing times."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import CASES, shipped_case

from spraysolver.cli import main
from spraysolver.run.driver import run_simulation
from spraysolver.run.handler import Interrupted
from spraysolver.simulation import Simulation

CASE = CASES / "evaporating-cloud-1d"
# about 2 s of stepping after compilation, 20 outputs with parcel snapshots
SMALL = ["mesh.nx=32", "parcels.n_ref=512", "parcels.nx_ref=32", "time.end=1e-3",
         "output.interval=5e-5", "output.parcels=true"]  # fmt: skip


def sets(overrides: list[str]) -> list[str]:
    return [arg for item in overrides for arg in ("--set", item)]


def load(out: Path, name: str) -> xr.Dataset:
    with xr.open_dataset(out / name) as ds:
        return ds.load()


def assert_same_run(out: Path, reference: Path) -> None:
    """Every variable of fields.nc and parcels.nc identical, times strictly increasing."""
    for name in ("fields.nc", "parcels.nc"):
        got, want = load(out, name), load(reference, name)
        assert np.all(np.diff(got["time"].values) > 0)  # no duplicated or missing times
        xr.testing.assert_identical(got, want)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reference")
    assert main(["run", str(CASE), "--out", str(out), "--quiet", *sets(SMALL)]) == 0
    return out


def test_interrupted_in_process_run_resumes_to_the_same_result(tmp_path, reference):
    sim = Simulation(shipped_case("evaporating-cloud-1d", *SMALL))
    calls = []

    def interrupt_after_three_outputs(s):
        calls.append(s.time)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGINT)  # handled: the run stops after one step

    with pytest.raises(Interrupted) as stop:
        run_simulation(sim, tmp_path, on_output=interrupt_after_three_outputs)
    assert stop.value.signal == signal.SIGINT
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "interrupted" and "SIGINT" in record["reason"]
    assert calls[-1] < record["time_s"] < calls[-1] + 5e-5  # stopped between two outputs
    resumed = Simulation(shipped_case("evaporating-cloud-1d", *SMALL))
    run_simulation(resumed, tmp_path, resume=True)
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "completed"
    assert_same_run(tmp_path, reference)


def start(out: Path, *extra: str) -> subprocess.Popen:
    command = [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(CASE),
        "--out",
        str(out),
        "--quiet",
        *sets(SMALL),
        *extra,
    ]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_outputs(out: Path, process: subprocess.Popen, outputs: int) -> None:
    """Poll run.json until the run has passed ``outputs`` outputs (compilation may come
    first on a cold cache)."""
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        try:
            record = json.loads((out / "run.json").read_text())
        except (OSError, ValueError):
            record = {}
        if record.get("time_s", 0.0) >= outputs * 5e-5:
            return
        time.sleep(0.02)
    raise AssertionError("the run did not get going")


def test_sigkill_leaves_readable_outputs_and_a_usable_checkpoint(tmp_path, reference):
    process = start(tmp_path)
    wait_for_outputs(tmp_path, process, 4)
    process.kill()  # SIGKILL: no handler runs
    process.wait()
    with xr.open_dataset(tmp_path / "fields.nc") as ds:  # the outputs so far are readable
        assert ds.sizes["time"] >= 4
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "running"
    assert (
        main(["run", str(CASE), "--out", str(tmp_path), "--quiet", "--resume", *sets(SMALL)]) == 0
    )
    assert_same_run(tmp_path, reference)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_sigint_and_sigterm_checkpoint_and_resume(tmp_path, reference, sig):
    process = start(tmp_path)
    wait_for_outputs(tmp_path, process, 3)
    process.send_signal(sig)
    _, err = process.communicate(timeout=120)
    assert process.returncode == (130 if sig == signal.SIGINT else 143)  # SIGHUP as SIGTERM
    assert "interrupted" in err and "--resume" in err and len(err.splitlines()) == 1
    assert f"stopped by {signal.Signals(sig).name}" in err
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "interrupted"
    assert record["time_s"] < 1e-3  # it did stop before the end
    resumed = start(tmp_path, "--resume")
    assert resumed.wait(timeout=600) == 0, resumed.communicate()
    assert_same_run(tmp_path, reference)


def test_resume_refuses_a_missing_or_foreign_checkpoint(tmp_path, reference, capsys):
    code = main(["run", str(CASE), "--out", str(tmp_path), "--resume", *sets(SMALL)])
    assert code == 2
    assert "has no checkpoint.npz" in capsys.readouterr().err
    before = {p.name: p.stat().st_mtime_ns for p in reference.iterdir()}
    other = [*SMALL, "seed=2"]  # a different case: its checkpoint does not fit
    code = main(["run", str(CASE), "--out", str(reference), "--resume", *sets(other)])
    err = capsys.readouterr().err
    assert code == 2 and "different case" in err and len(err.splitlines()) == 1
    assert {p.name: p.stat().st_mtime_ns for p in reference.iterdir()} == before
