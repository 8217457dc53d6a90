"""Limits of the machine and odd files on the command line: ``--workers`` bounded by the
cores and the memory, ``NUMBA_NUM_THREADS`` and the affinity mask, output paths that are
links to nothing or lie under a file, and case files that are pipes or devices. Each is
refused or adjusted in one line, as a user would see it (``spraysolver`` subprocesses)."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest
from test_campaign import CAMPAIGN, RUNS
from test_reliability import CASE, TINY, _workers, one_line_exit_2, sets, spraysolver, start

from spraysolver.campaign import workers
from spraysolver.campaign.jobs import jobs_of
from spraysolver.campaign.schema import load_campaign


def _no_numba_threads() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}


def test_workers_beyond_the_cores_are_lowered_with_one_line(tmp_path):
    path, out = tmp_path / "campaign.toml", tmp_path / "out"
    path.write_text(CAMPAIGN)
    cores = len(os.sched_getaffinity(0))
    proc = start("campaign", "run", str(path), "--out", str(out), "--workers", "1000")
    most = [0]

    def watch() -> None:  # the pool's workers, as often as /proc can be read
        while proc.poll() is None:
            most[0] = max(most[0], len(_workers(proc.pid)))
            time.sleep(0.01)

    watcher = threading.Thread(target=watch)
    watcher.start()
    stdout, stderr = proc.communicate(timeout=600)
    watcher.join()
    assert proc.returncode == 0, stderr
    lines = stderr.splitlines()
    assert len(lines) == 1 and f"--workers 1000 lowered to {min(cores, RUNS)}" in lines[0], stderr
    assert "CPU affinity mask" in lines[0]
    assert most[0] <= cores, most
    assert f"{RUNS} runs ({RUNS} run" in stdout


@pytest.fixture
def jobs(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN)
    campaign, case_dir = load_campaign(path)
    return jobs_of(campaign, case_dir, tmp_path / "out")


def test_workers_are_bounded_by_the_affinity_mask_and_by_memory(jobs, monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2})
    assert workers.bound_workers(1000, jobs)[0] == 3
    assert workers.bound_workers(2, jobs) == (2, "")  # what was asked, when it fits
    page = os.sysconf("SC_PAGE_SIZE")
    small = 5 * workers.WORKER_BYTES // 2  # two and a half workers (these runs take < 1 MB)
    monkeypatch.setattr(
        os, "sysconf", lambda name: page if name == "SC_PAGE_SIZE" else small // page
    )
    found, note = workers.bound_workers(3, jobs)
    assert found == 2 and "GiB hold 2 workers" in note, note


@pytest.mark.parametrize("value", ["0", "-1"])
def test_numba_num_threads_of_zero_or_less_is_one_line(tmp_path, value):
    env = {**os.environ, "NUMBA_NUM_THREADS": value}
    out = tmp_path / "out"
    result = spraysolver("run", str(CASE), "--out", str(out), *sets(TINY), env=env)
    one_line_exit_2(result, "NUMBA_NUM_THREADS", "must be an integer >= 1", repr(value))
    assert not out.exists()


def test_the_affinity_mask_is_named_as_the_thread_limit(tmp_path):
    result = spraysolver(
        "run",
        str(CASE),
        "--out",
        str(tmp_path / "o"),
        *sets(TINY),
        "--threads",
        "2",
        env=_no_numba_threads(),
        preexec_fn=lambda: os.sched_setaffinity(0, {0}),
    )
    one_line_exit_2(result, "--threads", "CPU affinity mask")
    assert "NUMBA_NUM_THREADS" not in result.stderr


@pytest.mark.parametrize("kind", ["dangling", "loop"])
def test_an_out_link_to_nothing_is_named_so(tmp_path, kind):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere" if kind == "dangling" else link)
    result = spraysolver("run", str(CASE), "--out", str(link), *sets(TINY))
    one_line_exit_2(result, str(link), "symbolic link that leads to no directory")
    assert "File exists" not in result.stderr


def test_a_campaign_out_under_a_file_is_one_line(tmp_path):
    path, blocker = tmp_path / "campaign.toml", tmp_path / "F"
    path.write_text(CAMPAIGN)
    blocker.write_text("")
    result = spraysolver("campaign", "run", str(path), "--out", str(blocker / "sub"))
    one_line_exit_2(result, str(blocker / "sub"), "Not a directory")


@pytest.mark.parametrize(("kind", "words"), [("fifo", "named pipe"), ("zero", "device")])
def test_a_case_toml_that_is_a_pipe_or_a_device_is_named_so(tmp_path, kind, words):
    case = tmp_path / "case"
    case.mkdir()
    if kind == "fifo":
        os.mkfifo(case / "case.toml")
    else:
        (case / "case.toml").symlink_to(Path("/dev/zero"))
    result = spraysolver("validate", str(case), timeout=60)  # a read would never end
    one_line_exit_2(result, "case.toml", words)
    assert "missing" not in result.stderr
