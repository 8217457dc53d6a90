"""Convergence analysis of a campaign, from ``DIR/campaign.nc`` alone (xarray, numpy, scipy).

    python postprocess/convergence.py DIR [--deterministic-order Q] [--half-width W]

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
  its 95 % interval is studentized over seeds (``order_interval``): the jackknife variance
  of each level's ``log mean_error`` (Efron & Tibshirani, *An Introduction to the
  Bootstrap*, 1993, ch. 11), combined over the levels (independent parcel samples) with
  Welch-Satterthwaite degrees of freedom and a Student t quantile; ``error_ci_low`` and
  ``error_ci_high`` are each level's ``mean -+ t(n-1) s / sqrt(n)``;
- the error model of ``docs/theory.md``, ``E^2 = A dx^(2q) + B dx^(1+b)`` with ``q`` the
  deterministic order (default 2) and ``b`` the rule's exponent, fitted to ``mean_s E_s^2``
  by non-negative least squares in relative terms (each level weighted by ``1/E^2``);
  ``deterministic_part = sqrt(A dx^(2q))`` and ``statistical_part = sqrt(B dx^(1+b))``
  (when ``2q = 1 + b``, e.g. b = 3 with q = 2, the two parts have the same shape and only
  their sum is determined: the fit then reports it all as deterministic);
- ``theoretical_order``: the spread order the rule is built for, capped at ``q``
  (``expected_order`` of ``campaign.nc``: a target-order or adaptive rule's target, or a
  planned rule's), else the paper's ``min((1 + b)/2, q)``; ``theory_source`` says which;
- ``spread_order``: least-squares slope of ``log cell_std`` against ``log dx``, the order of
  the statistical error alone (``(1 + b)/2`` in the transient theory); for L2 metrics its
  95 % interval is studentized like the order's, from the per-seed deviations from the
  ensemble mean (``M_deviation``: ``cell_std^2 = sum_s M_deviation^2 / (n - 1)``, so the
  spread without one seed is exact);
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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr
from scipy import stats
from scipy.optimize import nnls

from spraysolver.analysis.cf import cf_dataset

GCI_SAFETY = 1.25
"""Roache's safety factor for a three-grid study."""
CONFIDENCE = 0.95
LEVEL_KEYS = ("mean_error", "bias", "bias_debiased", "error_std", "cell_std",
              "deterministic_part", "statistical_part", "rms_error", "n_seeds",
              "error_ci_low", "error_ci_high")  # fmt: skip
"""Results per (metric, rule, level), in table order."""
RULE_KEYS = ("observed_order", "order_ci_low", "order_ci_high", "order_dof",
             "theoretical_order", "spread_order", "spread_ci_low", "spread_ci_high",
             "spread_dof", "fit_A", "fit_B", "richardson_order", "richardson_extrapolated",
             "gci_fine")  # fmt: skip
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


def _log_mean(values: np.ndarray) -> tuple[float, np.ndarray]:
    """``log mean`` of one level's seeds and its leave-one-out values."""
    n, total = values.size, values.sum()
    with _quiet():
        return math.log(total / n) if total > 0 else math.nan, np.log((total - values) / (n - 1))


def _log_spread(deviations: np.ndarray) -> tuple[float, np.ndarray]:
    """``log cell_std`` of one level and its leave-one-out values, from the seeds' L2
    deviations ``D_s`` from the ensemble mean: ``cell_std^2 = sum_s D_s^2 / (n - 1)``, and
    without seed ``i`` the sum of squares about the new mean is exactly
    ``sum_s D_s^2 - n / (n - 1) D_i^2`` (per cell, hence for the L2 norm), over ``n - 2``."""
    n, squares = deviations.size, np.sum(deviations**2)
    with _quiet():
        left_out = 0.5 * np.log((squares - n / (n - 1) * deviations**2) / (n - 2))
        return 0.5 * math.log(squares / (n - 1)) if squares > 0 else math.nan, left_out


STATISTICS = {
    "mean": (_log_mean, 2, lambda n: 1.0),
    "spread": (_log_spread, 3, lambda n: (n - 2) / (n - 1)),
}
"""The statistics whose order gets an interval: the log of the mean error, and of the
per-cell spread from the seeds' deviations; with the seeds a level needs for a jackknife
and the factor that makes its variance unbiased. For the mean the jackknife variance is
``s^2 / n`` exactly. For a sample variance it is biased: its expectation is ``(n - 1) /
(n - 2)`` times the true variance ``2 sigma^4 / (n - 1)`` for normal samples (checked by
simulation in ``tests/unit/test_convergence_analysis.py``), which made the spread's
intervals over 4 seeds cover 0.98-0.99 instead of 0.95."""


