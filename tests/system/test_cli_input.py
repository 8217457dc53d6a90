"""Bad input through the command line: exit 2, one line on stderr, nothing written.

DESIGN.md section 4: "2 bad input (the message names the file, the key and what is
allowed, and nothing is written)". Each kind of bad case file is run through
``spraysolver.cli.main`` in-process (fast: the package is imported once). A handful go
through a real ``python -m spraysolver`` subprocess as well, because only a real process
shows what a user sees: the exit status that ``SystemExit`` turns into, a stderr that no
test harness captures or re-encodes, no traceback from anything raised outside ``main``,
and no file appearing in the working directory. Each spawn costs about a second of imports,
so the subprocess set is kept to one per distinct path through the program (case parsing,
encoding, ``validate``, ``--set`` from argv, the existing-output check).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from spraysolver import cli

BASE = """\
description = "tiny uniform box"
seed = 1

[mesh]
dim = 1
nx = 8
x = [0.0, 1.0]

[time]
end = 0.01
cfl = 0.5

[gas]
flux = "hllc"

[initial]
type = "uniform"
rho = 1.2
p = 101325.0

[boundary]
x_low = "periodic"
x_high = "periodic"
"""


def edit(*pairs: tuple[str, str]) -> str:
    """BASE with each ``(old, new)`` replaced once; ``old`` must be there."""
    text = BASE
    for old, new in pairs:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


TWO_D = ("dim = 1", "dim = 2")
INFLOW = (
    'x_low = "periodic"\nx_high = "periodic"',
    "x_low = {type = 'inflow', p = 1e5}\nx_high = \"outflow\"",
)

# id: (case.toml text or bytes, extra arguments, dotted key or None, fragment of what is allowed)
BAD = {
    "nx-negative": (edit(("nx = 8", "nx = -4")), [], "mesh.nx", "an integer >= 2"),
    "nx-zero": (edit(("nx = 8", "nx = 0")), [], "mesh.nx", "an integer >= 2"),
    "nx-string": (
        edit(("nx = 8", 'nx = "8"')),
        [],
        "mesh.nx",
        'an integer >= 2 and <= 2^63 - 1 (got "8")',
    ),
    "nx-float": (edit(("nx = 8", "nx = 8.0")), [], "mesh.nx", "an integer >= 2"),
    "nx-bool": (edit(("nx = 8", "nx = true")), [], "mesh.nx", "(got true)"),
    "nx-huge-int": (
        edit(("nx = 8", "nx = 1000000000000000000000000000000")),
        [],
        "mesh.nx",
        "<= 2^63 - 1",
    ),
    "mesh-too-big": (edit(("nx = 8", "nx = 100_000_000_000")), [], "mesh.nx", "GiB"),
    "dim-3": (edit(("dim = 1", "dim = 3")), [], "mesh.dim", "1 or 2"),
    "dim-bool": (edit(("dim = 1", "dim = true")), [], "mesh.dim", "1 or 2"),
    "cfl-zero": (edit(("cfl = 0.5", "cfl = 0")), [], "time.cfl", "> 0 and <= 1"),
    "cfl-1.5": (edit(("cfl = 0.5", "cfl = 1.5")), [], "time.cfl", "> 0 and <= 1"),
    "cfl-inf": (edit(("cfl = 0.5", "cfl = inf")), [], "time.cfl", "finite"),
    "end-zero": (edit(("end = 0.01", "end = 0.0")), [], "time.end", "a finite number > 0"),
    "end-negative": (edit(("end = 0.01", "end = -1")), [], "time.end", "a finite number > 0"),
    "rho-nan": (
        edit(("rho = 1.2", "rho = nan")),
        [],
        "initial.rho",
        "a finite number > 0 (got nan)",
    ),
    "x-inf": (edit(("x = [0.0, 1.0]", "x = [0.0, inf]")), [], "mesh.x", "finite numbers"),
    "ny-in-1d": (
        edit(("nx = 8", "nx = 8\nny = 8")),
        [],
        "mesh.ny",
        "only allowed when mesh.dim = 2",
    ),
    "y-in-1d": (edit(("nx = 8", "nx = 8\ny = [0.0, 1.0]")), [], "mesh.y", "mesh.dim = 2"),
    "v-in-1d": (edit(("rho = 1.2", "rho = 1.2\nv = 3.0")), [], "initial.v", "mesh.dim = 2"),
    "y-side-in-1d": (
        edit(('x_high = "periodic"', 'x_high = "periodic"\ny_low = "wall"')),
        [],
        "boundary.y_low",
        "mesh.dim = 2",
    ),
    "2d-without-ny": (
        edit(TWO_D, ("nx = 8", "nx = 8\ny = [0.0, 1.0]")),
        [],
        "mesh.ny",
        "required when mesh.dim = 2",
    ),
    "2d-without-y": (
        edit(TWO_D, ("nx = 8", "nx = 8\nny = 4")),
        [],
        "mesh.y",
        "required when mesh.dim = 2",
    ),
    "unknown-table": (
        BASE + "\n[parcel]\nrule = 'fixed-total'\n",
        [],
        "parcel",
        "unknown table (did you mean 'parcels'?)",
    ),
    "typo-key": (
        edit(("nx = 8", "nxx = 8")),
        [],
        "mesh.nxx",
        "did you mean 'nx'?); allowed here: dim, nx, ny, x, y",
    ),
    "typo-nested": (
        edit(("rho = 1.2", "rh0 = 1.2")),
        [],
        "initial.rh0",
        "allowed here: T, Y_vapor, p, rho, type, u, v",
    ),
    "unknown-flux": (
        edit(('flux = "hllc"', 'flux = "roe"')),
        [],
        "gas.flux",
        '"hllc" or "rusanov" (got "roe")',
    ),
    "unknown-initial-type": (
        edit(('type = "uniform"', 'type = "blast"')),
        [],
        "initial.type",
        '"uniform", "riemann", "density-wave" or "sinusoid"',
    ),
    "x-reversed": (edit(("x = [0.0, 1.0]", "x = [1.0, 0.0]")), [], "mesh.x", "x1 > x0"),
    "x-three-numbers": (
        edit(("x = [0.0, 1.0]", "x = [0.0, 1.0, 2.0]")),
        [],
        "mesh.x",
        "an array of 2 finite numbers",
    ),
    "missing-end": (edit(("end = 0.01\n", "")), [], "time.end", "required key is missing"),
    "missing-mesh": (
        edit(("[mesh]\ndim = 1\nnx = 8\nx = [0.0, 1.0]\n", "")),
        [],
        "mesh",
        "required key is missing",
    ),
    "missing-initial-type": (
        edit(('type = "uniform"\n', "")),
        [],
        "initial.type",
        "required key is missing",
    ),
    "p-and-T": (
        edit(("p = 101325.0", "p = 101325.0\nT = 300.0")),
        [],
        "initial.T",
        "give p (Pa) or T (K)",
    ),
    "neither-p-nor-T": (
        edit(("p = 101325.0\n", "")),
        [],
        "initial.p",
        "give one of p (Pa) or T (K)",
    ),
    "Y-out-of-range": (
        edit(("rho = 1.2", "rho = 1.2\nY_vapor = 1.5")),
        [],
        "initial.Y_vapor",
        ">= 0 and <= 1",
    ),
    "inflow-without-rho": (edit(INFLOW), [], "boundary.x_low.rho", "required for an inflow"),
    "periodic-with-wall": (
        edit(('x_high = "periodic"', 'x_high = "wall"')),
        [],
        "boundary.x_high",
        '"periodic" exactly when boundary.x_low is',
    ),
    "unknown-side-kind": (
        edit(('x_high = "periodic"', 'x_high = "open"')),
        [],
        "boundary.x_high.type",
        '"periodic", "wall", "outflow" or "inflow"',
    ),
    "side-not-a-string": (
        edit(('x_high = "periodic"', "x_high = 3")),
        [],
        "boundary.x_high",
        "or an inflow table",
    ),
    "cfl-and-dt": (edit(("cfl = 0.5", "cfl = 0.5\ndt = 1e-4")), [], "time.dt", "not both"),
    "toml-syntax": (edit(("nx = 8", "nx = 8 8")), [], "mesh.nx", "not valid TOML at line 6"),
    "toml-duplicate": (
        edit(("nx = 8", "nx = 8\nnx = 9")),
        [],
        "mesh.nx",
        "not valid TOML at line 7",
    ),
    "toml-unterminated": (
        edit(('flux = "hllc"', 'flux = "hllc')),
        [],
        "gas.flux",
        "not valid TOML",
    ),
    "not-utf8": (
        BASE.replace("tiny", "tin\xff").encode("latin-1"),
        [],
        "description",
        "not UTF-8 text at line 1",
    ),
    "set-bad-value": (
        BASE,
        ["--set", "mesh.nx=0"],
        "mesh.nx",
        "an integer >= 2 and <= 2^63 - 1 (got 0) (value given with --set)",
    ),
    "set-unknown-key": (BASE, ["--set", "mesh.nz=8"], "mesh.nz", "(value given with --set)"),
    "set-string-for-number": (
        BASE,
        ["--set", "time.end=soon"],
        "time.end",
        '(got "soon") (value given with --set)',
    ),
    "set-without-equals": (BASE, ["--set", "mesh.nx"], "mesh.nx", "--set expects KEY=VALUE"),
    "set-bad-key": (BASE, ["--set", "mesh..nx=8"], '"mesh..nx"', "--set expects a dotted key"),
    "set-into-a-value": (
        BASE,
        ["--set", "mesh.nx.cells=8"],
        "mesh.nx.cells",
        "mesh.nx is a value, not a table",
    ),
}


def make_case(root: Path, content: str | bytes) -> Path:
    case_dir = root / "case"
    case_dir.mkdir()
    data = content.encode("utf-8") if isinstance(content, str) else content
    (case_dir / "case.toml").write_bytes(data)
    return case_dir


def check_refusal(code: int, stderr: str, case_dir: Path, key: str | None, fragment: str) -> None:
    """Exit 2, one line naming file, key and what is allowed; the case dir is untouched."""
    assert code == 2, stderr
    assert stderr.endswith("\n") and stderr.count("\n") == 1, repr(stderr)
    assert len(stderr.splitlines()) == 1, repr(stderr)
    assert "Traceback" not in stderr
    assert str(case_dir / "case.toml") in stderr
    if key is not None:
        assert f"case.toml: {key}: " in stderr, stderr
    assert fragment in stderr, stderr
    assert sorted(p.name for p in case_dir.iterdir()) == ["case.toml"]


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """An empty current directory that must stay empty."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    yield cwd
    assert list(cwd.iterdir()) == []


