"""The campaign schedule seen from the command line: runs in cost order give the very
``campaign.nc`` of file order, whatever the workers and threads; threads are not part of a
run's identity; a bad ``threads`` is refused in one line; the progress shows the time left.

The campaign is the tiny one of ``test_campaign.py`` (10 runs, about a second each way)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from test_campaign import RUNS, run, write

from spraysolver import cli
from spraysolver.campaign import runner
from spraysolver.campaign.schedule import Planned


def _cli(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "spraysolver", "campaign", "run", *args]
    return subprocess.run(command, capture_output=True, text=True, check=False)


def test_cost_order_gives_the_campaign_nc_of_file_order_byte_for_byte(tmp_path, monkeypatch):
    path = write(tmp_path)
    file_order, cost_order = [], []
    run(path, tmp_path / "cost", report=lambda r, *_: cost_order.append(r.label))
    with monkeypatch.context() as m:  # every run estimated alike: they start in file order
        plan = runner.plan_runs
        m.setattr(
            runner, "plan_runs", lambda jobs, out: [Planned(p.job, 1.0) for p in plan(jobs, out)]
        )
        run(path, tmp_path / "file", report=lambda r, *_: file_order.append(r.label))
    assert file_order != cost_order and sorted(file_order) == sorted(cost_order)
    assert cost_order[2].startswith("runs/b1/nx32")  # after the references, a 32-cell run
    done = _cli(str(path), "--out", str(tmp_path / "pool"), "--workers", "2", "--threads", "2")
    assert done.returncode == 0, done.stderr
    reference = (tmp_path / "file" / "campaign.nc").read_bytes()
    for other in ("cost", "pool"):
        assert (tmp_path / other / "campaign.nc").read_bytes() == reference, other


def test_other_threads_skip_the_completed_runs_and_progress_shows_the_time_left(tmp_path):
    path, out = write(tmp_path), tmp_path / "out"
    first = _cli(str(path), "--out", str(out), "--threads", "1")
    assert first.returncode == 0, first.stderr
    lines = first.stdout.splitlines()
    assert lines[0] == f"campaign: {RUNS} runs"  # the total, before the first run ends
    lines = lines[1:]
    assert len(lines) == RUNS + 1
    assert all(line.startswith(f"[{n + 1}/{RUNS}] ") for n, line in enumerate(lines[:-1]))
    assert all(" left" in line for line in lines[: RUNS - 1]), first.stdout
    assert " left" not in lines[RUNS - 1]  # the last run: nothing left
    again = _cli(str(path), "--out", str(out), "--threads", "auto", "--workers", "1")
    assert again.returncode == 0, again.stderr
    assert f"({0} run, {RUNS} done before, 0 failed)" in again.stdout


@pytest.mark.parametrize(
    ("argv", "file_line", "words"),
    [
        (["--threads", "0"], "", '--threads: must be "auto" or an integer >= 1'),
        (["--threads", "x"], "", "--threads: must be"),
        (["--threads", "99999"], "", "--threads: must be at most"),
        ([], "threads = 0\n", ': threads: must be "auto" or an integer >= 1 (got 0)'),
        ([], 'threads = "all"\n', ': threads: must be "auto" or an integer >= 1 (got "all")'),
        ([], "threads = 99999\n", ": threads: must be at most"),
    ],
)
def test_bad_threads_is_one_line_exit_2(tmp_path, capsys, argv, file_line, words):
    path = tmp_path / "campaign.toml"
    write(tmp_path)
    path.write_text(file_line + path.read_text())
    out = tmp_path / "out"
    try:
        status = cli.main(["campaign", "run", str(path), "--out", str(out), *argv])
    except SystemExit as stop:  # argparse's refusal of an option value
        status = stop.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and words in err, err
    if file_line:
        assert str(path) in err
    assert not out.exists()
