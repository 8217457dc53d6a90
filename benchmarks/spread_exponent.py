"""How fast the spread falls with the parcels at a fixed mesh, with a 95 % interval.

    python benchmarks/spread_exponent.py DIR base-4:base-16 linear-4:linear-16 [--metric Yv_L2]

For each pair ``A:B`` of rules of a finished campaign (``DIR/campaign.nc``) and each mesh
both ran on, the exponent ``e`` of ``sigma ∝ ppc^-e`` between their parcels per cell,
``e = -ln(sigma_B / sigma_A) / ln(ppc_B / ppc_A)`` (``sigma`` the per-cell spread of the
metric, ``M_cell_std``), with the studentized jackknife interval over seeds that
``campaign report`` gives the spread order (``analysis.convergence.order_interval`` with
``ln ppc`` in place of ``ln dx``). Independent parcels give ``e = 1/2``. The interval takes
the two rules' seeds as independent; rules that share seed numbers may be positively
correlated, which makes it wider than it need be, not narrower.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from spraysolver.analysis.convergence import order_interval


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", type=Path, help="finished campaign output directory")
    parser.add_argument("pairs", nargs="+", help="rule pairs A:B (fewer parcels first)")
    parser.add_argument("--metric", default="Yv_L2", help="an L2 metric (default Yv_L2)")
    args = parser.parse_args(argv)
    with xr.open_dataset(args.directory / "campaign.nc") as ds:
        ds.load()
    print(f"{'pair':24} {'nx':>5} {'ppc':>13} {'sigma':>21} {'exponent [95 %]':>24}")
    for pair in args.pairs:
        a, b = pair.split(":")
        for nx in ds["nx"].values:
            cells = float(ds["n_cells"].sel(nx=nx))
            ppc = np.array([float(ds["n_parcels_target"].sel(rule=r, nx=nx)) for r in (a, b)])
            rows = np.array(
                [ds[f"{args.metric}_deviation"].sel(rule=r, nx=nx).values for r in (a, b)], float
            )
            if ppc[0] == ppc[1] or not np.isfinite(rows).any(axis=1).all():
                continue  # the same parcels (no exponent), or a mesh one rule did not run
            sigma = [float(ds[f"{args.metric}_cell_std"].sel(rule=r, nx=nx)) for r in (a, b)]
            fit = order_interval(ppc / cells, rows, "spread")
            low, high = fit.bounds()
            print(
                f"{pair:24} {int(nx):5d} {ppc[0] / cells:6.3g}->{ppc[1] / cells:<6.3g} "
                f"{sigma[0]:10.4g}->{sigma[1]:<10.4g} {-fit.order:8.3f} [{-high:.3f}, {-low:.3f}]"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
