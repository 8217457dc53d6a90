"""Shipped cases run on 1 and more threads: the speed-up a user sees, and where a step goes.

    python benchmarks/shipped_runs.py
    python benchmarks/shipped_runs.py --threads 1 2 3 --run spray-jet-2d mesh.nx=128 mesh.ny=64

Default runs: ``cases/spray-jet-2d`` at 128 x 64 cells and ``cases/evaporating-cloud-2d``
at its own size, on 1 thread and on every usable core. For each run and thread count:

1. **The run as a user runs it:** ``spraysolver run`` in a fresh process, after one
   untimed run that fills the kernel cache. Reported: the ``run.json`` wall time, its
   ``startup_s`` (loading the kernels, the first output), the speed-up of the wall time over
   the one-thread run of the same invocation, and whether every variable of ``fields.nc``
   holds the same bits as the one-thread run's.
2. **Where a step goes:** the first ``--split-steps`` steps of the same run in this
   process, each part timed by wrapping it: the gas half steps (``Gas.advance``), the
   parcel step, the parcels' sort, boundaries and injection, the time step
   (``stable_dt``), and the rest of ``Simulation.step``. Within each part, the time this
   thread spends in ``threads.run_pieces`` is the *shared* work (the kernels the other
   threads help with); the remainder runs on one thread whatever the thread count (ghost
   fills, primitives, the injection's sampling, Python between kernels). Reported in ms per
   step.

Times are wall seconds: measure on a quiet machine (no other run, suite or campaign).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import netCDF4
import numpy as np

CASES = Path(__file__).resolve().parents[1] / "cases"
DEFAULT_RUNS = [["spray-jet-2d", "mesh.nx=128", "mesh.ny=64"], ["evaporating-cloud-2d"]]


def cli_run(case: Path, sets: list[str], threads: int, out: Path) -> dict:
    """``spraysolver run`` in a fresh process; its ``run.json``."""
    command = [sys.executable, "-m", "spraysolver", "run", str(case), "--out", str(out)]
    command += ["--threads", str(threads), "--overwrite"]
    for item in sets:
        command += ["--set", item]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((out / "run.json").read_text(encoding="utf-8"))


def same_fields(a: Path, b: Path) -> bool:
    """Every variable of two ``fields.nc`` files holds the same bits (attributes aside)."""
    with netCDF4.Dataset(a / "fields.nc") as da, netCDF4.Dataset(b / "fields.nc") as db:
        if set(da.variables) != set(db.variables):
            return False
        for name in da.variables:
            x, y = da.variables[name][...], db.variables[name][...]
            if np.asarray(x).tobytes() != np.asarray(y).tobytes():
                return False
    return True


def split_steps(case: Path, sets: list[str], threads: int, steps: int) -> dict[str, float]:
    """Seconds per step of each part of the first ``steps`` steps, this process, and of its
    shared (``run_pieces``) work."""
    import spraysolver.threads as threads_module
    from spraysolver.case.load import load_case
    from spraysolver.simulation import Simulation

    threads_module.set_threads(threads)
    sim = Simulation(load_case(case, sets))
    dt, _ = sim.stable_dt()
    sim.step(dt)  # load the kernels
    timers: dict[str, float] = defaultdict(float)
    part = ["other"]

    def timed(name, function):
        def wrapper(*args, **kwargs):
            outer, part[0] = part[0], name
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                seconds = time.perf_counter() - t0
                timers[name] += seconds
                part[0] = outer
                if outer != "other":  # the sort, inside the parcel step
                    timers[f"{outer} (inside)"] += seconds

        return wrapper

    shared = threads_module.run_pieces

    def pieces(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return shared(*args, **kwargs)
        finally:
            timers[f"{part[0]} shared"] += time.perf_counter() - t0

    for module in [m for name, m in sys.modules.items() if name.startswith("spraysolver.")]:
        if getattr(module, "run_pieces", None) is shared:
            module.run_pieces = pieces
    gas, spray, coupler = sim.gas, sim.spray, sim.coupler
    gas.advance = timed("gas", gas.advance)
    if coupler is not None:
        coupler._kernel.advance = timed("parcels", coupler._kernel.advance)
        spray.parcels.sort_by_cell = timed("sort", spray.parcels.sort_by_cell)
        spray.apply_boundaries = timed("boundaries", spray.apply_boundaries)
        spray.inject = timed("injection", spray.inject)
    t0 = time.perf_counter()
    for _ in range(steps):
        if sim.time >= sim.case.time.end:
            break
        dt, _ = timed("dt", sim.stable_dt)()
        sim.step(min(dt, sim.case.time.end - sim.time))
    total = time.perf_counter() - t0
    for module in [m for name, m in sys.modules.items() if name.startswith("spraysolver.")]:
        if getattr(module, "run_pieces", None) is pieces:
            module.run_pieces = shared
    done = sim.steps - 1
    per_step = {name: seconds / done for name, seconds in timers.items()}
    per_step["step"] = total / done
    per_step["steps"] = done
    return per_step


PARTS = ("gas", "parcels", "sort", "boundaries", "injection", "dt")


def describe(split: dict[str, float]) -> str:
    """One line: the step, its shared work and each part's shared / single-thread ms."""
    ms = 1e3
    shared = sum(v for k, v in split.items() if k.endswith(" shared"))
    parts = []
    for name in PARTS:
        if name not in split:
            continue
        own = split[name] - split.get(f"{name} (inside)", 0.0)  # the parcels hold the sort
        inside_shared = split.get(f"{name} shared", 0.0)
        parts.append(f"{name} {inside_shared * ms:.3f}+{(own - inside_shared) * ms:.3f}")
    timed_parts = sum(split[name] for name in PARTS if name in split)
    timed_parts -= split.get("parcels (inside)", 0.0)  # the sort is inside the parcel step
    rest = split["step"] - timed_parts
    return (
        f"{split['step'] * ms:.3f} ms/step over {split['steps']:.0f} steps: shared "
        f"{shared * ms:.3f} ms ({shared / split['step']:.0%}), single-thread "
        f"{(split['step'] - shared) * ms:.3f} ms; by part (shared+single, ms): "
        + ", ".join(parts)
        + f", rest of the step {rest * ms:.3f}"
    )