@dataclass(frozen=True)
class OrderInterval:
    """A least-squares order, its standard error and effective degrees of freedom."""

    order: float
    se: float
    dof: float

    def bounds(self, confidence: float = CONFIDENCE) -> tuple[float, float]:
        """``order -+ t(dof) se``: the studentized interval."""
        if not (np.isfinite(self.se) and self.dof > 0):
            return math.nan, math.nan
        half = stats.t.ppf(0.5 + confidence / 2, self.dof) * self.se
        return self.order - half, self.order + half

    def seeds_for(self, half_width: float, seeds: float) -> int | None:
        """Seeds per level for an interval of ``+- half_width``, measured with ``seeds``: the
        standard error falls like ``1 / sqrt(n)`` and the degrees of freedom grow like
        ``n - 1``; ``None`` if the interval is undetermined."""
        if not (np.isfinite(self.se) and self.dof > 0 and half_width > 0 and seeds > 1):
            return None
        for n in range(2, 10**6):
            dof = self.dof * (n - 1) / (seeds - 1)
            if (
                stats.t.ppf(0.5 + CONFIDENCE / 2, dof) * self.se * math.sqrt(seeds / n)
                <= half_width
            ):
                return n
        return None


def level_estimate(row: np.ndarray, statistic: str = "mean") -> tuple[float, float, int]:
    """``y = log statistic`` of one level's seeds ``row`` (nan ones left out), its jackknife
    variance ``v = (n - 1) / n sum_i (y(-i) - mean_i y(-i))^2`` made unbiased
    (``STATISTICS``) and its degrees of freedom ``n - 1``; ``v`` is nan when the level has
    too few seeds or a leave-one-out value is undefined."""
    estimate, needed, unbiased = STATISTICS[statistic]
    row = row[np.isfinite(row)]
    if row.size < needed:
        return math.nan, math.nan, row.size - 1
    y, left_out = estimate(row)
    if not (np.isfinite(y) and np.isfinite(left_out).all()):
        return y, math.nan, row.size - 1
    spread = np.sum((left_out - left_out.mean()) ** 2)
    return y, float(unbiased(row.size) * (row.size - 1) / row.size * spread), row.size - 1


def order_interval(dx: np.ndarray, rows: np.ndarray, statistic: str = "mean") -> OrderInterval:
    """The order of ``statistic`` of ``rows`` (levels x seeds) against ``dx``, with a
    studentized jackknife interval over seeds.

    Per level ``k`` with ``n_k`` finite seeds, ``y_k = log statistic`` and its jackknife
    variance ``v_k = (n_k - 1) / n_k sum_i (y_k(-i) - mean_i y_k(-i))^2`` (Efron & Tibshirani,
    *An Introduction to the Bootstrap*, 1993, ch. 11), which sees the seeds as the only
    independent samples, however correlated the cells of one seed are. The slope is
    ``sum_k c_k y_k`` with ``c_k = (x_k - x_m) / sum (x - x_m)^2``, ``x = log dx``, so its
    variance is ``sum c_k^2 v_k`` (levels use independent samples), with the Welch-
    Satterthwaite degrees of freedom ``(sum c_k^2 v_k)^2 / sum (c_k^2 v_k)^2 / (n_k - 1)``
    (Satterthwaite, Biometrics Bulletin 2, 1946); a spread's variance is first made
    unbiased (``STATISTICS``). Measured coverage of the 95 % interval on replicated
    synthetic campaigns: 0.94-0.96 for 4, 8 and 16 seeds, also when a seed's noise sits in
    one to twenty smooth waves (``tests/unit/test_convergence_analysis.py``), where the
    percentile bootstrap it replaces gave 0.75-0.76 for spreads over 4 seeds.
    """
    levels, values, variances, dofs = [], [], [], []
    for k, row in enumerate(rows):
        y, v, dof = level_estimate(row, statistic)
        if not np.isfinite(v):
            continue
        levels.append(k)
        values.append(y)
        variances.append(v)
        dofs.append(dof)
    if len(levels) < 2:
        return OrderInterval(math.nan, math.nan, math.nan)
    x = np.log(dx[levels])
    c = (x - x.mean()) / np.sum((x - x.mean()) ** 2)
    parts = c**2 * np.array(variances)
    variance = parts.sum()
    dof = variance**2 / np.sum(parts**2 / np.array(dofs)) if variance > 0 else math.inf
    return OrderInterval(float(c @ np.array(values)), math.sqrt(variance), float(dof))


