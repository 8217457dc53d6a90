"""A new user's first day: every shipped case through ``plot_fields``, the example cases and
the generated references, progress in a log, and the command line's words (``--help``, a
``--set`` with a space)."""

from __future__ import annotations

import io
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import CASES, REPO

from spraysolver import cli
from spraysolver.campaign.runner import Progress
from spraysolver.run import display

SHIPPED = sorted(p.parent.name for p in CASES.glob("*/case.toml"))
NOTICE = "spraysolver: compiling the numba kernels"


def spraysolver(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """The command line in a fresh interpreter, stdout and stderr captured (not terminals)."""
    command = [sys.executable, "-m", "spraysolver", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def shipped_runs(tmp_path_factory) -> dict[str, Path]:
    """Every shipped case, run for its first two output intervals (the spray cases inject
    from t = 0, so penetration and Sauter mean diameter are in their files)."""
    base = tmp_path_factory.mktemp("shipped")
    runs = {}
    for name in SHIPPED:
        case = tomllib.loads((CASES / name / "case.toml").read_text(encoding="utf-8"))
        interval = case.get("output", {}).get("interval", case["time"]["end"] / 10)
        out = base / name
        argv = ["run", str(CASES / name), "--out", str(out), "--quiet"]
        assert cli.main([*argv, "--set", f"time.end={2 * interval!r}"]) == 0
        runs[name] = out / "fields.nc"
    return runs


@pytest.mark.parametrize("name", SHIPPED)
def test_plot_fields_draws_every_shipped_case(shipped_runs, tmp_path, name):
    """``postprocess/plot_fields.py`` on each shipped case's own file (the injected spray's
    volume injector has a Sauter mean diameter but no penetration: it once ended in
    ``KeyError: 'penetration'``)."""
    out = tmp_path / "png"
    script = REPO / "postprocess" / "plot_fields.py"
    done = subprocess.run(
        [sys.executable, str(script), str(shipped_runs[name]), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    written = [Path(line) for line in done.stdout.splitlines()]
    assert out / "fields_diagnostics.png" in written
    assert all(p.is_file() and p.stat().st_size > 0 for p in written)


def test_the_plot_module_runs_with_python_m(shipped_runs, tmp_path):
    """``python -m spraysolver.analysis.plot_fields F`` (what an installed package offers)
    writes the figures; it once did nothing and exited 0."""
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "spraysolver.analysis.plot_fields",
            str(shipped_runs["injected-spray-1d"]),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fields_diagnostics.png",
        "fields_profiles.png",
    ]


def test_case_reference_prints_by_default_and_writes_only_to_a_given_path(tmp_path):
    """``python -m spraysolver.case.docs`` prints the reference and writes nothing (it once
    wrote ``docs/case-reference.md`` next to the installed package); ``--path`` writes it."""
    committed = (REPO / "docs" / "case-reference.md").read_text(encoding="utf-8")
    before = (REPO / "docs" / "case-reference.md").stat().st_mtime_ns
    for module, name in (("case", "case-reference.md"), ("campaign", "campaign-reference.md")):
        command = [sys.executable, "-m", f"spraysolver.{module}.docs"]
        printed = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)
        assert printed.returncode == 0, printed.stderr
        assert printed.stdout == (REPO / "docs" / name).read_text(encoding="utf-8")
        assert list(tmp_path.iterdir()) == []
        target = tmp_path / "ref" / name
        target.parent.mkdir()
        wrote = subprocess.run([*command, "--path", str(target)], capture_output=True, text=True)
        assert wrote.returncode == 0 and target.read_text(encoding="utf-8") == printed.stdout
        check = subprocess.run([*command, "--check"], capture_output=True, text=True)
        assert check.returncode == 0, check.stderr  # the shipped reference is up to date
        target.unlink()
        target.parent.rmdir()
    assert committed.startswith("# Case file reference")
    assert (REPO / "docs" / "case-reference.md").stat().st_mtime_ns == before


def test_example_lists_and_copies_a_shipped_case(tmp_path):
    listed = spraysolver("example", cwd=tmp_path)
    assert listed.returncode == 0
    assert [line.split()[0] for line in listed.stdout.splitlines()] == SHIPPED
    assert "cone spray" in listed.stdout  # each name with its case's description
    copied = spraysolver("example", "sod-shock-tube", tmp_path / "sod", cwd=tmp_path)
    assert copied.returncode == 0, copied.stderr
    assert (tmp_path / "sod" / "case.toml").read_bytes() == (
        CASES / "sod-shock-tube" / "case.toml"
    ).read_bytes()
    assert "spraysolver run" in copied.stdout
    valid = spraysolver("validate", tmp_path / "sod")
    assert valid.returncode == 0, valid.stderr


@pytest.mark.parametrize(
    "args, words",
    [
        (["no-such-case", "{dest}"], "NAME: must be one of comoving-spray-1d, cone-spray-duct-1d,"),
        (["sod-shock-tube"], "DIR: required"),
        (["sod-shock-tube", "{existing}"], "exists; name a new directory"),
    ],
)
def test_example_refuses_bad_input_in_one_line(tmp_path, args, words):
    existing = tmp_path / "existing"
    existing.mkdir()
    subs = {"dest": tmp_path / "new", "existing": existing}
    done = spraysolver("example", *(a.format(**subs) for a in args), cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and words in done.stderr, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing"]
    assert list(existing.iterdir()) == []


# --------------------------------------------------------------------------- progress


def test_a_run_logs_its_progress_when_stderr_is_not_a_terminal(tmp_path):
    """stderr to a file (a batch job's log): a line at every tenth of the simulated time,
    with the time, steps, parcels and the time left; before, nothing until the end."""
    done = spraysolver(
        "run", CASES / "injected-spray-1d", "--out", tmp_path / "out", "--set", "time.end=5e-4"
    )
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith("spraysolver: t = ")]
    # 10 % marks of 5e-4 s; a 30 s line could add one on a very slow machine
    marks = [line for line in lines if re.search(r"\(\d+0 %\)", line)]
    assert [re.search(r"\((\d+) %\)", line)[1] for line in marks] == [
        str(10 * k) for k in range(1, 11)
    ], done.stderr
    steps = [int(re.search(r", (\d+) steps", line)[1]) for line in marks]
    parcels = [int(re.search(r", (\d+) parcels", line)[1]) for line in marks]
    assert steps == sorted(steps) and steps[0] > 0 and all(p > 0 for p in parcels)
    assert all(" left" in line for line in marks[:-1]) and " left" not in marks[-1]


def test_log_lines_come_at_least_every_30_s_of_wall_time():
    """A run whose tenths take minutes still writes a line after 30 s without one (a fake
    clock: one step per 10 s, 1000 steps per tenth)."""
    now = [0.0]
    stream = io.StringIO()
    log = display.LogProgress(1.0, 0.0, stream=stream, clock=lambda: now[0])
    for k in range(1, 20):
        now[0] = 10.0 * k
        log.update(k * 1e-4, k, None)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 6, lines  # steps 3, 6, ..., 18: 30 s after the previous line
    assert "t = 0.0003 of 1 s" in lines[0] and "parcels" not in lines[0]
    assert "3 steps" in lines[0] and " left" in lines[0]


def test_a_campaign_shows_its_total_from_the_start(monkeypatch):
    """On a terminal the bar has its total before the first run ends (it showed ``0run``
    with no total); in a log the first line says how many runs there are."""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    bar = Progress(17)
    assert bar.bar.total == 17
    bar.close()
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    stream = io.StringIO()
    Progress(17, stream=stream).close()
    assert stream.getvalue() == "campaign: 17 runs\n"


# --------------------------------------------------------------------------- command line


def test_set_with_a_space_names_the_key_and_the_form(tmp_path):
    """``--set mesh.nx 64`` once said only "unrecognized arguments: 64"."""
    done = spraysolver(
        "run", CASES / "sod-shock-tube", "--out", tmp_path / "out", "--set", "mesh.nx", "64"
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "sod-shock-tube/case.toml: mesh.nx: --set expects KEY=VALUE" in done.stderr
    assert "without spaces" in done.stderr
    assert not (tmp_path / "out").exists()
    other = spraysolver("run", CASES / "sod-shock-tube", "--set", "mesh.nx=64", "64")
    assert other.returncode == 2 and "unrecognized arguments: 64" in other.stderr


VERBS = [[], ["run"], ["validate"], ["example"], ["campaign"], ["campaign", "run"],
         ["campaign", "report"], ["campaign", "plan"], ["bench"]]  # fmt: skip


@pytest.mark.parametrize("verb", VERBS, ids=lambda v: " ".join(v) or "spraysolver")
def test_help_is_plain_text(verb):
    """No reStructuredText markup (``double backticks``) in what ``--help`` prints."""
    done = spraysolver(*verb, "--help")
    assert done.returncode == 0 and "usage: spraysolver" in done.stdout
    assert "`" not in done.stdout, done.stdout


def test_docs_and_docstrings_describe_the_product_not_its_issues():
    """The shipped documents and the package's docstrings name no issue of the tracker."""
    texts = [REPO / "README.md", *(REPO / "docs").glob("*.md")]
    texts += (REPO / "spraysolver").rglob("*.py")
    found = [
        f"{path.relative_to(REPO)}: {match[0]}"
        for path in texts
        for match in re.finditer(r"\b[Ii]ssue( \d+|'s| target)", path.read_text(encoding="utf-8"))
    ]
    assert found == []


def test_spray_jet_description_says_what_its_run_shows(tmp_path):
    """The case file says the penetration does not level off within its 2 ms run, and the
    run agrees: it still grows over the last output interval at more than a third of its
    first interval's rate (about 45 m/s at first, 20 m/s at the end)."""
    text = (CASES / "spray-jet-2d" / "case.toml").read_text(encoding="utf-8")
    assert "levels off where" not in text and "does not level off" in text
    assert cli.main(["run", str(CASES / "spray-jet-2d"), "--out", str(tmp_path), "--quiet"]) == 0
    with xr.open_dataset(tmp_path / "fields.nc") as ds:
        rate = np.diff(ds.penetration.values) / np.diff(ds.time.values)
    assert rate[-1] > rate[0] / 3 > 0
