"""Campaigns reuse and gather only runs that completed and verify, and the pool scheduler
accounts for every run however its workers die.

The campaigns are tiny studies of ``cases/evaporating-cloud-1d`` (``test_campaign``)."""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from test_campaign import CAMPAIGN, CASE, RUNS
from test_reliability import _workers, spraysolver, status, wait_for

from spraysolver.campaign import runner
from spraysolver.campaign.gather import write_campaign_nc
from spraysolver.campaign.jobs import jobs_of
from spraysolver.campaign.schema import load_campaign


def _run(path: Path, out: Path, *extra: str):
    return spraysolver("campaign", "run", str(path), "--out", str(out), "--workers", "1", *extra)


@pytest.fixture
def finished(tmp_path) -> tuple[Path, Path]:
    path, out = tmp_path / "campaign.toml", tmp_path / "out"
    path.write_text(CAMPAIGN)
    first = _run(path, out)
    assert first.returncode == 0, first.stderr
    return path, out


def _metrics(out: Path) -> dict[str, np.ndarray]:
    with xr.open_dataset(out / "campaign.nc") as ds:
        return {name: ds[name].values.copy() for name in ds.data_vars}


def test_a_corrupted_completed_run_is_named_and_run_again(finished):
    path, out = finished
    before = _metrics(out)
    damaged = out / "runs/b1/nx32/seed1"
    with netCDF4.Dataset(damaged / "fields.nc", "a") as ds:  # one bit of one value
        value = np.array(ds["Y_vapor"][-1, 3], dtype=np.float64)
        ds["Y_vapor"][-1, 3] = (value.view(np.int64) ^ 1).view(np.float64)
    again = _run(path, out)
    assert again.returncode == 0, again.stderr
    lines = again.stderr.splitlines()
    assert len(lines) == 1 and "runs/b1/nx32/seed1" in lines[0], again.stderr
    assert "fails verification" in lines[0] and "running it again" in lines[0], lines
    assert f"({1} run, {RUNS - 1} done before, 0 failed)" in again.stdout, again.stdout
    after = _metrics(out)
    for name, values in before.items():  # the rerun restores the metrics exactly
        np.testing.assert_array_equal(after[name], values, err_msg=name)


def test_a_campaign_without_checkpoints_is_reused_and_its_damage_found(tmp_path):
    # the shipped campaigns write no checkpoints (output.checkpoint_every = 0): their runs
    # are verified against the digests run.json records at the end; a check that needed a
    # checkpoint refused every one of them and gathered nothing
    path, out = tmp_path / "campaign.toml", tmp_path / "out"
    path.write_text(
        CAMPAIGN.replace(
            '"output.interval" = 5e-5', '"output.interval" = 5e-5, "output.checkpoint_every" = 0'
        )
    )
    assert _run(path, out).returncode == 0
    assert not list(out.rglob("checkpoint.npz"))
    again = _run(path, out)
    assert again.returncode == 0 and f"(0 run, {RUNS} done before, 0 failed)" in again.stdout
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert ds.attrs["n_failed_runs"] == 0 and np.isfinite(ds["Yv_L1"]).all()
    damaged = out / "runs/ppc/nx16/seed2"
    with netCDF4.Dataset(damaged / "fields.nc", "a") as ds:  # one bit of the first record
        value = np.array(ds["T"][0, 1], dtype=np.float64)
        ds["T"][0, 1] = (value.view(np.int64) ^ 1).view(np.float64)
    third = _run(path, out)
    assert third.returncode == 0, third.stderr
    assert "runs/ppc/nx16/seed2" in third.stderr and "fails verification" in third.stderr
    assert f"(1 run, {RUNS - 1} done before, 0 failed)" in third.stdout, third.stdout


def test_gathering_uses_no_run_that_did_not_complete_or_verify(finished):
    path, out = finished
    campaign, case_dir = load_campaign(path)
    jobs = jobs_of(campaign, case_dir, out)
    running = out / "reference/reference/nx64/seed1"  # a run whose worker was lost
    record = status(running)
    (running / "run.json").write_text(json.dumps({**record, "status": "running"}))
    forged = out / "runs/ppc/nx16/seed2"  # completed, but a record no longer verifies
    with netCDF4.Dataset(forged / "fields.nc", "a") as ds:
        ds["rho"][1, 2] = ds["rho"][1, 2] * (1 + 1e-12)
    write_campaign_nc(campaign, case_dir, out, jobs, {}, path.read_text())
    with xr.open_dataset(out / "campaign.nc") as ds:
        failed = json.loads(ds.attrs["failed_runs"])
        assert set(failed) == {"reference/reference/nx64/seed1", "runs/ppc/nx16/seed2"}, failed
        assert "not completed" in failed["reference/reference/nx64/seed1"]
        assert "fails verification" in failed["runs/ppc/nx16/seed2"]
        assert int(ds["completed"].sel(rule="ppc", nx=16, seed=2)) == 0
        assert ds.attrs["reference_runs"].endswith("seeds 2")  # seed 1 left out


