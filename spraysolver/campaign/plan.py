"""``spraysolver campaign plan DIR --order P``: parcel budgets and cost for a target order.

Spread model (``spraysolver.campaign.spread``): ``sigma^2 = C dx^alpha / ppc^gamma``, fitted
by least squares to the per-cell spread over seeds (``M_cell_std`` of ``campaign.nc``) of the
finest three levels (``spread.FINEST``: the law bends under refinement, and coarser levels
would pull it towards the coarse meshes' law) of the rules given with ``--fit`` (default: all
of the campaign's rules), so the plan uses the regime the case is in, not an assumed one:
``alpha`` may come out negative (a spray whose noise does not average down under refinement)
and ``gamma`` other than 1. What the pilot cannot determine is assumed and said (``gamma =
1`` when the fitted rules do not separate cell size from parcels per cell; ``alpha = 1`` with
a single cell size), and every planned level gets the 95 % prediction band of the spread it
will show.

For a target order ``p`` and a target error ``E`` at level ``nx_at`` (default: the spread
measured at the finest level), each level needs

    sigma(nx) = E (dx / dx_at)^p,   ppc(nx) = (C dx^alpha / sigma(nx)^2)^(1/gamma),   N = ppc cells

which is the rule ``power`` (parcels per cell ``∝ dx^-b``) with ``b = (2p - alpha) / gamma``
(the paper's ``target-order``, ``b = 2p - 1``, when ``alpha = gamma = 1``) and ``n_ref =
N(nx_at) / sources`` at ``nx_ref = nx_at``.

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
from pathlib import Path

import numpy as np
import xarray as xr

from spraysolver.analysis import convergence
from spraysolver.campaign import cost, spread
from spraysolver.campaign.jobs import CAMPAIGN_NC
from spraysolver.case.errors import ConfigError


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
    fitted = args.fit or rules
    for name in fitted:
        if name not in rules:
            allowed = ", ".join(rules)
            raise ConfigError(path, "--fit", f"must name rules of {allowed} (got {name!r})")
    sigma = ds[f"{metric}_cell_std"].sel(rule=rule).values
    try:
        model = fit_model(ds, metric, fitted)
    except ValueError as err:
        raise ConfigError(path, metric, f"rules {', '.join(fitted)}: {err}") from None
    undetermined = None
    if model.gamma_fitted and not _surely_positive(model):
        undetermined = model
        model = fit_model(ds, metric, fitted, gamma=1.0)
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
    costs, k, occupancy = _cost_inputs(directory, ds)
    seeds = args.seeds or ds.sizes["seed"]
    units = ds[metric].attrs.get("units", "1")
    b = (2 * args.order - model.alpha) / model.gamma
    print(f"plan for order p = {args.order:g}: {metric} spread {target:.4g} {units} at nx = {at}")
    print(f"spread model fitted on rule(s) {', '.join(fitted)}: {model.describe()}")
    for line in assumptions(model):
        print(f"warning: {line}", file=sys.stderr)
    if undetermined is not None:
        print(
            f"warning: the pilot's fitted gamma = {undetermined.gamma:.3g} +-"
            f" {undetermined.gamma_se:.2g} is not surely positive (a spread that does not fall"
            " with more parcels cannot be planned for): gamma = 1 assumed; more seeds or a"
            " rule whose parcels differ more would measure it",
            file=sys.stderr,
        )
    t_step, t_cell, t_parcel = costs.coefficients
    print(
        f"cost per step = {t_step:.3g} s + {t_cell:.3g} s x cells + {t_parcel:.3g} s x parcels"
        f" (fitted to {costs.runs} runs), start-up {costs.startup_s:.3g} s per run;"
        f" steps = {k:.3g} x nx; parcels in flight = {occupancy[rule]:.3g} x N"
    )
    print(
        f"{'nx':>8}{'spread':>12}{'95% band':>24}{'ppc':>12}{'parcels':>14}{'steps':>10}"
        f"{'s/run':>12}"
    )
    total, undetermined, sparse = 0.0, [], []
    for nx in levels:
        h = length / nx
        s = target * (h / dx_at) ** args.order
        cells = cells_per_nx * nx**dim
        n_ppc = model.ppc(h, s)
        low, high = model.band(h, n_ppc)
        band = f"{low:.4g}..{high:.4g}" if np.isfinite(low) else "(none)"
        parcels = n_ppc * cells
        steps = k * nx
        work = cost.Work(steps, steps * cells, steps * parcels * occupancy[rule])
        guess = costs.predict(work)
        wall = guess.seconds + costs.startup_s
        total += wall * seeds
        figure = f"{wall:.3g}" if guess.determined else f"{wall:.3g} (?)"
        if not guess.determined:
            undetermined.append((nx, guess))
        if n_ppc < 1:
            sparse.append((nx, n_ppc, parcels))
        print(
            f"{nx:>8}{s:>12.4g}{band:>24}{n_ppc:>12.4g}{parcels:>14.4g}{steps:>10.0f}{figure:>12}"
        )
    n_ref = model.ppc(dx_at, target) * cells_per_nx * at**dim / sources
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


def measured(ds: xr.Dataset, metric: str) -> dict[str, np.ndarray]:
    """Every (rule, level) spread of ``metric`` in a ``campaign.nc``: arrays ``dx`` (m),
    ``ppc``, ``sigma``, and the measurement variance of ``log sigma^2`` with its degrees of
    freedom (``variance``, ``variance_dof``: four times the jackknife variance of ``log
    sigma`` over the seeds, ``convergence.level_estimate``; nan without the seeds'
    deviations), each of shape (rule, nx)."""
    sigma = ds[f"{metric}_cell_std"].values
    shape = sigma.shape
    variance, dof = np.full(shape, np.nan), np.full(shape, np.nan)
    deviation = f"{metric}_deviation"
    if deviation in ds and ds[metric].attrs.get("norm") == "L2":
        rows = np.asarray(ds[deviation].values, float)  # (rule, nx, seed)
        for r in range(shape[0]):
            for k in range(shape[1]):
                _, v, n = convergence.level_estimate(rows[r, k], "spread")
                variance[r, k], dof[r, k] = 4.0 * v, n
    return {
        "dx": np.broadcast_to(ds["dx"].values, shape),
        "ppc": ds["n_parcels_target"].values / ds["n_cells"].values,
        "sigma": sigma,
        "variance": variance,
        "variance_dof": dof,
    }


def fit_model(
    ds: xr.Dataset, metric: str, rules: list[str], gamma: float | None = None
) -> spread.SpreadModel:
    """The spread model of ``metric`` fitted to the finest ``spread.FINEST`` measured levels
    of ``rules`` (``gamma`` fixed if given), its bands floored by the spreads' measurement
    variance."""
    names = [str(r) for r in ds["rule"].values]
    rows = [names.index(rule) for rule in rules]
    points = {key: value[rows] for key, value in measured(ds, metric).items()}
    return spread.fit(gamma=gamma, **points)


def _surely_positive(model: spread.SpreadModel) -> bool:
    """Whether the fitted ``gamma`` is positive beyond two standard errors (beyond nothing
    when the fit has no residual degree of freedom)."""
    margin = 2 * model.gamma_se if np.isfinite(model.gamma_se) else 0.0
    return model.gamma - margin > 0


def assumptions(model: spread.SpreadModel) -> list[str]:
    """What the pilot could not determine, as warnings."""
    said = []
    if not model.alpha_fitted:
        said.append(
            "the spread was measured at one cell size only: alpha = 1 assumed (the paper's"
            " transient regime); measure a second level before relying on the plan"
        )
    elif not model.separable:
        said.append(
            "the fitted rules do not separate cell size from parcels per cell (their levels"
            " lie on one line ppc ∝ dx^-b): gamma = 1 assumed, so alpha is their effective"
            " exponent and the plan is sure only along their own b; fit a second rule whose"
            " parcels grow differently (e.g. fixed-total beside fixed-per-cell) to measure gamma"
        )
    if model.dof <= 0 and not model.floor_dof > 0:
        said.append(
            "the fit has no residual degree of freedom, so the spreads below have no"
            " prediction band; measure another level or rule"
        )
    elif model.dof <= 0:
        said.append(
            "the fit has no residual degree of freedom: the bands below hold only the seeds'"
            " scatter of the measured spreads, not how far the law bends beyond them"
        )
    return said
