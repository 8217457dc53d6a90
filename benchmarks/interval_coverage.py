"""Coverage of the intervals `campaign report` prints, measured by replication on real runs.

One campaign with many seeds per level is split into disjoint ensembles of 4, 8 and 16
seeds. Each ensemble gets the intervals the report would give it (the mean error of each
level, the order of the mean error, the order of the per-cell spread:
``spraysolver.analysis.convergence``); the value each interval is meant to contain is
estimated from all the seeds pooled. The coverage is the fraction of ensembles whose 95 %
interval contains it (the pooled estimate has its own noise, smaller by the square root of
the number of ensembles, which widens the apparent miss rate a little).

    python benchmarks/interval_coverage.py cloud --out /tmp/coverage-cloud --workers 2
    python benchmarks/interval_coverage.py injected --out /tmp/coverage-injected --workers 2

``cloud`` is ``cases/evaporating-cloud-1d`` at 2e-4 s on 16-64 cells (fixed parcels per
cell, 64 per cell); ``injected`` is ``cases/injected-spray-1d`` on 16-64 cells (16 parcels
per cell injected). Both use 320 seeds per level (20 ensembles of 16), a lattice-free
reference of 8 seeds at 128 cells, and take a few minutes to an hour of one core. A
finished campaign in ``--out`` is reused (``campaign run`` skips completed runs).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np

from spraysolver.analysis.convergence import level_interval, order_interval
from spraysolver.analysis.outputs import open_fields
from spraysolver.campaign import metrics

CASES = Path(__file__).resolve().parents[1] / "cases"

STUDIES = {
    "cloud": (
        "evaporating-cloud-1d",
        '{ "time.end" = 2.0e-4, "output.interval" = 1.0e-4, "output.checkpoint_every" = 0 }',
        64,
    ),
    "injected": (
        "injected-spray-1d",
        '{ "output.interval" = 5.0e-4, "output.checkpoint_every" = 0 }',
        256,
    ),
}
"""Per study: the shipped case, its campaign ``set`` and the parcels per source at 16 cells."""

LEVELS = [16, 32, 64]
SIZES = (4, 8, 16)


def campaign_text(study: str, seeds: int) -> str:
    case, settings, n_ref = STUDIES[study]
    return f"""\
description = "interval coverage by replication ({study})"
case = "{CASES / case}"
levels = {LEVELS}
seeds = {seeds}
set = {settings}

[[rule]]
name = "b0"
rule = "fixed-per-cell"
n_ref = {n_ref}
nx_ref = 16

[reference]
nx = 128
rule = "fixed-per-cell"
n_ref = {n_ref}
nx_ref = 16
seeds = 8

[[metric]]
name = "Yv_L2"
field = "Y_vapor"
norm = "L2"

[[metric]]
name = "T_L2"
field = "T"
norm = "L2"
"""


def final_fields(level: Path, field: str, seeds: int) -> np.ndarray:
    """The last output of ``field`` of seeds 1..``seeds`` of one level (seeds x cells)."""
    rows = []
    for seed in range(1, seeds + 1):
        with open_fields(level / f"seed{seed}") as ds:  # fields.nc and any files after it
            rows.append(metrics.field_at(ds, field, None))
    return np.array(rows)


def errors_of(fields: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The L2 error of each seed against the reference mean restricted to its cells by exact
    averaging (the campaign's field metric)."""
    coarse = reference.reshape(fields.shape[1], -1).mean(axis=1)
    return np.sqrt(np.mean((fields - coarse) ** 2, axis=1))


def deviations(fields: np.ndarray) -> np.ndarray:
    """The L2 deviation of each seed from its ensemble's mean (``M_deviation``)."""
    return np.sqrt(np.mean((fields - fields.mean(axis=0)) ** 2, axis=1))


def coverage(out: Path, metric: str, field: str, seeds: int) -> dict[str, dict[int, float]]:
    """Per interval kind and ensemble size, the fraction of ensembles that cover (the errors
    computed from the runs' files, as the campaign's metric computes them)."""
    reference = final_fields(out / "reference" / "reference" / "nx128", field, 8).mean(axis=0)
    fields = [final_fields(out / "runs" / "b0" / f"nx{nx}", field, seeds) for nx in LEVELS]
    errors = np.array([errors_of(f, reference) for f in fields])  # (nx, seed)
    dx = 1.0 / np.array(LEVELS, float)  # the orders need only the ratios
    pooled_dev = np.array([deviations(f) for f in fields])
    true_order = order_interval(dx, errors).order
    true_spread = order_interval(dx, pooled_dev, "spread").order
    true_mean = errors.mean(axis=1)
    found: dict[str, dict[int, float]] = {"level error": {}, "error order": {}, "spread order": {}}
    for size in SIZES:
        hits = {kind: [] for kind in found}
        for start in range(0, seeds - size + 1, size):
            pick = slice(start, start + size)
            rows = errors[:, pick]
            for k, row in enumerate(rows):
                low, high = level_interval(row)
                hits["level error"].append(low <= true_mean[k] <= high)
            low, high = order_interval(dx, rows).bounds()
            hits["error order"].append(low <= true_order <= high)
            dev = np.array([deviations(f[pick]) for f in fields])
            low, high = order_interval(dx, dev, "spread").bounds()
            hits["spread order"].append(low <= true_spread <= high)
        for kind, h in hits.items():
            found[kind][size] = (float(np.mean(h)), len(h))
    print(
        f"{metric}: pooled error order {true_order:.3f}, spread order {true_spread:.3f}"
        f" ({seeds} seeds per level)"
    )
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", choices=sorted(STUDIES))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seeds", type=int, default=320)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--analyse-only", action="store_true", help="analyse the runs already in --out"
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    toml = args.out / "campaign.toml"
    if not args.analyse_only:
        toml.write_text(campaign_text(args.study, args.seeds), encoding="utf-8")
        run = [sys.executable, "-m", "spraysolver", "campaign", "run", str(toml)]
        out = ["--out", str(args.out / "output"), "--workers", str(args.workers)]
        subprocess.run([*run, *out], check=True)
    print(f"{'interval':<14}{'metric':<8}" + "".join(f"{n:>4} seeds" for n in SIZES))
    for metric, field in (("Yv_L2", "Y_vapor"), ("T_L2", "T")):
        for kind, by_size in coverage(args.out / "output", metric, field, args.seeds).items():
            cells = "".join(f"{by_size[n][0]:>6.2f} ({by_size[n][1]})" for n in SIZES)
            print(f"{kind:<14}{metric:<8}{cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
