"""The installed package is self-contained: nothing it runs is loaded from the source tree.

``campaign report`` (the analysis) and ``bench`` (the NumPy baselines and the cases it runs)
once loaded ``postprocess/`` and ``benchmarks/`` by file path, so a non-editable install
lost them. The fast tests here check the source for any such path; the slow test builds a
wheel, installs it into a fresh virtual environment and runs both verbs from there.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest
from helpers import CASES, REPO

import spraysolver
from spraysolver.bench import workloads as bench
from spraysolver.cli import BENCH_WORKLOADS_HELP, build_parser

PACKAGE = Path(spraysolver.__file__).resolve().parent

LOADERS = {"spec_from_file_location", "run_path", "SourceFileLoader", "exec_module"}
"""Calls that execute a Python file named by its path."""

def _escapes(node: ast.AST, depth: int) -> bool:
    """``Path(__file__)...parents[k]`` (or ``.parent`` chains) reaching above the package, for
    a module ``depth`` directories below the package root."""
    text = ast.unparse(node)
    if "__file__" not in text:
        return False
    ups = text.count(".parent") - text.count(".parents")
    for sub in ast.walk(node):
        if isinstance(sub, ast.Subscript) and ast.unparse(sub.value).endswith(".parents"):
            if isinstance(sub.slice, ast.Constant):
                ups = max(ups, sub.slice.value + 1)
    return ups > depth + 1


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: p.name)
def test_no_module_loads_files_from_outside_the_package(path):
    relative = path.relative_to(PACKAGE).as_posix()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    depth = relative.count("/")
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            assert name not in LOADERS, f"{relative}:{node.lineno} loads a file by path"
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            for folder in ("postprocess/", "benchmarks/", "cases/"):
                assert not node.value.startswith(folder), f"{relative}:{node.lineno}"
        if isinstance(node, ast.Attribute | ast.Subscript):
            assert not _escapes(node, depth), f"{relative}:{node.lineno} reaches above the package"


def test_the_checker_catches_a_path_above_the_package():
    """The check above is not vacuous: the old ``REPO`` of ``bench.py`` fails it."""
    node = ast.parse("Path(spraysolver.__file__).resolve().parents[1]").body[0].value
    assert "__file__" in ast.unparse(node)
    old = ast.parse("Path(__file__).resolve().parents[1] / 'benchmarks'").body[0].value
    assert _escapes(old, depth=0)
    assert not _escapes(ast.parse("Path(__file__).resolve().parent").body[0].value, depth=0)


@pytest.mark.parametrize("name", ["sod-shock-tube", "spray-jet-2d"])
def test_bench_cases_are_the_shipped_example_cases(name):
    """The copies that ship with the package are the example cases, byte for byte."""
    packaged = bench.BENCH_CASES / name / "case.toml"
    assert packaged.read_bytes() == (CASES / name / "case.toml").read_bytes()


def test_bench_help_names_every_workload():
    for name in bench.WORKLOADS:
        assert f"\n  {name} " in f"\n{BENCH_WORKLOADS_HELP}"
    sub = build_parser()._subparsers._group_actions[0].choices["bench"]
    assert BENCH_WORKLOADS_HELP in sub.format_help()


def _site_packages(env: Path) -> Path:
    scheme = sysconfig.get_paths(vars={"base": str(env), "platbase": str(env)})
    return Path(scheme["purelib"])


def _copy_tracked(src: Path) -> Path:
    """A copy of the repository's tracked files in ``src`` (no build products, no outputs)."""
    files = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    for name in files:
        if (REPO / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    return src


def _fresh_venv(env: Path) -> Path:
    """A new virtual environment whose dependencies come from this one (a .pth line, no
    network); its python."""
    venv.create(env, with_pip=False)
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (_site_packages(env) / "deps.pth").write_text("\n".join(deps) + "\n")
    return env / "bin" / "python"


def _pip_install(python: Path, target: Path) -> None:
    """``pip install --no-deps TARGET`` (a wheel or a source tree) into ``python``'s venv."""
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            str(target),
        ],
        check=True,
        timeout=600,
    )


CLEAN = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
"""The environment of the installed package's commands: nothing but the venv on the path."""


