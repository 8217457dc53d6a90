"""A run's files are the same bit for bit whatever ``--threads`` says.

The kernels split their work into pieces of a fixed size (rows of the gas, chunks of
``CHUNK`` parcels) and sum the pieces in a fixed order, so the thread count can only change
the speed. Each run here is a ``spraysolver run --threads N`` subprocess with
``NUMBA_NUM_THREADS=3`` (three threads on any machine, the two-core CI included), and each
case holds more than three chunks of parcels, so every chunk boundary, window and band
boundary is crossed on more than one thread.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import CASES

from spraysolver.coupling.parcel_step import CHUNK

INJECTED_2D = ("parcels.n_ref=400000", "time.end=8e-5", "output.interval=4e-5")
"""The injected spray of cases/injected-spray-2d (64 x 64 cells, two-way, a volume
injector, Strang splitting, midpoint sampling across periodic sides) over 280 steps, with
32000 parcels in flight at the end; 4096 cells give the gas two row bands."""
CLOUD_1D = ("parcels.n_ref=32768", "time.end=1.2e-4", "output.interval=6e-5")
"""The evaporating cloud of cases/evaporating-cloud-1d (two-way) with 32768 parcels."""


def run(case: str, out: Path, threads: int, *overrides: str) -> Path:
    env = {**os.environ, "NUMBA_NUM_THREADS": "3"}
    sets = [arg for o in overrides for arg in ("--set", o)]
    subprocess.run(
        [
            sys.executable,
            "-m",
            "spraysolver",
            "run",
            str(CASES / case),
            "--out",
            str(out),
            "--threads",
            str(threads),
            "--quiet",
            *sets,
        ],
        check=True,
        env=env,
        capture_output=True,
        text=True,
    )
    record = json.loads((out / "run.json").read_text())
    assert record["threads"] == threads
    return out


@pytest.mark.parametrize(
    ("deposition", "threads"),
    [("linear", (1, 2, 3)), ("nearest", (1, 3)), ("quadratic", (1, 3)), ("epanechnikov", (1, 3))],
)
def test_injected_2d_spray_is_identical_for_any_thread_count(tmp_path, deposition, threads):
    overrides = (*INJECTED_2D, f'coupling.deposition="{deposition}"')
    outs = [run("injected-spray-2d", tmp_path / f"t{n}", n, *overrides) for n in threads]
    record = json.loads((outs[0] / "run.json").read_text())
    assert record["n_parcels"] > 3 * CHUNK
    reference = (outs[0] / "fields.nc").read_bytes()
    for out in outs[1:]:
        assert (out / "fields.nc").read_bytes() == reference, out.name


def test_1d_cloud_is_identical_for_any_thread_count(tmp_path):
    overrides = (*CLOUD_1D, 'coupling.deposition="epanechnikov"', "output.parcels=true")
    outs = [run("evaporating-cloud-1d", tmp_path / f"t{n}", n, *overrides) for n in (1, 2, 3)]
    assert json.loads((outs[0] / "run.json").read_text())["n_parcels"] > 3 * CHUNK
    for name in ("fields.nc", "parcels.nc"):
        reference = (outs[0] / name).read_bytes()
        for out in outs[1:]:
            assert (out / name).read_bytes() == reference, (out.name, name)


def test_threads_beyond_the_pool_are_one_line(tmp_path):
    env = {**os.environ, "NUMBA_NUM_THREADS": "2"}
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "spraysolver",
            "run",
            str(CASES / "sod-shock-tube"),
            "--out",
            str(out),
            "--threads",
            "3",
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "NUMBA_NUM_THREADS" in proc.stderr
    assert not out.exists()
