"""One line where a traceback used to be: an output interval whose ratio to the end
overflows, a damaged ``fields.nc`` header on ``--resume``, the output directory renamed,
deleted or made read-only during a run, standard output that cannot take a completed run's
last line, and Ctrl-C on a ``--local-cluster`` campaign.

Each drives ``spraysolver`` in a subprocess, as a user would (real signals, real files);
the cases are the tiny runs of ``test_reliability``."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import netCDF4
import pytest
from test_reliability import (
    CASE,
    TINY,
    _campaign,
    one_line_exit_2,
    run_tiny,
    sets,
    spraysolver,
    start,
    status,
    wait_for,
)

from spraysolver import checkpoint
from spraysolver.case.load import load_case

COMPILING = "compiling the numba kernels"
"""The note a run with an empty numba cache prints first; not what these tests look at."""


PROGRESS = re.compile(r"^spraysolver: t = \S+ of \S+ s \(\d+ %\)")
"""A progress line, which a run writes to a stderr that is not a terminal (a log)."""


def _lines(err: str) -> list[str]:
    """The messages of ``err``: its lines but the compile notice and the progress lines."""
    return [line for line in err.splitlines() if COMPILING not in line and not PROGRESS.match(line)]


# ------------------------------------------------------------------ outputs that overflow
@pytest.mark.parametrize(
    "overrides",
    [["output.interval=1e-320"], ["time.end=1.7976931348623157e308", "output.interval=1.0"]],
)
def test_an_output_ratio_that_overflows_is_one_line(overrides):
    result = spraysolver("validate", str(CASE), *sets(overrides))
    one_line_exit_2(result, "output.interval", "inf outputs", "at most 100000")


# ------------------------------------------------------------------ a damaged fields.nc header
def _header_damage_raising_attribute_error(out: Path) -> int:
    """An offset in the attribute messages before ``case_toml`` in ``out/fields.nc`` whose
    flipped byte makes netCDF4 raise ``AttributeError`` ("Can't open HDF5 attribute") while
    the file is checked on resume: the damage of the report. Found by trying each byte, in
    this process, so that the test does not depend on the HDF5 layout of a version."""
    case = load_case(CASE, TINY)
    _, done = checkpoint.load(out, case.to_toml())
    path = out / "fields.nc"
    original = path.read_bytes()
    at = original.find(b"case_toml")
    try:
        for offset in range(max(0, at - 64), at):
            damaged = bytearray(original)
            damaged[offset] ^= 0xFF
            path.write_bytes(bytes(damaged))
            try:
                checkpoint.verify_outputs(out, case.to_toml(), case.seed, done)
            except AttributeError:  # what netCDF4 raises, unless verify_outputs names it
                return offset
            except checkpoint.CheckpointError as err:
                if isinstance(err.__context__, AttributeError):
                    return offset
    finally:
        path.write_bytes(original)
    raise AssertionError("no byte of the attribute messages gives an AttributeError")


def test_a_damaged_fields_nc_header_on_resume_is_one_line(tmp_path):
    run_tiny(tmp_path)
    offset = _header_damage_raising_attribute_error(tmp_path)
    damaged = bytearray((tmp_path / "fields.nc").read_bytes())
    damaged[offset] ^= 0xFF
    (tmp_path / "fields.nc").write_bytes(bytes(damaged))
    result = spraysolver("run", str(CASE), "--out", str(tmp_path), "--resume", *sets(TINY))
    one_line_exit_2(result, "fields.nc", "cannot be continued")
    assert (tmp_path / "fields.nc").read_bytes() == bytes(damaged)  # not touched


# ------------------------------------------------------------------ the output directory goes
LONGER = ["mesh.nx=32", "parcels.n_ref=2048", "parcels.nx_ref=32", "time.end=1.0",
          "output.interval=1e-3"]  # fmt: skip
"""1 s of simulated time at 32 cells: minutes of stepping, ended by the damage below."""


def _read_only(out: Path) -> None:
    remount = ["mount", "-o", "remount,bind,ro", str(out)]
    assert subprocess.run(remount, capture_output=True).returncode == 0


@pytest.mark.parametrize("what", ["renamed", "deleted", "read-only"])
def test_the_output_directory_going_mid_run_is_one_line_naming_the_cause(tmp_path, what):
    out, real = tmp_path / "out", tmp_path / "real"
    mounted = what == "read-only"
    if mounted:  # a bind mount of its own, which can be made read-only even for root
        real.mkdir()
        out.mkdir()
        if subprocess.run(["mount", "--bind", str(real), str(out)]).returncode:
            pytest.skip("no bind mount here (needs root in a mount namespace)")
    try:
        proc = start("run", str(CASE), "--out", str(out), *sets(LONGER))
        wait_for(lambda: status(out).get("status") == "running" and status(out)["time_s"] > 0, proc)
        if what == "renamed":
            out.rename(tmp_path / "moved")
        elif what == "deleted":
            shutil.rmtree(out)
        else:
            _read_only(out)
        _, err = proc.communicate(timeout=300)
    finally:
        if mounted:
            subprocess.run(["umount", str(out)], check=True)
    lines = _lines(err)
    assert proc.returncode == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("spraysolver: run failed: output error"), lines
    if what == "read-only":
        assert "Read-only file system" in lines[0] and "run.json" in lines[0], lines
        assert status(real)["status"] == "running"  # the last record it could write
    else:
        assert "is gone (renamed or deleted)" in lines[0], lines
    if what == "renamed":  # what it wrote stays readable where it went
        with netCDF4.Dataset(tmp_path / "moved" / "fields.nc") as ds:
            assert len(ds.dimensions["time"]) >= 1


# ------------------------------------------------------------------ stdout that takes nothing
@pytest.mark.parametrize("where", ["/dev/full", "a pipe nobody reads"])
def test_a_completed_run_whose_last_line_cannot_be_written_exits_0(tmp_path, where):
    if where == "/dev/full":
        stdout = os.open("/dev/full", os.O_WRONLY)
    else:  # `| true`: the reader has gone before the line is written
        read, stdout = os.pipe()
        os.close(read)
    try:
        command = [sys.executable, "-m", "spraysolver", "run", str(CASE), "--out", str(tmp_path)]
        result = subprocess.run(
            [*command, *sets(TINY)], stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=600
        )
    finally:
        os.close(stdout)
    lines = _lines(result.stderr)
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    assert len(lines) == 1 and "standard output cannot be written" in lines[0], lines
    assert "completed t = 0.0002 s" in lines[0]  # the line itself, on stderr instead
    assert status(tmp_path)["status"] == "completed"


# ------------------------------------------------------------------ Ctrl-C on a LocalCluster
def test_ctrl_c_on_a_local_cluster_campaign_is_one_line(tmp_path):
    path, out = _campaign(tmp_path), tmp_path / "out"
    proc = start(
        "campaign",
        "run",
        str(path),
        "--out",
        str(out),
        "--local-cluster",
        "--workers",
        "2",
        start_new_session=True,
    )
    wait_for(
        lambda: any(status(p.parent).get("status") == "running" for p in out.rglob("run.json")),
        proc,
    )
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the driver and the workers
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert len(_lines(err)) == 1 and "Traceback" not in err, err
    assert "campaign interrupted: stopped by SIGINT" in err, err