@pytest.mark.slow
def test_pip_install_ships_examples_docs_and_the_plot_module(tmp_path):
    """``pip install .`` (not editable) into a fresh venv, then from a directory without the
    source tree: ``spraysolver example`` copies a shipped case, it runs, the plot module
    draws it, the references print (writing nothing into site-packages) and the docs are
    installed."""
    python = _fresh_venv(tmp_path / "env")
    _pip_install(python, _copy_tracked(tmp_path / "src"))
    site = _site_packages(tmp_path / "env")
    before = sorted(p.relative_to(site) for p in site.rglob("*") if "__pycache__" not in p.parts)
    work = tmp_path / "work"  # no source tree here or above
    work.mkdir()
    bin_dir = tmp_path / "env" / "bin"

    def run(*args: str | Path) -> subprocess.CompletedProcess:
        done = subprocess.run(
            [*map(str, args)], cwd=work, env=CLEAN, capture_output=True, text=True, timeout=900
        )
        assert done.returncode == 0, (args, done.stderr)
        return done

    listed = run(bin_dir / "spraysolver", "example").stdout
    assert "sod-shock-tube" in listed and "spray-jet-2d" in listed
    run(bin_dir / "spraysolver", "example", "sod-shock-tube", "sod")
    assert (work / "sod" / "case.toml").read_bytes() == (
        CASES / "sod-shock-tube" / "case.toml"
    ).read_bytes()
    run(bin_dir / "spraysolver", "run", "sod", "--set", "mesh.nx=40", "--quiet")
    pngs = run(python, "-m", "spraysolver.analysis.plot_fields", "sod/output/fields.nc").stdout
    assert sorted(Path(line).name for line in pngs.splitlines()) == [
        "fields_diagnostics.png",
        "fields_profiles.png",
    ]
    printed = run(python, "-m", "spraysolver.case.docs").stdout
    assert printed == (REPO / "docs" / "case-reference.md").read_text(encoding="utf-8")
    run(python, "-m", "spraysolver.case.docs", "--check")  # the shipped copy is current
    where = "import pathlib, spraysolver.docs as d; print(pathlib.Path(d.__file__).parent)"
    docs = run(python, "-c", where).stdout.strip()
    assert docs.startswith(str(site))
    for name in ("theory.md", "case-reference.md", "campaign-reference.md", "validation.md"):
        assert (Path(docs) / name).read_bytes() == (REPO / "docs" / name).read_bytes()
    assert not (Path(docs) / "make_validation_plot.py").exists()  # a source-tree tool
    after = sorted(p.relative_to(site) for p in site.rglob("*") if "__pycache__" not in p.parts)
    assert after == before  # nothing written into the installation


@pytest.mark.slow
def test_wheel_install_runs_campaign_report_and_bench_startup(tmp_path):
    """Build a wheel from a copy of the tracked files, install it into a fresh venv whose
    dependencies come from this environment (a .pth line, no network), and run
    ``campaign report`` and ``bench startup`` from a directory without the source tree."""
    src = _copy_tracked(tmp_path / "src")
    dist = tmp_path / "dist"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(dist),
            str(src),
        ],
        check=True,
        timeout=600,
    )
    wheel = next(dist.glob("spraysolver-*.whl"))
    python = _fresh_venv(tmp_path / "env")
    _pip_install(python, wheel)
    env = tmp_path / "env"
    work = tmp_path / "work"  # no source tree here or above
    work.mkdir()
    where = subprocess.run(
        [python, "-c", "import spraysolver; print(spraysolver.__file__)"],
        cwd=work,
        env=CLEAN,
        capture_output=True,
        text=True,
        check=True,
    )
    assert where.stdout.startswith(str(env)), where.stdout

    # a tiny campaign, run with this environment, then reported by the wheel
    campaign = tmp_path / "campaign.toml"
    campaign.write_text(
        f'case = "{CASES / "evaporating-cloud-1d"}"\nlevels = [16, 32, 64]\nseeds = 2\n'
        'set = { "time.end" = 5.0e-5, "output.interval" = 2.5e-5 }\n'
        '[[rule]]\nname = "b0"\nrule = "fixed-per-cell"\nn_ref = 32\nnx_ref = 16\n'
        '[reference]\nnx = 128\nrule = "fixed-per-cell"\nn_ref = 256\nnx_ref = 128\nseeds = 1\n'
        '[[metric]]\nname = "Yv_L2"\nfield = "Y_vapor"\nnorm = "L2"\n'
    )
    out = tmp_path / "study"
    cli = [sys.executable, "-m", "spraysolver", "campaign", "run", str(campaign), "--out", str(out)]
    subprocess.run(cli, check=True, timeout=1200, capture_output=True)
    report = subprocess.run(
        [env / "bin" / "spraysolver", "campaign", "report", str(out)],
        cwd=work,
        env=CLEAN,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert report.returncode == 0, report.stderr
    assert "b0" in report.stdout and (out / "convergence.nc").is_file()

    startup = subprocess.run(
        [env / "bin" / "spraysolver", "bench", "startup", "--json"],
        cwd=work,
        env=CLEAN,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert startup.returncode == 0, startup.stderr
    record = json.loads(startup.stdout.splitlines()[-1])
    assert record["workload"] == "startup" and record["value"] > 0 and "unavailable" not in record
