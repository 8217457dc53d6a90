"""Shipped cases without an injector compute, bit for bit, what they computed before parcels
could be released inside a step.

Each case runs through the command line in a fresh process; the SHA-256 of every variable's
stored values in ``fields.nc`` (and ``parcels.nc`` where written) is compared with
``tests/data/non_injected_digests.json``. Attributes are left out (they carry the version),
so the digests hold the numbers only. The file was written by this module's ``__main__``
with the code of the release before the change (``python
tests/system/test_non_injected_identity.py --write`` with that release importable), and must
be rewritten only by a change meant to alter these results.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
CASES = HERE.parents[1] / "cases"
DIGESTS = HERE.parent / "data" / "non_injected_digests.json"

RUNS = {
    "density-wave-2d": [],
    "evaporating-cloud-1d": ["time.end=1e-3"],  # half the run: the shorter ones cost
    "evaporating-cloud-2d": ["time.end=1e-4"],  # mostly start-up, these two the steps
    "relaxation-box": [],
    "sod-shock-tube": [],
}


def digests(out: Path) -> dict[str, str]:
    """``file/variable -> SHA-256`` of the raw stored values of every variable."""
    found = {}
    for name in ("fields.nc", "parcels.nc"):
        if not (out / name).exists():
            continue
        with netCDF4.Dataset(out / name) as ds:
            ds.set_auto_maskandscale(False)
            for var in sorted(ds.variables):
                values = np.ascontiguousarray(ds.variables[var][...])
                found[f"{name}/{var}"] = hashlib.sha256(values.tobytes()).hexdigest()
    return found


def run_case(name: str, out: Path) -> dict[str, str]:
    sets = [arg for key in RUNS[name] for arg in ("--set", key)]
    subprocess.run(
        [
            sys.executable,
            "-m",
            "spraysolver",
            "run",
            str(CASES / name),
            "--out",
            str(out),
            "--quiet",
            "--threads",
            "1",
            *sets,
        ],
        check=True,
        capture_output=True,
        env=os.environ.copy(),
    )
    return digests(out)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_non_injected_case_is_unchanged(name, tmp_path):
    """Every recorded variable is there with the same values; variables added since the
    digests were written (the budget terms) are additions and are not compared."""
    expected = json.loads(DIGESTS.read_text())[name]
    found = run_case(name, tmp_path / name)
    assert {key: found.get(key) for key in expected} == expected


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: test_non_injected_identity.py --write")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        table = {name: run_case(name, Path(tmp) / name) for name in sorted(RUNS)}
    DIGESTS.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
