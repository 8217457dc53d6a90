"""The spread model: how the parcel noise of a field falls with the cell size and the parcels.

The statistical error of a field, measured as the norm of its per-cell standard deviation
over seeds (``M_cell_std`` of ``campaign.nc``), is modelled as

    sigma^2 = C dx^alpha / ppc^gamma

(``ppc`` the parcels per cell, ``dx`` the cell size in m). ``gamma = 1`` is the variance of a
mean of ``ppc`` independent samples; a low-discrepancy sequence falls faster (``gamma > 1``)
and a spray whose parcels are released at few distinct places or times slower. ``alpha``
says how much the gas averages what the parcels deposit: ``alpha = 1`` when the parcels cross
many cells relative to the gas during their life (the transient regime of Schmidt & Bedford
2018, ``docs/theory.md``), ``alpha = 0`` when they move with it, and a negative ``alpha``
when the noise per parcel grows under refinement. Neither is assumed: both are fitted, by
least squares on

    log sigma^2 = log C + alpha log dx - gamma log ppc

over the measured points (rule, level) of the finest ``FINEST`` cell sizes given. ``gamma``
can only be fitted when the points separate the cell size from the parcels per cell: two
rules whose parcels grow differently with ``nx`` (or the same law from different ``n_ref``).
The points of one ``power`` rule lie on one line ``ppc ∝ dx^-(b - dim)``, along which only
``alpha - gamma (b - dim)`` is seen; then ``gamma = 1`` is assumed and flagged (``alpha`` is
then the rule's effective exponent, right along that rule's own line and not off it).
``alpha = 1`` is assumed when only one cell size was measured.

A fitted rule's alpha depends on the rule when ``gamma`` is not 1: fitting ``gamma = 1`` to
data with ``gamma = 1.2`` gives ``alpha_eff = alpha - (1 - gamma) (b - dim)`` that rises by
0.2 per unit of ``b``, which is what the pooled fit removes.

Prediction bands. The prediction of ``log sigma^2`` at a new point ``x0 = (1, log dx, -log
ppc)`` has the variance ``s^2 (1 + x0' (X'X)^-1 x0)`` (``s^2`` the residual variance of the
fit, which holds both the seed noise of the measured spreads and the model's misfit), and the
95 % band is Student's t with the fit's residual degrees of freedom (Draper & Smith, *Applied
Regression Analysis*, 3rd ed., section 3.1).

A pilot has few levels, and a residual variance from one or two degrees of freedom can come
out far below the seed noise the spreads are known to carry: three levels that happen to lie
on a line give a band a few per cent wide, which the next level's own seed noise alone
leaves. So where the measurement variance ``v_i`` of each ``log sigma_i^2`` is known (its
jackknife over the seeds, ``convergence.level_estimate``), the band uses ``s_eff^2 = max(s^2,
v)``, ``v`` the mean of the ``v_i``: the next level is measured with as many seeds, so its
spread carries at least that variance, and the fitted parameters at least what it implies.
Student's t then takes the degrees of freedom of whichever of the two is used, for ``v`` the
Welch-Satterthwaite ``(sum v_i)^2 / sum v_i^2 / (n_i - 1)``. A fit without residual degrees
of freedom has a band only from ``v``. Under the model's own assumptions the floor makes the
band conservative (``tests/unit/test_spread_model.py``: 0.95 without it, more with it); what
it is for is the pilot whose few levels fit better than its seeds allow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

FINEST = 3
"""How many of the finest cell sizes measured the law is fitted to; coarser levels are left
out. The law bends under refinement: the local ``alpha`` of the 1D injected spray's fixed
parcels per cell (``b = 0``) is 0.07-0.36 between 16 and 64 cells and 0.69-0.89 between 64
and 256 (``Y_vapor`` and ``T``), and a fit that keeps the coarse levels predicts the next
level with the coarse meshes' law. Three, as an observed order of accuracy is taken from the
finest three grids (Roache, *Verification and Validation in Computational Science and
Engineering*, 1998): the fewest that leave one rule's ``C`` and ``alpha`` a residual degree
of freedom."""

COLLINEAR = 1e-6
"""Smallest singular value, relative to the largest, of the centred ``(log dx, log ppc)``
columns for which ``gamma`` counts as separable from ``alpha``."""


@dataclass(frozen=True)
class SpreadModel:
    """``sigma^2 = C dx^alpha / ppc^gamma`` fitted to ``points`` measured spreads.

    ``alpha_fitted`` and ``gamma_fitted`` are false where the value was assumed (1);
    ``alpha_se``, ``gamma_se`` the standard errors (nan without a residual degree of freedom
    or when assumed); ``unscaled`` the covariance of the fitted ``(log C, alpha, gamma)``
    over the residual variance ``s2`` (zero rows and columns for assumed ones), ``dof`` the
    residual degrees of freedom, ``coarse_left_out`` how many of the coarser cell sizes given
    were not fitted (``FINEST``), ``separable`` whether the points could have fitted
    ``gamma`` (false when they lie on one line ``ppc ∝ dx^-b``); ``floor`` the mean
    measurement variance of the points' ``log sigma^2`` and ``floor_dof`` its degrees of
    freedom (nan when not given: the band then rests on ``s2`` alone)."""

    C: float
    alpha: float
    gamma: float
    alpha_fitted: bool
    gamma_fitted: bool
    alpha_se: float
    gamma_se: float
    unscaled: np.ndarray
    s2: float
    dof: int
    points: int
    separable: bool
    coarse_left_out: int = 0
    floor: float = math.nan
    floor_dof: float = math.nan

    def sigma(self, dx: float, ppc: float) -> float:
        """The modelled spread of a level of cell size ``dx`` (m) and ``ppc`` parcels per cell."""
        return math.sqrt(self.C * dx**self.alpha / ppc**self.gamma)

    def ppc(self, dx: float, sigma: float) -> float:
        """The parcels per cell that give the spread ``sigma`` at cell size ``dx``."""
        return (self.C * dx**self.alpha / sigma**2) ** (1.0 / self.gamma)

    def band(self, dx: float, ppc: float, level: float = 0.95) -> tuple[float, float]:
        """The ``level`` prediction band of the spread measured at ``(dx, ppc)``, on
        ``max(s2, floor)`` (module docstring); ``(nan, nan)`` when neither is known."""
        s2, dof = self.s2, self.dof
        if self.floor_dof > 0 and not (dof > 0 and s2 >= self.floor):
            s2, dof = self.floor, self.floor_dof
        if not (dof > 0 and np.isfinite(s2)):
            return (math.nan, math.nan)
        x0 = np.array([1.0, math.log(dx), -math.log(ppc)])
        half = stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(s2 * (1.0 + x0 @ self.unscaled @ x0))
        centre = self.sigma(dx, ppc)
        return (centre * math.exp(-half / 2), centre * math.exp(half / 2))

    def describe(self) -> str:
        """One line: the fitted law and what was assumed."""

        def value(name: str, v: float, se: float, fitted: bool) -> str:
            if not fitted:
                return f"{name} = {v:.4g} (assumed)"
            return f"{name} = {v:.4g}" + (f" +- {se:.2g}" if np.isfinite(se) else "")

        return (
            f"sigma^2 = C dx^alpha / ppc^gamma: C = {self.C:.4g}, "
            f"{value('alpha', self.alpha, self.alpha_se, self.alpha_fitted)}, "
            f"{value('gamma', self.gamma, self.gamma_se, self.gamma_fitted)} "
            f"({self.points} measured spreads, {self.dof} residual degree(s) of freedom"
            + (
                f"; the finest {FINEST} cell sizes, {self.coarse_left_out} coarser left out)"
                if self.coarse_left_out
                else ")"
            )
        )


def fit(
    dx: np.ndarray,
    ppc: np.ndarray,
    sigma: np.ndarray,
    gamma: float | None = None,
    variance: np.ndarray | None = None,
    variance_dof: np.ndarray | None = None,
) -> SpreadModel:
    """The spread model of the points where ``sigma`` is finite and positive, on the finest
    ``FINEST`` cell sizes among them.

    ``gamma`` given fixes it (the adaptive rule's effective law along its own levels);
    otherwise it is fitted when the points separate ``dx`` from ``ppc`` and assumed 1 when
    they do not (module docstring). ``variance``, with ``variance_dof``, is the measurement
    variance of each point's ``log sigma^2`` and its degrees of freedom: the floor of the
    bands (``campaign.plan.measured`` gives both from a campaign's seeds)."""
    dx, ppc, sigma = (np.asarray(a, float).ravel() for a in (dx, ppc, sigma))
    ok = np.isfinite(sigma) & (sigma > 0) & np.isfinite(ppc) & (ppc > 0)
    if not ok.any():
        raise ValueError("no measured spread (needs 2 or more seeds)")
    sizes = np.unique(np.round(np.log(dx[ok]), 12))
    coarse_left_out = max(sizes.size - FINEST, 0)
    if coarse_left_out:
        ok &= np.round(np.log(dx), 12) <= sizes[FINEST - 1]
    floor, floor_dof = math.nan, math.nan
    if variance is not None:
        v = np.asarray(variance, float).ravel()
        n = np.asarray(variance_dof, float).ravel()
        known = ok & np.isfinite(v) & (n > 0)
        # one value per distinct point, as for the fit below
        _, first = np.unique(np.column_stack([dx, ppc, sigma])[known], axis=0, return_index=True)
        v, n = v[known][first], n[known][first]
        if v.size and v.sum() > 0:
            floor = float(v.mean())
            floor_dof = float(v.sum() ** 2 / np.sum(v**2 / n))
    # the same level of two rules with the same parcels is the same runs (the same seeds):
    # one measurement, not two, or the fit would count a residual degree of freedom it has not
    points = np.unique(np.column_stack([dx[ok], ppc[ok], sigma[ok]]), axis=0)
    y = np.log(points[:, 2] ** 2)
    x, z = np.log(points[:, 0]), np.log(points[:, 1])
    alpha_fitted = np.unique(np.round(x, 12)).size >= 2
    separable = alpha_fitted and _separable(x, z)
    gamma_fitted = gamma is None and separable
    g = float(gamma) if gamma is not None else 1.0
    columns = [np.ones_like(x)]
    if alpha_fitted:
        columns.append(x)
    if gamma_fitted:
        columns.append(-z)
    X = np.column_stack(columns)
    # the assumed terms move to the left-hand side: y + g z - (1 if alpha assumed) x
    rhs = y + (0.0 if gamma_fitted else g * z) - (0.0 if alpha_fitted else x)
    coef, *_ = np.linalg.lstsq(X, rhs, rcond=None)
    dof = int(x.size - X.shape[1])
    residual = rhs - X @ coef
    s2 = float(residual @ residual / dof) if dof > 0 else math.nan
    inverse = np.linalg.inv(X.T @ X)
    unscaled = np.zeros((3, 3))
    keep = [0] + ([1] if alpha_fitted else []) + ([2] if gamma_fitted else [])
    unscaled[np.ix_(keep, keep)] = inverse
    log_c = float(coef[0])
    alpha = float(coef[1]) if alpha_fitted else 1.0
    g = float(coef[-1]) if gamma_fitted else g
    se = np.sqrt(np.diag(unscaled) * s2) if dof > 0 else np.full(3, math.nan)
    return SpreadModel(
        C=math.exp(log_c),
        alpha=alpha,
        gamma=g,
        alpha_fitted=bool(alpha_fitted),
        gamma_fitted=bool(gamma_fitted),
        alpha_se=float(se[1]) if alpha_fitted else math.nan,
        gamma_se=float(se[2]) if gamma_fitted else math.nan,
        unscaled=unscaled,
        s2=s2,
        dof=dof,
        points=int(x.size),
        separable=bool(separable),
        coarse_left_out=coarse_left_out,
        floor=floor,
        floor_dof=floor_dof,
    )


def _separable(x: np.ndarray, z: np.ndarray) -> bool:
    """Whether the points' ``log dx`` and ``log ppc`` are not on one line (and the fit then
    has a parameter to spare for ``gamma``)."""
    if x.size < 3:
        return False
    centred = np.column_stack([x - x.mean(), z - z.mean()])
    s = np.linalg.svd(centred, compute_uv=False)
    return bool(s[0] > 0 and s[-1] / s[0] > COLLINEAR)