def level_interval(row: np.ndarray) -> tuple[float, float]:
    """95 % interval of the mean error of one level: ``mean -+ t(n - 1) s / sqrt(n)``."""
    row = row[np.isfinite(row)]
    if row.size < 2:
        return math.nan, math.nan
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, row.size - 1) * row.std(ddof=1) / math.sqrt(row.size)
    return float(row.mean() - half), float(row.mean() + half)


THEORY_LONG_NAME = "where theoretical_order comes from"
PAPER = "paper: min((1 + b)/2, q), the transient spread order of Schmidt & Bedford (2018)"


def theoretical_order(ds: xr.Dataset, rule: str, b: float, q: float) -> tuple[float, str]:
    """The order a rule's error is expected to reach and where that comes from: the spread
    order the rule was built for (``expected_order`` of ``campaign.nc``: a target-order or
    adaptive rule's target, or a planned rule's) capped at ``q``, else the paper's
    ``min((1 + b) / 2, q)`` (``docs/theory.md`` section 1)."""
    if "expected_order" in ds:
        expected = float(ds["expected_order"].sel(rule=rule))
        if np.isfinite(expected):
            source = str(ds["expected_source"].sel(rule=rule).item())
            return min(expected, q), f"{source}, capped at q"
    return min((1 + b) / 2, q), PAPER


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


