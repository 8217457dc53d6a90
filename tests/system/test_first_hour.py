"""What a new user meets first: the compile notice, the README's first command run twice,
``--resume`` of a finished run."""

from __future__ import annotations

import io
import json
import shutil
import time

import pytest
from helpers import CASES

from spraysolver.cli import main
from spraysolver.run import display


class _Stderr(io.StringIO):
    def isatty(self) -> bool:  # like a pipe or a log file: no progress bar
        return False


def _first_step(monkeypatch, seconds: float) -> str:
    """What ``_Progress`` prints on a non-terminal stderr when the first step takes
    ``seconds`` (with the notice threshold lowered to 0.2 s to keep the test short)."""
    err = _Stderr()
    monkeypatch.setattr(display.sys, "stderr", err)
    monkeypatch.setattr(display, "COMPILE_NOTICE_AFTER", 0.2)
    progress = display._Progress(1.0, True, 0.0, "the hllc / mc gas step")
    time.sleep(seconds)
    progress.update(0.1)
    time.sleep(0.4)  # a notice due after the first step would show up here
    progress.update(0.2)
    progress.close()
    return err.getvalue()


def test_a_slow_first_step_says_it_is_compiling_once_without_a_terminal(monkeypatch):
    text = _first_step(monkeypatch, 0.6)
    assert text.count("\n") == 1 and "compiling the numba kernels" in text
    assert "hllc / mc gas step" in text and "cached afterwards" in text


def test_a_fast_first_step_prints_nothing(monkeypatch):
    assert _first_step(monkeypatch, 0.0) == ""


def test_quiet_runs_print_no_notice(monkeypatch):
    err = _Stderr()
    monkeypatch.setattr(display.sys, "stderr", err)
    monkeypatch.setattr(display, "COMPILE_NOTICE_AFTER", 0.0)
    progress = display._Progress(1.0, False, 0.0, "models")
    time.sleep(0.2)
    progress.close()
    assert err.getvalue() == ""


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
