"""Where a first run's compilation goes: the compile time of each kernel specialization.

    python benchmarks/compile_times.py cases/evaporating-cloud-1d
    python benchmarks/compile_times.py cases/injected-spray-1d --set mesh.nx=32 --top 15

Runs ``spraysolver run CASE`` once in this process with an empty kernel cache (a new
``XDG_CACHE_HOME`` and no ``NUMBA_CACHE_DIR``, so every kernel compiles, as in a fresh
install) and records numba's compile events (``numba.core.event``, kind
``numba:compile``: one START and one END per specialization, nested when a kernel compiles
the functions it calls). Prints, per specialization, its wall time inclusive and exclusive
of the specializations compiled inside it, largest exclusive first (argument types cut
to 60 characters; ``--json`` keeps them whole), then the sum of the
exclusive times (the whole compilation), the number of specializations, the number of
distinct functions and the run's wall time. Times are wall seconds: measure on a quiet
machine. ``--json FILE`` also writes the table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("case", help="case directory")
    parser.add_argument("--set", action="append", default=[], help="case override KEY=VALUE")
    parser.add_argument("--top", type=int, default=25, help="rows to print (default 25)")
    parser.add_argument("--json", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)
    scratch = Path(tempfile.mkdtemp(prefix="compile-times-"))
    os.environ["XDG_CACHE_HOME"] = str(scratch / "cache")  # before numba is imported
    os.environ.pop("NUMBA_CACHE_DIR", None)
    from numba.core import event

    from spraysolver.cli import main as spraysolver_main

    run = ["run", args.case, "--out", str(scratch / "run"), "--quiet"]
    for item in args.set:
        run += ["--set", item]
    start = time.perf_counter()
    with event.install_recorder("numba:compile") as recorder:
        code = spraysolver_main(run)
    wall = time.perf_counter() - start
    if code != 0:
        print(f"spraysolver run exited {code}", file=sys.stderr)
        return code
    rows = exclusive_times(recorder.buffer)
    total = sum(r["exclusive_s"] for r in rows)
    functions = {r["function"] for r in rows}
    print(f"{'exclusive s':>11} {'inclusive s':>11}  function (argument types)")
    for r in rows[: args.top]:
        types = r["args"] if len(r["args"]) <= 60 else r["args"][:57] + "..."
        print(f"{r['exclusive_s']:11.2f} {r['inclusive_s']:11.2f}  {r['function']} {types}")
    print(
        f"compilation {total:.1f} s in {len(rows)} specializations of {len(functions)} "
        f"functions; run wall time {wall:.1f} s"
    )
    if args.json:
        args.json.write_text(json.dumps({"wall_s": wall, "compile_s": total, "rows": rows}))
    return 0


def exclusive_times(buffer: list) -> list[dict]:
    """Per compiled specialization, from the recorder's ``(timestamp, Event)`` pairs: the
    inclusive wall time (END - START) and the exclusive one (less the inclusive times of
    the specializations that started and ended inside it), largest exclusive first."""
    stack: list[list] = []  # [name, args, start, time of children]
    rows = []
    for stamp, ev in buffer:
        data = ev.data or {}
        dispatcher = data.get("dispatcher")
        name = getattr(getattr(dispatcher, "py_func", None), "__qualname__", str(dispatcher))
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "")
        if ev.is_start:
            stack.append([f"{module}.{name}", str(data.get("args", "")), stamp, 0.0])
            continue
        function, types, begun, children = stack.pop()
        inclusive = stamp - begun
        if stack:
            stack[-1][3] += inclusive
        rows.append(
            {
                "function": function,
                "args": types,
                "inclusive_s": inclusive,
                "exclusive_s": inclusive - children,
            }
        )
    return sorted(rows, key=lambda r: -r["exclusive_s"])


if __name__ == "__main__":
    sys.exit(main())