def analyse(ds: xr.Dataset, q: float = 2.0) -> xr.Dataset:
    """The convergence dataset of a campaign (see the module docstring for the formulas)."""
    metrics = metric_names(ds)
    rules = [str(r) for r in ds["rule"].values]
    dx = np.asarray(ds["dx"].values, float)
    shape3, shape2 = (len(metrics), len(rules), len(dx)), (len(metrics), len(rules))
    per_level = {k: np.full(shape3, np.nan) for k in LEVEL_KEYS}
    per_rule = {k: np.full(shape2, np.nan) for k in RULE_KEYS}
    notes = np.full(shape2, "", dtype=object)
    sources = np.full(len(rules), "", dtype=object)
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
            lv["error_ci_low"][m, r], lv["error_ci_high"][m, r] = np.array(
                [level_interval(row) for row in errors]
            ).T
            order = order_interval(dx, errors)
            low, high = order.bounds()
            spread = OrderInterval(math.nan, math.nan, math.nan)
            deviation = f"{name}_deviation"
            if deviation in ds and ds[name].attrs["norm"] == "L2":
                deviations = np.asarray(ds[deviation].sel(rule=rule).values, float)
                spread = order_interval(dx, deviations, "spread")
            spread_low, spread_high = spread.bounds()
            theory, sources[r] = theoretical_order(ds, rule, b, q)
            with _quiet():
                functional = np.nanmean(ds[f"{name}_functional"].sel(rule=rule).values, axis=1)
            p, f_ext, gci, note = richardson(dx, functional)
            values = {
                "observed_order": observed_order(dx, mean),
                "order_ci_low": low,
                "order_ci_high": high,
                "order_dof": order.dof,
                "theoretical_order": theory,
                "spread_order": observed_order(dx, lv["cell_std"][m, r]),
                "spread_ci_low": spread_low,
                "spread_ci_high": spread_high,
                "spread_dof": spread.dof,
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
        "error_ci_low": "lower end of the 95 % interval of mean_error, mean - t(n-1) s/sqrt(n)",
        "error_ci_high": "upper end of the 95 % interval of mean_error, mean + t(n-1) s/sqrt(n)",
    }
    rule_attrs = {
        "observed_order": "least-squares slope of log mean_error vs log dx",
        "order_ci_low": "lower end of the 95 % studentized jackknife interval of the order",
        "order_ci_high": "upper end of the 95 % studentized jackknife interval of the order",
        "order_dof": "effective degrees of freedom of the order's interval (Satterthwaite)",
        "theoretical_order": "the order expected; theory_source says where it comes from",
        "spread_order": "least-squares slope of log cell_std vs log dx (statistical error)",
        "spread_ci_low": "lower end of the 95 % jackknife interval of the spread order (L2)",
        "spread_ci_high": "upper end of the 95 % jackknife interval of the spread order (L2)",
        "spread_dof": "effective degrees of freedom of the spread order's interval",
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
    data["theory_source"] = (("rule",), sources.astype(str), {"long_name": THEORY_LONG_NAME})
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
        "interval_method": "studentized jackknife over seeds, Satterthwaite degrees of freedom",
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


def table(conv: xr.Dataset, half_width: float | None = None) -> str:
    """The human-readable table: one block per metric, one row per rule and level; with
    ``half_width``, the seeds per level each order's interval would need for ``+-`` it."""
    lines = [
        "bias* = bias with the ensemble-mean noise removed (L2 metrics); [low, high]: 95 %"
        " intervals (studentized over seeds)"
    ]
    for metric in conv["metric"].values:
        c = conv.sel(metric=metric)
        q = conv.attrs["deterministic_order_q"]
        lines.append(f"{metric} ({c['metric_units'].item()}); q = {q}")
        lines.append(
            f"  {'rule':<14}{'nx':>6}{'mean err':>11}{'err low':>11}{'err high':>11}"
            f"{'bias':>11}{'bias*':>11}{'err std':>11}{'cell std':>11}{'determ.':>11}"
            f"{'statist.':>11}{'seeds':>6}"
        )
        columns = ("mean_error", "error_ci_low", "error_ci_high", *LEVEL_KEYS[1:7])
        for rule in conv["rule"].values:
            cr = c.sel(rule=rule)
            for k, nx in enumerate(conv["nx"].values):
                cells = "".join(f"{cr[v].values[k]:>11.4g}" for v in columns)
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
            lines.append(f"  {'':<14}theory from {cr['theory_source'].item()}")
            if half_width is not None:
                lines.append(f"  {'':<14}{_seeds_line(cr, half_width)}")
    return "\n".join(lines)


def _seeds_line(cr: xr.Dataset, half_width: float) -> str:
    """How many seeds per level the order and spread order need for ``+- half_width``."""
    seeds = float(np.nanmax(cr["n_seeds"].values))
    parts = []
    for name, key in (("order", "order"), ("spread order", "spread")):
        low, high = cr[f"{key}_ci_low"].item(), cr[f"{key}_ci_high"].item()
        dof = cr[f"{key}_dof"].item()
        if not (np.isfinite(low) and np.isfinite(high)):
            parts.append(f"{name}: undetermined")
            continue
        se = (high - low) / 2 / stats.t.ppf(0.5 + CONFIDENCE / 2, dof)
        n = OrderInterval(0.5 * (low + high), se, dof).seeds_for(half_width, seeds)
        parts.append(f"{name}: {n if n is not None else 'more than 1e6'} seeds")
    return f"for +-{half_width:g}: " + ", ".join(parts) + f" per level (measured with {seeds:g})"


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


def report(
    directory: Path, q: float = 2.0, half_width: float | None = None
) -> tuple[str, list[Path]]:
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
    conv = analyse(ds, q)
    out = Path(directory)
    nc, csv_path = out / "convergence.nc", out / "convergence.csv"
    cf_dataset(conv, "spraysolver campaign report").to_netcdf(nc)
    write_csv(conv, csv_path)
    return table(conv, half_width), [nc, csv_path, *plot(conv, out)]


def main(argv: list[str] | None = None) -> int:
    """Command line: print the table and the written paths; 2 on bad input."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, metavar="DIR")
    parser.add_argument("--deterministic-order", type=float, default=2.0, metavar="Q")
    parser.add_argument("--half-width", type=float, metavar="W")
    args = parser.parse_args(argv)
    try:
        if args.half_width is not None and not args.half_width > 0:
            raise InputError(Path("--half-width"), f"must be > 0 (got {args.half_width})")
        text, paths = report(args.dir, args.deterministic_order, args.half_width)
    except InputError as err:
        print(f"convergence.py: error: {err}", file=sys.stderr)
        return 2
    print(text)
    for p in paths:
        print(p)
    return 0