class _FakeProcess:
    """A worker that was just killed: its pipe is closed, but the first ``is_alive`` still
    sees it running (not yet reaped), the moment the lost run of the report came from."""

    def __init__(self) -> None:
        self.calls, self.exitcode = 0, -signal.SIGKILL
        self.read, self.sentinel = os.pipe()
        os.close(self.sentinel)
        self.sentinel = self.read  # reads EOF: ready, as the sentinel of an ended process

    def is_alive(self) -> bool:
        self.calls += 1
        return self.calls == 1

    def join(self, timeout=None) -> None:
        pass

    def kill(self) -> None:
        pass


class _ClosedPipe:
    def poll(self) -> bool:
        return True  # EOF is "ready to read"

    def recv(self):
        raise EOFError


class _Slot:
    def __init__(self, job) -> None:
        self.job, self.connection, self.process = job, _ClosedPipe(), _FakeProcess()


class _Schedule:
    def __init__(self) -> None:
        self.requeued = []

    def requeue(self, job) -> None:
        self.requeued.append(job)


def test_a_worker_that_dies_while_its_pipe_closes_charges_its_run(tmp_path):
    path, out = tmp_path / "campaign.toml", tmp_path / "out"
    path.write_text(CAMPAIGN)
    campaign, case_dir = load_campaign(path)
    job = jobs_of(campaign, case_dir, out)[0]
    slot, schedule = _Slot(job), _Schedule()
    attempts = {job.label: 0}
    assert runner._receive(slot, attempts, schedule) is None
    assert schedule.requeued == [job] and attempts[job.label] == 1  # not lost
    assert slot.job is None
    os.close(slot.process.read)


def test_the_campaign_accounts_for_a_job_its_executor_dropped(tmp_path, monkeypatch):
    path, out = tmp_path / "campaign.toml", tmp_path / "out"
    path.write_text(CAMPAIGN)
    campaign, case_dir = load_campaign(path)
    real = runner.execute

    def dropping(schedule, *args):  # an executor that loses its first run
        for n, result in enumerate(real(schedule, *args)):
            if n:
                yield result

    monkeypatch.setattr(runner, "execute", dropping)
    results = runner.run_campaign(campaign, case_dir, out, path.read_text(), 1)
    assert len(results) == RUNS
    lost = [r for r in results if r.status == "failed"]
    assert len(lost) == 1 and "run lost" in lost[0].reason
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert lost[0].label in json.loads(ds.attrs["failed_runs"])


KILLS = """\
description = "two runs, one killed twice"
case = "{case}"
levels = [16]
seeds = 1
set = {{ "time.end" = {end}, "output.interval" = 5e-5 }}

[[rule]]
name = "b1"
rule = "power"
exponent = 1.0
n_ref = 64
nx_ref = 16

[reference]
nx = 32
rule = "power"
exponent = 1.0
n_ref = 128
nx_ref = 16
seeds = 1

[[metric]]
name = "Yv_L2"
field = "Y_vapor"
norm = "L2"
"""


def _holder(run_dir: Path) -> int | None:
    """The pool worker of this process that holds ``run_dir`` open (its directory lock)."""
    for pid in _workers(os.getpid()):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            if any(os.readlink(f"/proc/{pid}/fd/{fd}") == str(run_dir) for fd in fds):
                return pid
        except OSError:
            continue
    return None


def _kill_the_reference_twice(tmp_path: Path, trial: int) -> None:
    """One campaign on two pool workers whose reference run's worker is SIGKILLed on its
    first two attempts (the third of ``POOL_ATTEMPTS`` runs it): every run must come back,
    completed, and ``campaign.nc`` must gather each one."""
    path, out = tmp_path / f"c{trial}.toml", tmp_path / f"out{trial}"
    path.write_text(KILLS.format(case=CASE, end="5e-3"))
    campaign, case_dir = load_campaign(path)
    results: list = []
    thread = threading.Thread(
        target=lambda: results.extend(
            runner.run_campaign(campaign, case_dir, out, path.read_text(), 2)
        )
    )
    thread.start()
    reference = (out / "reference/reference/nx32/seed1").resolve()
    killed: list[int] = []
    found: list[int] = []

    def next_attempt() -> bool:  # a new worker holds the run's directory: its next attempt
        pid = _holder(reference)
        found[:] = [pid] if pid is not None and pid not in killed else []
        return bool(found)

    try:
        for _ in range(2):
            wait_for(next_attempt, timeout=300)
            os.kill(found[0], signal.SIGKILL)
            killed.append(found[0])
    finally:
        thread.join(timeout=600)
    labels = sorted(j.label for j in jobs_of(campaign, case_dir, out))
    assert sorted(r.label for r in results) == labels, (trial, results)
    assert all(r.status == "completed" for r in results), (trial, results)
    assert status(reference)["status"] == "completed"
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert bool(ds["completed"].all()) and json.loads(ds.attrs["failed_runs"]) == {}


def test_killing_the_worker_of_one_run_twice_never_loses_it(tmp_path):
    _kill_the_reference_twice(tmp_path, 0)


@pytest.mark.slow
def test_killing_the_worker_of_one_run_twice_in_ten_campaigns_never_loses_it(tmp_path):
    for trial in range(10):  # 20 kills of the same run's worker
        _kill_the_reference_twice(tmp_path, trial)
