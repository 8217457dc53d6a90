"""What a new user meets first: the compile notice (given when a kernel compiles, wherever
in the run, and never when none does), the README's first command run twice, ``--resume``
of a finished run."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import CASES

from spraysolver import jit
from spraysolver.cli import main
from spraysolver.simulation import Simulation

NOTICE = "spraysolver: compiling the numba kernels"


def _fresh_kernel():
    """A kernel that is not in numba's cache (made without one), so that calling it compiles:
    what an install or an edit of the code does to every kernel."""

    def add_one(x):
        return x + 1.0

    options = {"nopython": True, "boundscheck": None, "error_model": "numpy", "nogil": True}
    return jit._Kernel(py_func=add_one, locals={}, targetoptions=options)


def _run_sod(tmp_path: Path, capsys, name: str, *extra: str) -> str:
    """An in-process ``spraysolver run`` of a small Sod tube; its stderr."""
    argv = ["run", str(CASES / "sod-shock-tube"), "--out", str(tmp_path / name)]
    assert main([*argv, "--set", "mesh.nx=20", *extra]) == 0
    return capsys.readouterr().err


def test_a_compile_while_the_case_is_built_is_announced(tmp_path, capsys, monkeypatch):
    """A kernel compiling before the first step (while the case is built, where the timed
    notice could not see it) gets the notice, once, naming the models."""
    _run_sod(tmp_path, capsys, "warm", "--quiet")  # every kernel of the case is loaded
    kernel, build = _fresh_kernel(), Simulation.__init__

    def build_and_compile(self, case):
        kernel(1.0)
        build(self, case)

    monkeypatch.setattr(Simulation, "__init__", build_and_compile)
    err = _run_sod(tmp_path, capsys, "cold")
    assert err.count(NOTICE) == 1 and "hllc / mc gas step" in err, err


def test_a_compile_late_in_the_run_is_announced(tmp_path, capsys, monkeypatch):
    """A kernel first called at the 5th step (an injector that starts late) is announced
    then; the first step was fast, so the timed notice said nothing."""
    _run_sod(tmp_path, capsys, "warm", "--quiet")
    kernel, step = _fresh_kernel(), Simulation.step

    def step_and_compile(self, dt):
        step(self, dt)
        if self.steps == 5:
            kernel(1.0)

    monkeypatch.setattr(Simulation, "step", step_and_compile)
    assert _run_sod(tmp_path, capsys, "late").count(NOTICE) == 1


def test_a_slow_first_step_on_a_warm_run_says_nothing_about_compiling(
    tmp_path, capsys, monkeypatch
):
    """A loaded machine: the first step takes 2.5 s, longer than the 2 s after which the
    timed notice claimed a compilation, but nothing compiles (the kernels are loaded)."""
    _run_sod(tmp_path, capsys, "warm", "--quiet")
    step = Simulation.step

    def slow_first_step(self, dt):
        if self.steps == 0:
            time.sleep(2.5)
        step(self, dt)

    monkeypatch.setattr(Simulation, "step", slow_first_step)
    err = _run_sod(tmp_path, capsys, "loaded")
    assert "compiling" not in err, err


@pytest.mark.slow
def test_a_cold_cache_compiles_with_a_notice_and_a_warm_one_without(tmp_path):
    """The first run of the injected spray with an empty numba cache says once, before it
    compiles, that it does; the same run again says nothing (about 1 min of compilation)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    command = [sys.executable, "-m", "spraysolver", "run", str(CASES / "injected-spray-1d")]
    for attempt, expected in ((1, 1), (2, 0)):
        out = ["--out", str(tmp_path / f"run{attempt}"), "--set", "time.end=2e-4"]
        done = subprocess.run(
            [*command, *out], capture_output=True, text=True, env=env, timeout=1200
        )
        assert done.returncode == 0, done.stderr
        assert done.stderr.count(NOTICE) == expected, done.stderr


def test_first_command_twice_and_resume_of_a_completed_run(tmp_path, capsys):
    case = tmp_path / "sod"
    case.mkdir()
    shutil.copy(CASES / "sod-shock-tube" / "case.toml", case / "case.toml")
    argv = ["run", str(case), "--set", "mesh.nx=20", "--quiet"]
    assert main(argv) == 0
    # a second run without --overwrite refuses in one line, changing nothing
    fields = (case / "output" / "fields.nc").read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--overwrite" in err
    assert (case / "output" / "fields.nc").read_bytes() == fields
    # the README's form runs again, replacing the output with an identical one
    assert main([*argv, "--overwrite"]) == 0
    assert (case / "output" / "fields.nc").read_bytes() == fields
    # --resume of the completed run: nothing done, and it says so
    record = (case / "output" / "run.json").read_text()
    assert main([*argv, "--resume"]) == 0
    out = capsys.readouterr().out
    assert "nothing to do" in out and "already completed" in out
    assert (case / "output" / "run.json").read_text() == record
    assert json.loads(record)["status"] == "completed"


@pytest.mark.parametrize("change", ["time.end=3e-4", "seed=2"])
def test_resume_of_a_completed_run_of_another_case_is_not_skipped(tmp_path, capsys, change):
    """A completed run is skipped only for the same case; another case goes on to the
    checkpoint checks, which refuse it (exit 2)."""
    out = tmp_path / "out"
    base = [
        "run",
        str(CASES / "sod-shock-tube"),
        "--out",
        str(out),
        "--quiet",
        "--set",
        "mesh.nx=20",
    ]
    assert main(base) == 0
    capsys.readouterr()
    assert main([*base, "--set", change, "--resume"]) == 2
    captured = capsys.readouterr()
    assert "nothing to do" not in captured.out and "different case" in captured.err
