"""Wall time of publishing one output (``spraysolver.output.FieldWriter``) as a run goes on.

    python benchmarks/output_writing.py [--nx 256] [--outputs 1000] [--fields 8] [--single 100]

Writes ``--outputs`` records of ``--fields`` float64 fields on an ``nx x nx`` mesh (plus six
time series) with ``FieldWriter`` as a run does: every output is written to a private copy
of the file it goes into and renamed over it, and a file takes records while they fit in
``output.SET_BYTES`` (64 MiB), the next file of the set then starting. It prints the wall
time of the 10th, 20th, 50th, 100th ... output, the mean over the outputs of one file
ending there (the cost of one output depends on how full its file is: the copy grows from
nothing to ``SET_BYTES``) and the total time of the outputs up to there, and the ratio of
the last to the first.

``--single N`` also writes the first N outputs into one file that is never split (the
scheme before the files were bounded, in which every output copied every output before
it), for comparison.

    python benchmarks/output_writing.py --runs 10 50 100 200 [--case evaporating-cloud-2d]
        [--nx 128]

instead times whole runs (``spraysolver run`` in a subprocess, with the ``spraysolver`` that
``python`` imports, so that ``PYTHONPATH=OTHER_TREE`` times another version) of a shipped
case on ``nx x nx`` cells with a fixed end time and 1024 reference parcels, no
checkpoints, and the given numbers of outputs; it prints the wall time of each, after one
untimed run that compiles the kernels.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from spraysolver import output
from spraysolver.output import FieldWriter

NAMES = ["rho", "u", "v", "p", "T", "Y_vapor", "liquid_mass_density", "parcels_per_cell"]
SERIES = ["gas_mass", "liquid_mass", "total_mass", "momentum_x", "momentum_y", "total_energy"]


def publish(path: Path, x: np.ndarray, fields: list[str], outputs: int) -> tuple[list, int]:
    """The wall time (s) of each of ``outputs`` appends, and the records per file."""
    rng = np.random.default_rng(1)
    records = [{name: rng.random((len(x), len(x))) for name in fields} for _ in range(4)]
    writer = FieldWriter(path, x, x, fields, SERIES, {"title": "benchmark"})
    seconds = []
    for n in range(outputs):
        start = time.perf_counter()
        writer.append(float(n), records[n % 4], dict.fromkeys(SERIES, 1.0))
        seconds.append(time.perf_counter() - start)
    return seconds, max(1, int(min(outputs, output.SET_BYTES // writer.record_bytes)))


def marks(outputs: int) -> list[int]:
    """10, 20, 50, 100, 200, 500, 1000, ... up to ``outputs``."""
    steps = [m * 10**k for k in range(1, int(math.log10(outputs)) + 1) for m in (1, 2, 5)]
    return [n for n in steps if n <= outputs]


def report(seconds: list[float], per_file: int, label: str) -> None:
    """Print the time of the 10th, 100th, ... output and the mean over one file's outputs."""
    rows = []
    for n in marks(len(seconds)):
        span = seconds[max(0, n - max(per_file, 1)) : n]
        rows.append((n, seconds[n - 1], sum(span) / len(span)))
        print(
            f"{label}: output {n}: {1e3 * seconds[n - 1]:.1f} ms; mean of the {len(span)} "
            f"outputs to it {1e3 * rows[-1][2]:.1f} ms; the first {n} outputs "
            f"{sum(seconds[:n]):.2f} s"
        )
    if len(rows) > 1:
        first, last = rows[0], rows[-1]
        print(
            f"{label}: output {last[0]} / output {first[0]}: {last[1] / first[1]:.2f} "
            f"(single outputs), {last[2] / first[2]:.2f} (means); {per_file} outputs per file"
        )


def run_seconds(case: Path, nx: int, outputs: int, out: Path) -> float:
    """Wall time of ``spraysolver run`` of ``case`` on ``nx x nx`` cells with ``outputs``
    outputs (and the initial one) up to its end time."""
    import tomllib

    end = tomllib.loads((case / "case.toml").read_text())["time"]["end"]
    sets = [f"mesh.nx={nx}", f"mesh.ny={nx}", "parcels.n_ref=1024",
            f"output.interval={end / outputs!r}", "output.checkpoint_every=0"]  # fmt: skip
    command = [
        sys.executable,
        "-m",
        "spraysolver",
        "run",
        str(case),
        "--out",
        str(out),
        "--quiet",
        "--overwrite",
        *(a for s in sets for a in ("--set", s)),
    ]
    start = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - start


def runs(case: Path, nx: int, counts: list[int]) -> None:
    """Print the wall time of a run of ``case`` for each number of outputs in ``counts``."""
    with tempfile.TemporaryDirectory(dir=".") as tmp:
        run_seconds(case, nx, counts[0], Path(tmp) / "warm")  # compiles, if need be
        for n in counts:
            seconds = run_seconds(case, nx, n, Path(tmp) / f"out{n}")
            print(f"{case.name} {nx}^2, {n} outputs: {seconds:.1f} s", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nx", type=int, default=256)
    parser.add_argument("--outputs", type=int, default=1000)
    parser.add_argument("--fields", type=int, default=8, choices=range(1, len(NAMES) + 1))
    parser.add_argument("--single", type=int, default=0, metavar="N")
    parser.add_argument("--runs", type=int, nargs="+", metavar="N")
    parser.add_argument("--case", default="evaporating-cloud-2d")
    args = parser.parse_args()
    if args.runs:
        cases = Path(__file__).resolve().parents[1] / "cases"
        runs(cases / args.case, args.nx, args.runs)
        return
    x = (np.arange(args.nx) + 0.5) / args.nx
    fields = NAMES[: args.fields]
    mib = 8 * args.fields * args.nx**2 / 2**20
    print(f"{args.outputs} outputs of {args.fields} fields on {args.nx}^2 ({mib:.1f} MiB each)")
    with tempfile.TemporaryDirectory(dir=".") as tmp:
        seconds, per_file = publish(Path(tmp) / "fields.nc", x, fields, args.outputs)
    report(seconds, per_file, "bounded files")
    if args.single:
        output.SET_BYTES = math.inf  # one file that takes every output
        with tempfile.TemporaryDirectory(dir=".") as tmp:
            seconds, _ = publish(Path(tmp) / "fields.nc", x, fields, args.single)
        report(seconds, args.single, "one file")


if __name__ == "__main__":
    main()
