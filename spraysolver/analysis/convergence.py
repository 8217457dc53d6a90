"""Convergence analysis of a campaign, from ``DIR/campaign.nc`` alone (xarray, numpy, scipy).

    python postprocess/convergence.py DIR [--deterministic-order Q] [--bootstrap B]

(also ``spraysolver campaign report DIR``) prints the error table and writes
``DIR/convergence.nc``, ``DIR/convergence.csv`` and ``DIR/convergence_<metric>.png``.
It imports nothing else from spraysolver: the netCDF file is the interface.

Per metric, rule and level ``nx`` (cell size ``dx``), over the seeds ``s = 1..n``:

- ``mean_error = mean_s E_s`` and ``error_std = std_s E_s`` (``ddof = 1``);
- ``bias`` = norm of (ensemble mean field - reference) and ``cell_std`` = norm of the
  per-cell std over seeds, both computed by the campaign (``M_bias``, ``M_cell_std``);
  the ensemble mean of ``n`` seeds still carries noise of variance ``std^2 / n`` per cell,
  so for L2 metrics ``bias_debiased = sqrt(max(bias^2 - cell_std^2 / n, 0))`` removes it
  (unbiased in ``bias^2``; NaN for the other norms, where no such identity holds);
- ``observed_order``: least-squares slope of ``log mean_error`` against ``log dx``;
  its 95 % confidence interval is the percentile bootstrap (Efron & Tibshirani, *An
  Introduction to the Bootstrap*, 1993, ch. 13): the seeds of every level are resampled
  with replacement ``B`` times, independently per level (different levels use independent
  parcel samples), and the slope recomputed;
- the error model of ``docs/theory.md``, ``E^2 = A dx^(2q) + B dx^(1+b)`` with ``q`` the
  deterministic order (default 2) and ``b`` the rule's exponent, fitted to ``mean_s E_s^2``
  by non-negative least squares in relative terms (each level weighted by ``1/E^2``);
  ``deterministic_part = sqrt(A dx^(2q))`` and ``statistical_part = sqrt(B dx^(1+b))``
  (when ``2q = 1 + b``, e.g. b = 3 with q = 2, the two parts have the same shape and only
  their sum is determined: the fit then reports it all as deterministic);
- ``theoretical_order = min((1 + b)/2, q)``;
- ``spread_order``: least-squares slope of ``log cell_std`` against ``log dx``, the order of
  the statistical error alone (``(1 + b)/2`` in the transient theory); for L2 metrics its
  95 % interval resamples the seeds of every level as above, through the per-seed
  deviations from the ensemble mean (``M_deviation``: ``cell_std^2 = sum_s M_deviation^2 /
  (n - 1)``);
- Richardson extrapolation and the grid convergence index (Roache, *Verification and
  Validation in Computational Science and Engineering*, 1998, ch. 5) of the ensemble-mean
  functional ``f`` (``M_functional``) on the three finest levels ``f1`` (finest), ``f2``,
  ``f3`` with constant ratio ``r``: ``p = ln((f3 - f2)/(f2 - f1)) / ln r``,
  ``f_ext = f1 + (f1 - f2)/(r^p - 1)``, ``GCI_fine = 1.25 |(f1 - f2)/f1| / (r^p - 1)``;
  only where the data allow it (three levels, constant ratio, monotone convergence),
  else NaN and ``richardson_note`` says why.

Exit status: 0, or 2 with one line on stderr for bad input (no campaign.nc, not a
campaign file).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.optimize import nnls

from spraysolver.analysis.cf import cf_dataset

GCI_SAFETY = 1.25
"""Roache's safety factor for a three-grid study."""
CONFIDENCE = 0.95
LEVEL_KEYS = ("mean_error", "bias", "bias_debiased", "error_std", "cell_std",
              "deterministic_part", "statistical_part", "rms_error", "n_seeds")  # fmt: skip
"""Results per (metric, rule, level), in table order."""
RULE_KEYS = ("observed_order", "order_ci_low", "order_ci_high", "theoretical_order",
             "spread_order", "spread_ci_low", "spread_ci_high", "fit_A", "fit_B",
             "richardson_order", "richardson_extrapolated", "gci_fine")  # fmt: skip
"""Results per (metric, rule)."""