def main(argv: list[str] | None = None) -> int:
    from spraysolver.threads import usable_cores

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--run",
        nargs="+",
        action="append",
        metavar=("CASE", "KEY=VALUE"),
        help="a case of cases/ (or a directory) and its overrides; repeatable",
    )
    parser.add_argument("--threads", type=int, nargs="+", help="default: 1 and every core")
    parser.add_argument("--split-steps", type=int, default=2000, help="steps split (2000)")
    args = parser.parse_args(argv)
    runs = args.run or DEFAULT_RUNS
    counts = args.threads or sorted({1, usable_cores()})
    scratch = Path(tempfile.mkdtemp(prefix="shipped-runs-"))
    for name, *sets in runs:
        case = Path(name) if Path(name).is_dir() else CASES / name
        label = " ".join([case.name, *sets])
        cli_run(case, sets, counts[0], scratch / "warm")  # fill the kernel cache
        base = None
        for n in counts:
            out = scratch / f"{case.name}-{n}"
            record = cli_run(case, sets, n, out)
            wall = record["wall_time_s"]
            if base is None:
                base = (wall, out)
            same = "identical to 1 thread" if same_fields(base[1], out) else "FILES DIFFER"
            print(
                f"{label}, {n} thread(s): run.json wall {wall:.2f} s (startup "
                f"{record['startup_s']:.2f} s), {record['steps']} steps, speed-up "
                f"{base[0] / wall:.2f}x; fields.nc {same}",
                flush=True,
            )
        for n in counts:
            split = subprocess_split(case, sets, n, args.split_steps)
            print(f"  split, {n} thread(s): {describe(split)}", flush=True)
    return 0


def subprocess_split(case: Path, sets: list[str], threads: int, steps: int) -> dict[str, float]:
    """``split_steps`` in a fresh process (the thread pool and the wrappers stay its own)."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import shipped_runs; "
        "print(json.dumps(shipped_runs.split_steps(sys.argv[2], json.loads(sys.argv[3]), "
        "int(sys.argv[4]), int(sys.argv[5]))))"
    )
    here = str(Path(__file__).resolve().parent)
    done = subprocess.run(
        [sys.executable, "-c", code, here, str(case), json.dumps(sets), str(threads), str(steps)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    raise SystemExit(main())
