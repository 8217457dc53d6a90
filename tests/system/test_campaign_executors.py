"""Slow campaign checks: dask.distributed gives the pool's results, and a campaign process
killed by a signal resumes without running a finished run again (``-m slow``; each takes
15-30 s, most of it starting dask workers or fresh Python processes)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import xarray as xr
from test_campaign import RUNS, _stamps, run, write

pytestmark = pytest.mark.slow


def test_dask_local_cluster_matches_the_in_process_executor(tmp_path):
    from spraysolver.campaign.runner import run_campaign
    from spraysolver.campaign.schema import load_campaign

    path = write(tmp_path)
    run(path, tmp_path / "one", workers=1)
    campaign, case_dir = load_campaign(path)
    run_campaign(campaign, case_dir, tmp_path / "dask", path.read_text(), 2, local_cluster=True)
    with (
        xr.open_dataset(tmp_path / "one" / "campaign.nc") as a,
        xr.open_dataset(tmp_path / "dask" / "campaign.nc") as b,
    ):
        xr.testing.assert_identical(a.load(), b.load())


def _completed(out) -> int:
    done = 0
    for record in out.rglob("run.json"):
        try:
            done += json.loads(record.read_text()).get("status") == "completed"
        except ValueError:  # replaced while we read it
            pass
    return done


def test_killed_campaign_process_resumes(tmp_path):
    path, out = write(tmp_path), tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "spraysolver",
        "campaign",
        "run",
        str(path),
        "--out",
        str(out),
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while _completed(out) < 3 and proc.poll() is None:
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    # 3 of the 10 runs done when the kill comes: the campaign cannot have finished
    assert proc.returncode == -signal.SIGKILL

    def completed(label: str) -> bool:
        return json.loads((out / label / "run.json").read_text())["status"] == "completed"

    before = {k: v for k, v in _stamps(out).items() if completed(k)}
    assert len(before) >= 3 and not (out / "campaign.nc").exists()
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert f"{len(before)} done before" in done.stdout
    after = _stamps(out)
    assert len(after) == RUNS
    assert all(after[k] == v for k, v in before.items())  # finished runs were not rerun


def _worker_pids() -> list[int]:
    """Processes started by this one for a spawn pool or a dask LocalCluster (their
    command line runs ``multiprocessing.spawn``), children or grandchildren."""
    mine, found = {os.getpid()}, []
    for _ in range(2):  # dask: nanny (here) -> worker process
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                stat = open(f"/proc/{entry}/stat").read()
                cmdline = open(f"/proc/{entry}/cmdline", "rb").read()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid in mine and int(entry) not in mine:
                mine.add(int(entry))
                if b"spawn_main" in cmdline or b"forkserver" in cmdline:
                    found.append(int(entry))
    return found


def _kill_a_worker_mid_run(out, campaign_thread) -> None:
    """Wait until some run is in progress (its run.json says running), then SIGKILL a
    worker process."""
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and campaign_thread.is_alive():
        running = [r for r in out.rglob("run.json") if '"running"' in r.read_text()]
        pids = _worker_pids()
        if running and pids:
            os.kill(pids[0], signal.SIGKILL)
            return
        time.sleep(0.01)
    raise AssertionError("no run was in progress to kill")


@pytest.mark.parametrize("executor", ["pool", "dask"])
def test_a_worker_killed_mid_run_is_retried_and_the_campaign_completes(tmp_path, executor):
    import threading

    from spraysolver.campaign.runner import run_campaign
    from spraysolver.campaign.schema import load_campaign

    path = write(tmp_path)
    out = tmp_path / "out"
    campaign, case_dir = load_campaign(path)
    results = []
    options = {"local_cluster": True} if executor == "dask" else {}

    def campaign_run():
        results.extend(run_campaign(campaign, case_dir, out, path.read_text(), 2, **options))

    thread = threading.Thread(target=campaign_run)
    thread.start()
    _kill_a_worker_mid_run(out, thread)
    thread.join(timeout=600)
    # the runs of the dead worker went to another worker (pool: a new pool; dask: its own
    # rescheduling), so every run completed and campaign.nc has no failed run
    assert len(results) == RUNS and all(r.status == "completed" for r in results), results
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert bool(ds["completed"].all())
    run(path, tmp_path / "one", workers=1)  # and the results are those of a quiet campaign
    with (
        xr.open_dataset(tmp_path / "one" / "campaign.nc") as a,
        xr.open_dataset(out / "campaign.nc") as b,
    ):
        xr.testing.assert_identical(a.load(), b.load())
