"""Do the spread model's prediction bands cover the next level? Checked on finished campaigns.

For every campaign directory given, every L2 metric and every level ``k`` after the first
two, the spread model of ``campaign plan`` (``spraysolver.campaign.spread``) is fitted to
the measured per-cell spreads on the levels before ``k`` (its finest three) of each family of
rules: rules that differ only in their parcel numbers (not in sampling, kernel or ``set``),
which one law describes, as ``campaign plan --fit`` is told to take them. Each rule's
measured spread at level ``k`` (at the parcels it used there) is compared with the 95 %
prediction band. Prints one line per prediction and the fraction covered.

With ``--pilot RULE`` the fit for level ``k`` also holds RULE's spread at level ``k``, and
only the other rules are predicted: the band a user's ``campaign plan`` gives for a level
the pilot has already run (a law that changes between the last two meshes is then in the
fit, not beyond it). Rules that share their runs at a level (the same parcels) are one
prediction there. The bands are those of ``campaign plan``: floored by the measured
spreads' own variance over the seeds; ``--no-floor`` gives the bands of the residuals alone,
``--finest N`` a fit to the finest ``N`` levels before ``k`` (99: all of them), and
``--leave-out RULE ...`` skips the families of those rules (runs that another campaign given
already counts).

    python benchmarks/spread_bands.py DIR [DIR ...] [--pilot RULE] [--no-floor] [--finest N]
        [--leave-out RULE ...]
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np
import xarray as xr

from spraysolver.analysis.convergence import metric_names
from spraysolver.campaign import plan, spread

PARCEL_NUMBER_KEYS = {
    *("name", "rule", "n_ref", "nx_ref", "exponent", "order", "expected_order", "levels"),
    *("metric", "error", "pilot"),
}
"""The keys of a ``[[rule]]`` that set only how many parcels it runs (and its label)."""


def families(ds: xr.Dataset) -> list[list[str]]:
    """The campaign's rules grouped by every key but their parcel numbers, in order."""
    groups: dict[str, list[str]] = {}
    for rule in tomllib.loads(ds.attrs["campaign_toml"]).get("rule", []):
        key = repr(sorted((k, repr(v)) for k, v in rule.items() if k not in PARCEL_NUMBER_KEYS))
        groups.setdefault(key, []).append(rule["name"])
    return list(groups.values())


def predictions(
    directory: Path, pilot: str | None = None, floor: bool = True, leave_out: tuple = ()
) -> list[tuple[str, str, int, float, float, float]]:
    """``(metric, rule, nx, measured, low, high)`` of every next-level prediction (with
    ``pilot``'s spread at that level in the fit, when given; without the bands' floor of
    measurement variance when ``floor`` is false; none of the families holding a rule named
    in ``leave_out``)."""
    found = []
    with xr.open_dataset(directory / "campaign.nc") as ds:
        ds.load()
    rules = [str(r) for r in ds["rule"].values]
    nx, dx = ds["nx"].values, ds["dx"].values
    fitted = [
        f
        for f in families(ds)
        if (pilot is None or pilot in f) and not set(f) & set(leave_out)
    ]
    for metric in metric_names(ds):
        if ds[metric].attrs.get("norm") != "L2":
            continue
        points = plan.measured(ds, metric)  # (rule, nx) arrays
        sigma, ppc = points["sigma"], points["ppc"]
        if not floor:
            points["variance"] = None
        for family, k in [(f, k) for f in fitted for k in range(2, len(nx))]:
            before = np.zeros_like(sigma, bool)
            before[[rules.index(r) for r in family], :k] = True
            if pilot is not None:
                before[rules.index(pilot), k] = True
            try:
                model = spread.fit(
                    **{key: v if v is None else v[before] for key, v in points.items()}
                )
            except ValueError:
                continue
            seen = (
                set()
                if pilot is None
                else {(ppc[rules.index(pilot), k], sigma[rules.index(pilot), k])}
            )
            for r, rule in [(rules.index(name), name) for name in family]:
                # two rules with the same parcels at a level are the same runs: one prediction
                same = (ppc[r, k], sigma[r, k]) in seen
                seen.add((ppc[r, k], sigma[r, k]))
                if not same and np.isfinite(sigma[r, k]) and sigma[r, k] > 0:
                    low, high = model.band(float(dx[k]), float(ppc[r, k]))
                    if np.isfinite(low):
                        found.append((metric, rule, int(nx[k]), float(sigma[r, k]), low, high))
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", type=Path, nargs="+", metavar="DIR")
    parser.add_argument("--pilot", help="a rule whose spread at the predicted level is fitted")
    parser.add_argument(
        "--no-floor",
        action="store_true",
        help="bands from the fit's residuals alone, without the spreads' measurement variance",
    )
    parser.add_argument(
        "--finest",
        type=int,
        default=spread.FINEST,
        help=f"how many of the finest levels the law is fitted to (default {spread.FINEST})",
    )
    parser.add_argument(
        "--leave-out",
        nargs="+",
        default=(),
        metavar="RULE",
        help="leave out the families of these rules (runs another campaign already counts)",
    )
    args = parser.parse_args(argv)
    spread.FINEST = args.finest
    inside, summary = [], []
    for directory in args.dirs:
        hits, widths = [], []
        for metric, rule, nx, measured, low, high in predictions(
            directory, args.pilot, not args.no_floor, args.leave_out
        ):
            hits.append(low <= measured <= high)
            widths.append(high / low)
            print(
                f"{directory.name:<28}{metric:<8}{rule:<12}{nx:>5}  {measured:.4g} in "
                f"[{low:.4g}, {high:.4g}]: {'yes' if hits[-1] else 'NO'}"
            )
        inside += hits
        if hits:
            summary.append(
                f"{directory.name}: covered {sum(hits)} of {len(hits)}, "
                f"median width (high / low) {np.median(widths):.3g}"
            )
    print("\n".join(summary))
    print(f"covered {sum(inside)} of {len(inside)} ({np.mean(inside):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