class InputError(ValueError):
    """Bad input: the file and one line saying what is wrong with it."""

    def __init__(self, path: Path, message: str) -> None:
        self.path, self.message = path, message
        super().__init__(f"{path}: {message}")


def observed_order(dx: np.ndarray, error: np.ndarray) -> float:
    """Least-squares slope of ``log error`` against ``log dx`` over the finite, positive
    errors; NaN with fewer than two."""
    ok = np.isfinite(error) & (error > 0)
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(dx[ok]), np.log(error[ok]), 1)[0])


def _mean(draws: np.ndarray) -> np.ndarray:
    return draws.mean(axis=1)


def _spread(draws: np.ndarray) -> np.ndarray:
    """``sqrt(sum d^2 / (n - 1))`` of deviations ``d``: the L2 ``cell_std`` they make."""
    return np.sqrt(np.sum(draws**2, axis=1) / (draws.shape[1] - 1))


def bootstrap_order(
    dx: np.ndarray,
    errors: np.ndarray,
    resamples: int,
    rng: np.random.Generator,
    statistic: Callable[[np.ndarray], np.ndarray] = _mean,
) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the order of ``statistic`` (``errors``: levels
    x seeds; by default the mean error, ``observed_order``).

    Every resample draws, for every level independently, as many seeds as it has finite
    values, with replacement, and refits the slope of the resampled statistic (vectorised
    over the resamples: ``slope = sum (x - x_m)(y - y_m) / sum (x - x_m)^2``, ``x = log dx``,
    ``y = log statistic``).
    """
    keep = [k for k, row in enumerate(errors) if np.isfinite(row).any()]
    rows = [errors[k][np.isfinite(errors[k])] for k in keep]
    if len(rows) < 2 or all(len(row) < 2 for row in rows):
        return math.nan, math.nan
    means = np.column_stack(
        [statistic(row[rng.integers(0, len(row), (resamples, len(row)))]) for row in rows]
    )
    x = np.log(dx[keep])
    with _quiet():
        y = np.log(np.where(means > 0, means, np.nan))
    x = x - x.mean()
    slopes = (y - y.mean(axis=1, keepdims=True)) @ x / (x @ x)
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.nanpercentile(slopes, [tail, 100 - tail])
    return float(low), float(high)


def fit_error_model(dx: np.ndarray, mse: np.ndarray, q: float, b: float) -> tuple[float, float]:
    """``(A, B) >= 0`` of ``mse = A dx^(2q) + B dx^(1+b)``, relative least squares."""
    ok = np.isfinite(mse) & (mse > 0)
    if ok.sum() < 2:
        return math.nan, math.nan
    basis = np.column_stack([dx[ok] ** (2 * q), dx[ok] ** (1 + b)])
    weights = 1.0 / mse[ok]
    (a, bb), _ = nnls(basis * weights[:, None], mse[ok] * weights)
    return float(a), float(bb)


def richardson(dx: np.ndarray, f: np.ndarray) -> tuple[float, float, float, str]:
    """``(order p, extrapolated f, GCI_fine, note)`` from the three finest levels."""
    ok = np.isfinite(f)
    dx, f = dx[ok], f[ok]
    if len(f) < 3:
        return math.nan, math.nan, math.nan, "needs three levels"
    order = np.argsort(dx)[:3]  # finest first
    (h1, h2, h3), (f1, f2, f3) = dx[order], f[order]
    r = h2 / h1
    if not math.isclose(h3 / h2, r, rel_tol=1e-9):
        return math.nan, math.nan, math.nan, "refinement ratio not constant"
    e21, e32 = f2 - f1, f3 - f2
    if e21 == 0 or e32 / e21 <= 0:
        return math.nan, math.nan, math.nan, "not monotone (oscillatory or converged)"
    p = math.log(e32 / e21) / math.log(r)
    if p <= 0:
        return p, math.nan, math.nan, "diverging"
    extrapolated = f1 - e21 / (r**p - 1)
    gci = GCI_SAFETY * abs(e21 / f1) / (r**p - 1) if f1 != 0 else math.nan
    return p, extrapolated, gci, ""


def metric_names(ds: xr.Dataset) -> list[str]:
    """The metrics of a campaign file (variables on (rule, nx, seed) with a norm)."""
    return [
        name
        for name, var in ds.data_vars.items()
        if var.dims == ("rule", "nx", "seed") and "norm" in var.attrs
    ]


def analyse(ds: xr.Dataset, q: float = 2.0, resamples: int = 2000, seed: int = 0) -> xr.Dataset:
    """The convergence dataset of a campaign (see the module docstring for the formulas)."""
    metrics = metric_names(ds)
    rules = [str(r) for r in ds["rule"].values]
    dx = np.asarray(ds["dx"].values, float)
    rng = np.random.default_rng(seed)
    shape3, shape2 = (len(metrics), len(rules), len(dx)), (len(metrics), len(rules))
    per_level = {k: np.full(shape3, np.nan) for k in LEVEL_KEYS}
    per_rule = {k: np.full(shape2, np.nan) for k in RULE_KEYS}
    notes = np.full(shape2, "", dtype=object)
    for m, name in enumerate(metrics):
        for r, rule in enumerate(rules):
            errors = np.asarray(ds[name].sel(rule=rule).values, float)  # (nx, seed)
            n = np.isfinite(errors).sum(axis=1)
            with _quiet():
                mean = np.nanmean(errors, axis=1)
                std = np.nanstd(errors, axis=1, ddof=1)
                mse = np.nanmean(errors**2, axis=1)
            b = float(ds["exponent_b"].sel(rule=rule))
            A, B = fit_error_model(dx, mse, q, b)
            lv = per_level
            lv["mean_error"][m, r], lv["error_std"][m, r] = mean, np.where(n > 1, std, np.nan)
            lv["rms_error"][m, r], lv["n_seeds"][m, r] = np.sqrt(mse), n
            lv["bias"][m, r] = ds[f"{name}_bias"].sel(rule=rule).values
            lv["cell_std"][m, r] = ds[f"{name}_cell_std"].sel(rule=rule).values
            if ds[name].attrs["norm"] == "L2":
                noise = lv["cell_std"][m, r] ** 2 / np.maximum(n, 1)
                lv["bias_debiased"][m, r] = np.sqrt(np.maximum(lv["bias"][m, r] ** 2 - noise, 0))
            lv["deterministic_part"][m, r] = np.sqrt(A * dx ** (2 * q))
            lv["statistical_part"][m, r] = np.sqrt(B * dx ** (1 + b))
            low, high = bootstrap_order(dx, errors, resamples, rng)
            spread_low = spread_high = math.nan
            deviation = f"{name}_deviation"
            if deviation in ds and ds[name].attrs["norm"] == "L2":
                deviations = np.asarray(ds[deviation].sel(rule=rule).values, float)
                deviations[n < 2] = np.nan  # a spread needs two seeds
                spread_low, spread_high = bootstrap_order(
                    dx, deviations, resamples, rng, statistic=_spread
                )
            with _quiet():
                functional = np.nanmean(ds[f"{name}_functional"].sel(rule=rule).values, axis=1)
            p, f_ext, gci, note = richardson(dx, functional)
            values = {
                "observed_order": observed_order(dx, mean),
                "order_ci_low": low,
                "order_ci_high": high,
                "theoretical_order": min((1 + b) / 2, q),
                "spread_order": observed_order(dx, lv["cell_std"][m, r]),
                "spread_ci_low": spread_low,
                "spread_ci_high": spread_high,
                "fit_A": A,
                "fit_B": B,
                "richardson_order": p,
                "richardson_extrapolated": f_ext,
                "gci_fine": gci,
            }
            for key, value in values.items():
                per_rule[key][m, r] = value
            notes[m, r] = note
    units = [ds[name].attrs.get("units", "1") for name in metrics]
    level_attrs = {
        "mean_error": "mean over seeds of the error norm",
        "error_std": "standard deviation over seeds of the error norm (ddof = 1)",
        "rms_error": "sqrt of the mean over seeds of the squared error norm",
        "bias": "norm of ensemble mean minus reference (from campaign.nc)",
        "cell_std": "norm of the per-cell std over seeds (from campaign.nc)",
        "bias_debiased": "sqrt(max(bias^2 - cell_std^2 / n_seeds, 0)); L2 metrics only",
        "deterministic_part": "sqrt(A dx^(2q)) of the fit E^2 = A dx^(2q) + B dx^(1+b)",
        "statistical_part": "sqrt(B dx^(1+b)) of the fit E^2 = A dx^(2q) + B dx^(1+b)",
        "n_seeds": "seeds with a finite error",
    }
    rule_attrs = {
        "observed_order": "least-squares slope of log mean_error vs log dx",
        "order_ci_low": "lower end of the 95 % percentile-bootstrap interval of the order",
        "order_ci_high": "upper end of the 95 % percentile-bootstrap interval of the order",
        "theoretical_order": "min((1 + b)/2, q), docs/theory.md",
        "spread_order": "least-squares slope of log cell_std vs log dx (statistical error)",
        "spread_ci_low": "lower end of the 95 % bootstrap interval of the spread order (L2)",
        "spread_ci_high": "upper end of the 95 % bootstrap interval of the spread order (L2)",
        "fit_A": "A of E^2 = A dx^(2q) + B dx^(1+b) (metric units^2 m^-2q)",
        "fit_B": "B of E^2 = A dx^(2q) + B dx^(1+b) (metric units^2 m^-(1+b))",
        "richardson_order": "order p of the ensemble-mean functional, three finest levels",
        "richardson_extrapolated": "Richardson-extrapolated functional (metric units)",
        "gci_fine": "grid convergence index of the finest level, Fs = 1.25 (Roache 1998)",
    }
    data = {
        k: (("metric", "rule", "nx"), v, {"long_name": level_attrs[k]})
        for k, v in per_level.items()
    }
    data.update(
        {k: (("metric", "rule"), v, {"long_name": rule_attrs[k]}) for k, v in per_rule.items()}
    )
    data["richardson_note"] = (("metric", "rule"), notes.astype(str), {"long_name": "why NaN"})
    data["metric_units"] = (("metric",), np.array(units, dtype=str), {"long_name": "units"})
    out = xr.Dataset(
        data,
        coords={
            "metric": np.array(metrics, dtype=str),
            "rule": np.array(rules, dtype=str),
            "nx": ds["nx"].values,
            "dx": ("nx", dx, {"units": "m", "long_name": "cell size"}),
        },
    )
    out.attrs = {
        "Conventions": "CF-1.10",
        "title": "convergence analysis of " + str(ds.attrs.get("title", "a campaign")),
        "deterministic_order_q": q,
        "bootstrap_resamples": resamples,
        "bootstrap_rng_seed": seed,
        "confidence": CONFIDENCE,
        "source": "spraysolver.analysis.convergence (spraysolver campaign report)",
    }
    return out


@contextlib.contextmanager
def _quiet():
    """Silence the 'mean of empty slice' warnings of all-NaN levels (failed runs)."""
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def table(conv: xr.Dataset) -> str:
    """The human-readable table: one block per metric, one row per rule and level."""
    lines = ["bias* = bias with the ensemble-mean noise removed (L2 metrics)"]
    for metric in conv["metric"].values:
        c = conv.sel(metric=metric)
        q = conv.attrs["deterministic_order_q"]
        lines.append(f"{metric} ({c['metric_units'].item()}); q = {q}")
        lines.append(
            f"  {'rule':<14}{'nx':>6}{'mean err':>11}{'bias':>11}{'bias*':>11}{'err std':>11}"
            f"{'cell std':>11}{'determ.':>11}{'statist.':>11}{'seeds':>6}"
        )
        for rule in conv["rule"].values:
            cr = c.sel(rule=rule)
            for k, nx in enumerate(conv["nx"].values):
                row = [cr[v].values[k] for v in LEVEL_KEYS[:7]]
                cells = "".join(f"{v:>11.4g}" for v in row)
                lines.append(f"  {rule:<14}{nx:>6}{cells}{int(cr['n_seeds'].values[k]):>6}")
            order = (
                f"  {rule:<14}order {cr['observed_order'].item():.3g} "
                f"[{cr['order_ci_low'].item():.3g}, {cr['order_ci_high'].item():.3g}] "
                f"(theory {cr['theoretical_order'].item():.3g}); "
                f"spread order {cr['spread_order'].item():.3g} "
                f"[{cr['spread_ci_low'].item():.3g}, {cr['spread_ci_high'].item():.3g}]; "
            )
            if np.isfinite(cr["richardson_order"].item()):
                order += (
                    f"Richardson p {cr['richardson_order'].item():.3g}, "
                    f"GCI {cr['gci_fine'].item():.3g}"
                )
            else:
                order += f"Richardson: {cr['richardson_note'].item()}"
            lines.append(order)
    return "\n".join(lines)


def write_csv(conv: xr.Dataset, path: Path) -> None:
    """One row per (metric, rule, nx), the per-rule columns repeated on each row."""
    level, rule_keys = LEVEL_KEYS, RULE_KEYS
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["metric", "units", "rule", "nx", "dx_m", *level, *rule_keys])
        for metric in conv["metric"].values:
            c = conv.sel(metric=metric)
            for rule in conv["rule"].values:
                cr = c.sel(rule=rule)
                per_rule = [repr(float(cr[k].item())) for k in rule_keys]
                for k, nx in enumerate(conv["nx"].values):
                    vals = [repr(float(cr[v].values[k])) for v in level]
                    dx = repr(float(conv["dx"].values[k]))
                    w.writerow(
                        [metric, c["metric_units"].item(), rule, int(nx), dx, *vals, *per_rule]
                    )


def plot(conv: xr.Dataset, out: Path) -> list[Path]:
    """``convergence_<metric>.png``: mean error (bars: standard error of the mean), bias
    and spread against dx per rule, with the theoretical slope drawn through the coarsest
    mean error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dx = conv["dx"].values
    paths = []
    for metric in conv["metric"].values:
        c = conv.sel(metric=metric)
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        for k, rule in enumerate(conv["rule"].values):
            cr = c.sel(rule=rule)
            colour = f"C{k}"
            mean, std, n = (cr[v].values for v in ("mean_error", "error_std", "n_seeds"))
            sem = np.where(n > 1, std / np.sqrt(np.maximum(n, 1)), 0.0)
            label = (
                f"{rule}: order {cr['observed_order'].item():.2f} "
                f"[{cr['order_ci_low'].item():.2f}, {cr['order_ci_high'].item():.2f}]"
            )
            ax.errorbar(dx, mean, yerr=np.nan_to_num(sem), fmt="o-", color=colour, label=label)
            ax.plot(dx, cr["bias"].values, "s:", color=colour, alpha=0.6, ms=3)
            ax.plot(dx, cr["cell_std"].values, "^--", color=colour, alpha=0.6, ms=3)
            p = cr["theoretical_order"].item()
            coarse = int(np.argmax(dx))
            if np.isfinite(mean[coarse]) and mean[coarse] > 0:
                ax.plot(
                    dx,
                    mean[coarse] * (dx / dx[coarse]) ** p,
                    color=colour,
                    lw=0.8,
                    alpha=0.5,
                    label=f"slope {p:.2g} (theory)",
                )
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("dx (m)")
        ax.set_ylabel(f"{metric} ({c['metric_units'].item()})")
        ax.set_title(f"{metric}: mean error (o), bias (s), per-cell spread (^)")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"convergence_{metric}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def report(directory: Path, q: float = 2.0, resamples: int = 2000) -> tuple[str, list[Path]]:
    """Analyse ``directory/campaign.nc``; write the outputs; return the table and paths."""
    path = Path(directory) / "campaign.nc"
    if not path.is_file():
        raise InputError(path, "missing; run `spraysolver campaign run` first")
    try:
        with xr.open_dataset(path) as ds:
            ds.load()
    except (OSError, ValueError) as err:
        raise InputError(path, f"cannot be read as netCDF ({err})") from None
    if not {"rule", "nx", "seed"} <= set(ds.dims) or not metric_names(ds):
        raise InputError(path, "not a spraysolver campaign file (no metrics on rule, nx, seed)")
    conv = analyse(ds, q, resamples)
    out = Path(directory)
    nc, csv_path = out / "convergence.nc", out / "convergence.csv"
    cf_dataset(conv, "spraysolver campaign report").to_netcdf(nc)
    write_csv(conv, csv_path)
    return table(conv), [nc, csv_path, *plot(conv, out)]


def main(argv: list[str] | None = None) -> int:
    """Command line: print the table and the written paths; 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, metavar="DIR")
    parser.add_argument("--deterministic-order", type=float, default=2.0, metavar="Q")
    parser.add_argument("--bootstrap", type=int, default=2000, metavar="B")
    args = parser.parse_args(argv)
    try:
        text, paths = report(args.dir, args.deterministic_order, args.bootstrap)
    except InputError as err:
        print(f"convergence.py: error: {err}", file=sys.stderr)
        return 2
    print(text)
    for p in paths:
        print(p)
    return 0
