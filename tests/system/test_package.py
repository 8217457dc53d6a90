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


@pytest.mark.slow
def test_wheel_install_runs_campaign_report_and_bench_startup(tmp_path):
    """Build a wheel from a copy of the tracked files, install it into a fresh venv whose
    dependencies come from this environment (a .pth line, no network), and run
    ``campaign report`` and ``bench startup`` from a directory without the source tree."""
    src = tmp_path / "src"
    files = subprocess.run(
        ["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    for name in files:
        if (REPO / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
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
    env = tmp_path / "env"
    venv.create(env, with_pip=False)
    deps = [p for p in sys.path if p.endswith("site-packages")]
    (_site_packages(env) / "deps.pth").write_text("\n".join(deps) + "\n")
    python = env / "bin" / "python"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(python),
            "install",
            "--no-deps",
            "-q",
            str(wheel),
        ],
        check=True,
        timeout=600,
    )
    work = tmp_path / "work"  # no source tree here or above
    work.mkdir()
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = subprocess.run(
        [python, "-c", "import spraysolver; print(spraysolver.__file__)"],
        cwd=work,
        env=clean,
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
        env=clean,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert report.returncode == 0, report.stderr
    assert "b0" in report.stdout and (out / "convergence.nc").is_file()

    startup = subprocess.run(
        [env / "bin" / "spraysolver", "bench", "startup", "--json"],
        cwd=work,
        env=clean,
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert startup.returncode == 0, startup.stderr
    record = json.loads(startup.stdout.splitlines()[-1])
    assert record["workload"] == "startup" and record["value"] > 0 and "unavailable" not in record
