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
    with xr.open_dataset(tmp_path / "one" / "campaign.nc") as a, xr.open_dataset(
        tmp_path / "dask" / "campaign.nc"
    ) as b:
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
    cmd = [sys.executable, "-m", "spraysolver", "campaign", "run", str(path), "--out", str(out),
           "--workers", "1"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while _completed(out) < 3 and proc.poll() is None:
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    if proc.returncode == 0:
        pytest.skip("the campaign finished before it could be killed")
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
