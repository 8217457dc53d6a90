"""``spraysolver campaign plan DIR --order P``: parcel budgets and cost for a target order.

Spread model. The statistical error of a field is modelled as ``sigma^2 = C dx^alpha / ppc``
(``ppc`` the parcels per cell). ``1 / ppc`` is the variance of a mean of ``ppc`` independent
samples; ``dx^alpha`` says how much more the gas averages. A gas element gathers what the
parcels it meets deposit; when they cross many cells relative to the gas during their life,
it meets ``ppc`` times (relative path / ``dx``) of them, each giving a share ``dx`` / (relative
path) of its mass, and the variance falls like ``dx / ppc``: ``alpha = 1``, the transient
result of Schmidt & Bedford (2018) (``docs/theory.md``). When the parcels move with the gas, an
element keeps the parcels it started with and the variance does not average down: ``alpha =
0`` (``docs/convergence-study.md`` measures both). ``C`` and ``alpha`` are fitted to the
campaign, by least squares on ``log(sigma^2 ppc) = log C + alpha log dx`` over the levels of
one rule where the per-cell spread over seeds (``M_cell_std`` of ``campaign.nc``) was
measured, so the plan uses the regime the case is in, not an assumed one (``alpha = 1`` with a
warning when only one level was measured).

For a target order ``p`` and a target error ``E`` at level ``nx_at`` (default: the spread
measured at the finest level), each level needs

    sigma(nx) = E (dx / dx_at)^p,    ppc(nx) = C dx^alpha / sigma(nx)^2,    N(nx) = ppc * cells

which is the rule ``power`` with ``b = 2p - alpha`` (the paper's ``target-order``, ``b = 2p - 1``,
when ``alpha = 1``) and ``n_ref = N(nx_at) / sources`` at ``nx_ref = nx_at``.

Cost (``spraysolver.campaign.cost``): seconds per step, cell-step and parcel-step fitted to
the campaign's ``run.json`` records. The steps grow like ``nx`` (CFL): ``steps = k nx``; the
parcels in flight are ``occupancy * N``, with ``k`` and the occupancy (parcels in flight over
the rule's target, averaged over the run) measured on the campaign's runs. A level whose
cost the pilot cannot determine is flagged, with the reason, rather than given a figure.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from spraysolver.campaign import cost
from spraysolver.campaign.jobs import CAMPAIGN_NC
from spraysolver.case.errors import ConfigError


@dataclass(frozen=True)
class SpreadModel:
    """``sigma^2 = C dx^alpha / ppc``, fitted; ``alpha_se`` its standard error (nan if the
    fit had no residual degree of freedom), ``alpha_fitted`` false when assumed (= 1)."""

    C: float
    alpha: float
    alpha_se: float
    alpha_fitted: bool

    def ppc(self, dx: float, sigma: float) -> float:
        return self.C * dx**self.alpha / sigma**2

    def outside_model(self) -> str | None:
        """Why the fit contradicts the model, or ``None``. The model's ``alpha`` is the
        fraction ``l / (dx + l)`` of a gas element's deposit that comes from parcels met
        along their relative path ``l`` (docs/convergence-study.md, "Injected sprays"), so
        it lies in ``[0, 1]``; a fit more than two standard errors outside says the
        spread does not fall like ``1 / ppc`` (low-discrepancy sampling such as ``sobol``
        falls faster), and a plan built on it extrapolates a law the pilot does not follow."""
        if not self.alpha_fitted:
            return None
        margin = 2 * self.alpha_se if np.isfinite(self.alpha_se) else 0.0
        if self.alpha - margin <= 1.0 and self.alpha + margin >= 0.0:
            return None
        return (
            f"alpha = {self.alpha:.3g} is outside the model's [0, 1]: this rule's spread does "
            "not fall like 1/ppc (as with low-discrepancy sampling), so the parcels and costs "
            "below extrapolate a law the pilot does not follow; measure the next level before "
            "relying on them"
        )


def fit_spread(dx: np.ndarray, ppc: np.ndarray, sigma: np.ndarray) -> SpreadModel:
    """The spread model of the levels where ``sigma`` is finite and positive."""
    ok = np.isfinite(sigma) & (sigma > 0)
    if not ok.any():
        raise ValueError("no measured spread (needs 2 or more seeds)")
    y = np.log(sigma[ok] ** 2 * ppc[ok])
    x = np.log(dx[ok])
    if np.unique(x).size < 2:
        return SpreadModel(float(np.exp(np.median(y - x))), 1.0, np.nan, False)
    slope, intercept = np.polyfit(x, y, 1)
    dof = x.size - 2
    se = np.nan
    if dof > 0:
        residual = y - (intercept + slope * x)
        se = float(np.sqrt(residual @ residual / dof / np.sum((x - x.mean()) ** 2)))
    return SpreadModel(float(np.exp(intercept)), float(slope), se, True)


def _runs_of(directory: Path, rule: str) -> list[tuple[int, cost.Timing]]:
    """``(nx, timing)`` of every completed run of ``rule``."""
    found = []
    for level in sorted((directory / "runs" / rule).glob("nx*")):
        nx = int(level.name[2:])
        found += [(nx, t) for t in cost.read_timings(level)]
    return found


def _cost_inputs(directory: Path, ds: xr.Dataset) -> tuple[cost.CostModel, float, dict]:
    """The cost model of every completed run, ``k`` (steps per cell in x), and per rule the
    occupancy (median parcels in flight per target parcel)."""
    timings, steps_rows, occupancy = [], [], {}
    for rule in (str(r) for r in ds["rule"].values):
        shares = []
        for nx, timing in _runs_of(directory, rule):
            timings.append(timing)
            steps_rows.append((nx, timing.work.steps))
            target = float(ds["n_parcels_target"].sel(rule=rule, nx=nx))
            if target > 0:
                shares.append(timing.work.parcel_steps / timing.work.steps / target)
        occupancy[rule] = float(np.median(shares)) if shares else 1.0
    try:
        model = cost.fit(timings)
    except ValueError as err:
        raise ConfigError(directory, "", f"{err}; run the campaign first") from None
    nxs, steps = np.array(steps_rows, float).T
    return model, float(nxs @ steps / (nxs @ nxs)), occupancy


def plan(args: argparse.Namespace) -> int:
    """Print the parcels per cell, total parcels and cost each level needs."""
    directory = Path(args.dir)
    path = directory / CAMPAIGN_NC
    if not path.is_file():
        raise ConfigError(path, "", "missing; run `spraysolver campaign run` first")
    with xr.open_dataset(path) as ds:
        ds.load()
    metrics = [
        n for n, v in ds.data_vars.items() if v.dims == ("rule", "nx", "seed") and "norm" in v.attrs
    ]
    metric = args.metric or metrics[0]
    if metric not in metrics:
        raise ConfigError(path, "--metric", f"must be one of {', '.join(metrics)} (got {metric!r})")
    rules = [str(r) for r in ds["rule"].values]
    rule = args.rule or rules[0]
    if rule not in rules:
        raise ConfigError(path, "--rule", f"must be one of {', '.join(rules)} (got {rule!r})")
    if not args.order > 0:
        raise ConfigError("--order", "", f"must be a number > 0 (got {args.order})")
    dx = ds["dx"].values
    sigma = ds[f"{metric}_cell_std"].sel(rule=rule).values
    ppc = ds["n_parcels_target"].sel(rule=rule).values / ds["n_cells"].values
    try:
        spread = fit_spread(dx, ppc, sigma)
    except ValueError as err:
        raise ConfigError(path, metric, f"rule {rule}: {err}") from None
    ok = np.isfinite(sigma) & (sigma > 0)
    length = float(ds.attrs["domain_length_x"])
    nx_levels = np.asarray(ds["nx"].values)
    at = args.at_nx or int(nx_levels[ok][-1])
    dx_at = length / at
    if args.target_error is not None:
        if not args.target_error > 0:
            raise ConfigError("--target-error", "", f"must be > 0 (got {args.target_error})")
        target = args.target_error
    elif at in nx_levels[ok]:
        target = float(sigma[list(nx_levels).index(at)])
    else:
        raise ConfigError("--at-nx", "", f"no measured spread at nx = {at}; give --target-error")
    levels = args.levels or [int(n) for n in nx_levels]
    dim = int(ds.attrs["dim"])
    cells_per_nx = float(ds["n_cells"].values[0]) / float(nx_levels[0]) ** dim
    base = tomllib.loads(ds.attrs["base_case_toml"])
    sources = len(base["spray"].get("cloud", [])) + len(base["spray"].get("injector", []))
    model, k, occupancy = _cost_inputs(directory, ds)
    seeds = args.seeds or ds.sizes["seed"]
    units = ds[metric].attrs.get("units", "1")
    b = 2 * args.order - spread.alpha
    print(f"plan for order p = {args.order:g}: {metric} spread {target:.4g} {units} at nx = {at}")
    if spread.alpha_fitted:
        band = f" +- {spread.alpha_se:.2g}" if np.isfinite(spread.alpha_se) else ""
        print(
            f"spread model sigma^2 = C dx^alpha / ppc fitted on rule {rule}: C = {spread.C:.4g},"
            f" alpha = {spread.alpha:.4g}{band} (1: parcels cross many cells relative to the"
            " gas; 0: they move with it)"
        )
    else:
        print(
            f"warning: rule {rule} has a measured spread at one level only; alpha = 1 assumed"
            f" (the paper's transient regime), C = {spread.C:.4g}",
            file=sys.stderr,
        )
    contradiction = spread.outside_model()
    if contradiction is not None:
        print(f"warning: rule {rule}: {contradiction}", file=sys.stderr)
    t_step, t_cell, t_parcel = model.coefficients
    print(
        f"cost per step = {t_step:.3g} s + {t_cell:.3g} s x cells + {t_parcel:.3g} s x parcels"
        f" (fitted to {model.runs} runs), start-up {model.startup_s:.3g} s per run;"
        f" steps = {k:.3g} x nx; parcels in flight = {occupancy[rule]:.3g} x N"
    )
    print(f"{'nx':>8}{'spread':>12}{'ppc':>12}{'parcels':>14}{'steps':>10}{'s/run':>12}")
    total, undetermined, sparse = 0.0, [], []
    for nx in levels:
        h = length / nx
        s = target * (h / dx_at) ** args.order
        cells = cells_per_nx * nx**dim
        n_ppc = spread.ppc(h, s)
        parcels = n_ppc * cells
        steps = k * nx
        work = cost.Work(steps, steps * cells, steps * parcels * occupancy[rule])
        guess = model.predict(work)
        wall = guess.seconds + model.startup_s
        total += wall * seeds
        figure = f"{wall:.3g}" if guess.determined else f"{wall:.3g} (?)"
        if not guess.determined:
            undetermined.append((nx, guess))
        if n_ppc < 1:
            sparse.append((nx, n_ppc, parcels))
        print(f"{nx:>8}{s:>12.4g}{n_ppc:>12.4g}{parcels:>14.4g}{steps:>10.0f}{figure:>12}")
    n_ref = spread.ppc(dx_at, target) * cells_per_nx * at**dim / sources
    print(
        f'as a rule: rule = "power", exponent = {b:.4g}, n_ref = {n_ref:.4g}, '
        f"nx_ref = {at}, expected_order = {args.order:g}  (per source, {sources} source(s))"
    )
    print(
        f"estimated cost: {total:.3g} s of one core for {seeds} seed(s) per level"
        f" ({total / 3600:.3g} core-hours)"
    )
    for nx, n_ppc, parcels in sparse:
        print(
            f"warning: nx = {nx} would get {n_ppc:.3g} parcels per cell ({parcels:.3g} in the"
            " whole domain): fewer than one per cell, where the spread model was not measured"
            " and most cells see no parcel; start the levels finer or ask for a smaller order",
            file=sys.stderr,
        )
    for nx, guess in undetermined:
        why = (
            f"{guess.unmeasured:.0%} of its work is of a kind the pilot did not measure"
            if guess.unmeasured > cost.MAX_UNMEASURED
            else f"relative standard error {guess.relative_error:.2g}"
        )
        print(
            f"warning: the pilot does not determine the cost of nx = {nx} ({why}); run a level"
            " whose parcels and cells both matter to the time, then plan again",
            file=sys.stderr,
        )
    return 0