@pytest.mark.parametrize("content, extra, key, fragment", BAD.values(), ids=list(BAD))
@pytest.mark.parametrize("verb", ["run", "validate"])
def test_bad_case_is_refused(verb, content, extra, key, fragment, tmp_path, workdir, capsys):
    case_dir = make_case(tmp_path, content)
    args = [verb, str(case_dir), *extra] + (["--quiet"] if verb == "run" else [])
    code = cli.main(args)
    out, err = capsys.readouterr()
    assert out == ""
    check_refusal(code, err, case_dir, key, fragment)


def test_there_are_many_kinds_of_bad_input():
    assert len(BAD) >= 14


@pytest.mark.parametrize("verb", ["run", "validate"])
def test_missing_case_file(verb, tmp_path, workdir, capsys):
    case_dir = tmp_path / "empty"
    case_dir.mkdir()
    code = cli.main([verb, str(case_dir)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1
    assert f"{case_dir / 'case.toml'}: missing; CASE_DIR must hold a case.toml" in err
    assert list(case_dir.iterdir()) == []


def test_case_dir_that_does_not_exist(tmp_path, workdir, capsys):
    code = cli.main(["run", str(tmp_path / "nowhere"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "nowhere: not a directory" in err
    assert not (tmp_path / "nowhere").exists()


def test_set_without_a_value_is_an_argparse_error(tmp_path, workdir, capsys):
    case_dir = make_case(tmp_path, BASE)
    with pytest.raises(SystemExit) as info:
        cli.main(["run", str(case_dir), "--set"])
    assert info.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert sorted(p.name for p in case_dir.iterdir()) == ["case.toml"]


def test_out_dir_is_not_created_for_a_bad_case(tmp_path, workdir, capsys):
    case_dir = make_case(tmp_path, edit(("nx = 8", "nx = 1")))
    out = tmp_path / "elsewhere" / "out"
    code = cli.main(["run", str(case_dir), "--out", str(out), "--quiet"])
    assert code == 2
    assert not (tmp_path / "elsewhere").exists()
    assert "mesh.nx" in capsys.readouterr().err


def existing_run(case_dir: Path) -> dict[Path, tuple[bytes, int]]:
    out = case_dir / "output"
    out.mkdir()
    (out / "run.json").write_text('{"status": "completed"}\n')
    (out / "fields.nc").write_bytes(b"not really netCDF")
    return {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}


def test_existing_output_is_not_overwritten(tmp_path, workdir, capsys):
    case_dir = make_case(tmp_path, BASE)
    before = existing_run(case_dir)
    code = cli.main(["run", str(case_dir), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert str(case_dir / "output") in err and "--overwrite" in err
    after = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (case_dir / "output").iterdir()}
    assert after == before


# --------------------------------------------------------------------------- real processes


def spawn(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "spraysolver", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        encoding="utf-8",
        errors="replace",
        timeout=120,
    )


SPAWNED = {  # one per path through the program; see the module docstring
    "nx-zero": "run",
    "not-utf8": "run",
    "toml-syntax": "validate",
    "set-bad-value": "run",
}


@pytest.mark.parametrize("name, verb", SPAWNED.items(), ids=list(SPAWNED))
def test_bad_case_in_a_real_process(name, verb, tmp_path, workdir):
    content, extra, key, fragment = BAD[name]
    case_dir = make_case(tmp_path, content)
    quiet = ["--quiet"] if verb == "run" else []
    result = spawn(verb, str(case_dir), *extra, *quiet, cwd=workdir)
    assert result.stdout == ""
    check_refusal(result.returncode, result.stderr, case_dir, key, fragment)
    assert result.stderr.startswith("spraysolver: error: ")


def test_existing_output_in_a_real_process(tmp_path, workdir):
    case_dir = make_case(tmp_path, BASE)
    before = existing_run(case_dir)
    result = spawn("run", str(case_dir), "--quiet", cwd=workdir)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "already holds a run" in result.stderr
    after = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (case_dir / "output").iterdir()}
    assert after == before
