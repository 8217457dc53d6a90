"""postprocess/plot_fields.py: figures from fields.nc alone, without importing the solver."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import xarray as xr
from helpers import REPO

from spraysolver.cli import main as spraysolver_main

SCRIPT = REPO / "postprocess" / "plot_fields.py"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# Run the script as __main__, then check that it loaded nothing of spraysolver but the
# analysis package (the netCDF file is its only input), and re-raise its exit code.
RUNNER = """
import runpy, sys
script, *args = sys.argv[1:]
sys.argv = [script, *args]
try:
    runpy.run_path(script, run_name="__main__")
    code = 0
except SystemExit as exc:
    code = exc.code
allowed = {"spraysolver", "spraysolver.analysis", "spraysolver.analysis.outputs",
           "spraysolver.analysis.plot_fields"}
leaked = [m for m in sys.modules if m.startswith("spraysolver") and m not in allowed]
assert not leaked, leaked
sys.exit(code)
"""


def run_script(*args: str | Path) -> subprocess.CompletedProcess[str]:
    """Run plot_fields.py in a fresh interpreter that cannot import spraysolver."""
    cmd = [sys.executable, "-c", RUNNER, str(SCRIPT), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)


def load_script():
    """The plotting module (for in-process error checks)."""
    from spraysolver.analysis import plot_fields

    return plot_fields


def exit_status(module, argv: list[str]) -> int:
    """The exit status of the script's ``main`` (argparse errors raise SystemExit)."""
    try:
        return module.main(argv)
    except SystemExit as exc:
        return int(exc.code)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """Small 1D Sod and 2D density-wave runs, made through the CLI in-process."""
    base = tmp_path_factory.mktemp("runs")
    overrides = {
        "sod": ("sod-shock-tube", ["mesh.nx=40"]),
        "wave": ("density-wave-2d", ["mesh.nx=8", "mesh.ny=8", "time.end=5e-4"]),
    }
    paths = {}
    for key, (case, sets) in overrides.items():
        out = base / key
        argv = ["run", str(REPO / "cases" / case), "--out", str(out), "--quiet"]
        for item in sets:
            argv += ["--set", item]
        assert spraysolver_main(argv) == 0
        paths[key] = out / "fields.nc"
    return paths


def check_png(path: Path) -> None:
    """A real, non-blank PNG image."""
    assert path.is_file() and path.stat().st_size > 0
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert float(np.std(image)) > 0


@pytest.mark.parametrize("key, n_maps", [("sod", 0), ("wave", 2)])
def test_figures_written_without_spraysolver(runs, tmp_path, key, n_maps):
    out = tmp_path / "png"
    result = run_script(runs[key], "--out", out)
    assert result.returncode == 0, result.stderr
    written = [Path(line) for line in result.stdout.splitlines()]
    names = sorted(p.name for p in written)
    if n_maps:  # 2D: one map figure per output time (t = 0 and 0.05 here)
        assert names == ["fields_diagnostics.png", "fields_t0000.png", "fields_t0001.png"]
    else:
        assert names == ["fields_diagnostics.png", "fields_profiles.png"]
    for png in written:
        assert png.parent == out
        check_png(png)


def test_plot_function_options(runs, tmp_path):
    module = load_script()
    written = module.plot(runs["wave"], tmp_path, times=[5e-4, 4.9e-4], fields=["rho", "v"])
    assert [p.name for p in written] == ["fields_t0001.png", "fields_diagnostics.png"]
    for png in written:
        check_png(png)
    with xr.open_dataset(runs["sod"]) as ds:
        changes = module.conserved_changes(ds)
    # Sod's outflow boundaries: momentum changes by the pressure difference across them,
    # which the file records (boundary_momentum_x_in), so every total is drawn balanced,
    # and it closes to round-off
    assert set(changes) == {"total_mass", "momentum_x", "total_energy"}
    for name, change in changes.items():
        assert change[0] == 0 and change.max() < 1e-12, name
    with xr.open_dataset(runs["sod"]) as ds:  # as an earlier release wrote it
        old = ds.drop_vars([n for n in ds.data_vars if n.startswith("boundary_")])
        assert set(module.conserved_changes(old)) == {"total_mass"}
    with xr.open_dataset(runs["wave"]) as ds:  # periodic: every total is balanced
        assert set(module.conserved_changes(ds)) == {
            "total_mass",
            "momentum_x",
            "momentum_y",
            "total_energy",
        }


@pytest.mark.parametrize(
    "args, message",
    [
        (["{missing}"], "no such file"),
        (["{sod}", "--fields", "rho", "vorticity"], "unknown field vorticity"),
    ],
)
def test_bad_input_subprocess(runs, tmp_path, args, message):
    subs = {"missing": tmp_path / "nope.nc", "sod": runs["sod"]}
    result = run_script(*(a.format(**subs) for a in args))
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_bad_input_in_process(runs, tmp_path, capsys):
    module = load_script()
    foreign = tmp_path / "other.nc"
    xr.Dataset({"foo": ("x", np.arange(3.0))}).to_netcdf(foreign)
    text = tmp_path / "notes.nc"
    text.write_text("not netCDF\n")
    cases = [
        ([str(foreign)], "not a spraysolver fields.nc"),
        ([str(text)], "not a readable netCDF file"),
        ([str(runs["sod"]), "--times", "5"], "outside the output times"),
        ([str(runs["sod"]), "--times", "soon"], "invalid float value"),
        ([], "required"),
    ]
    for argv, message in cases:
        assert exit_status(module, argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)
    assert not list(tmp_path.glob("*.png"))


def test_conservation_panel_balances_injected_and_outflow_mass():
    """An injected, open case: the totals change by what was injected and what left, so
    the panel draws gas + liquid + outflow - injected (constant here, exactly as built),
    and no momentum or energy, which the file cannot balance."""
    module = load_script()
    t = np.linspace(0.0, 1.0, 6)
    injected = 0.4 * t
    outflow = 0.1 * t**2
    total = 2.0 + injected - outflow  # what a lossless run with these exchanges holds
    ds = xr.Dataset(
        {
            "total_mass": ("time", total),
            "injected_mass": ("time", injected),
            "outflow_mass": ("time", outflow),
            "momentum_x": ("time", 3.0 * t),
            "total_energy": ("time", 5.0 + t),
        },
        coords={"time": t},
    )
    changes = module.conserved_changes(ds)
    assert set(changes) == {"total_mass"}
    # round-off of the sums only: 4 terms of size ~2, eps ~ 2.2e-16
    assert changes["total_mass"].max() < 1e-15
    plain = module.conserved_changes(ds.drop_vars(["injected_mass", "outflow_mass"]))
    np.testing.assert_allclose(plain["total_mass"], np.abs(total - 2.0) / 2.0, rtol=1e-15)
    assert set(plain) == {"total_mass", "momentum_x", "total_energy"}
