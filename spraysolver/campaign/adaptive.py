"""Adaptive parcel rules: each level's parcels decided from the spread measured so far.

A ``[[rule]]`` with ``rule = "adaptive"`` runs its levels in order. The first level gets
``n_ref`` parcels per source at ``nx_ref``'s parcels per cell. When every seed of a level has
completed, the per-cell spread ``sigma`` of the rule's ``metric`` (the norm of the per-cell
standard deviation over the seeds, as ``M_cell_std`` of ``campaign.nc``) is measured and the
next level gets the parcels that put its spread on the target line

    sigma*(dx) = sigma_1 (dx / dx_1)^p

through the first level's measured spread (``order = p``; with ``error = E``, ``p`` is the
order of the line from ``sigma_1`` to ``E`` at the finest level). With ``order``, a level
that came out off the line is made up for by aiming the levels still to come a common
factor off it, so that the least-squares spread order over all levels is ``p``
(``decide``). The parcels come from the
spread model of ``campaign plan`` (``spraysolver.campaign.spread``) fitted to the rule's own
levels measured so far, with ``gamma = 1``: its levels lie close to one line ``ppc ∝ dx^-b``,
along which ``gamma`` cannot be told from ``alpha``, and the effective ``alpha`` of that line
is what the next level, on the same line, needs (``alpha = 1``, the paper's transient regime,
while only one level is measured; ``alpha`` may come out negative, a spray whose noise does
not average down):

    ppc(dx) = C dx^alpha / sigma*(dx)^2.

Each fit uses the finest three measured levels (``spread.FINEST``).

With ``pilot = "NAME"`` (a non-adaptive rule of the campaign run on all of this rule's levels,
typically ``fixed-per-cell``), the next level is predicted from the pilot's own step to it
instead of the fit: the spread law can change between two meshes (in the 1D injected spray its
``alpha`` at a fixed number of parcels per cell jumps from 0.15 on 16-64 cells to 0.65 on
64-128), and no fit of the levels before can see that. The pilot's runs are cheap, all run
before the adaptive levels, and measure the law at the next mesh directly:

    sigma(dx', ppc') = sigma_k (sigma_p'/sigma_p)(ppc_p'/ppc_p)^(1/2) (ppc_k/ppc')^(1/2)

(``k`` the rule's last measured level, ``p`` and ``p'`` the pilot's spreads and parcels per
cell at ``dx`` and ``dx'``), so that

    ppc' = ppc_k (sigma_p'/sigma_p)^2 (ppc_p'/ppc_p) (sigma_k / sigma*(dx'))^2.

It assumes the law separates as ``C(dx) ppc^-gamma`` with ``gamma = 1`` over the step: a
spread that falls like ``ppc^-0.4`` (``gamma = 0.8``) puts each level about ``(1 - gamma)/2
log(ppc'/ppc_k)`` (in ``log sigma``) above its aim, which the steering only partly makes
up. On synthetic laws with 7 % scatter per level (``tests/unit/test_adaptive.py``) the
pilot's step removes the miss a changing law causes (mean order 1.07 without it, 1.00 with
it, for the 1D injected spray's jump) at the price of more scatter where the law does not
change.

The decisions are a function of the completed
runs' files only: a resumed campaign, on any executor, decides the same parcels, and its
completed levels are reused. The runs of a decided level are ``fixed-total`` runs of the
decided parcels per source; ``campaign.nc`` records them as ``n_parcels_target``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spraysolver.analysis.outputs import open_fields
from spraysolver.campaign import metrics, spread
from spraysolver.campaign.jobs import Decided, Job, JobResult
from spraysolver.campaign.schema import ADAPTIVE, Campaign, ParcelRule
from spraysolver.case.schema import Case

DONE = ("completed", "skipped")
"""Statuses of a run whose files a decision may use."""


@dataclass(frozen=True)
class Measured:
    """One completed level of an adaptive rule: cell size (m), parcels per cell (all
    sources, the target number over cells) and the measured spread (metric units)."""

    dx: float
    ppc: float
    sigma: float


@dataclass(frozen=True)
class Decision:
    """The parcels per cell of the next level, the target spread, the ``alpha`` used and
    where it came from (``basis``: fitted, assumed, or the pilot's step)."""

    ppc: float
    sigma_target: float
    alpha: float
    basis: str


def target_order(rule: ParcelRule, first: Measured, dx_finest: float) -> float:
    """The spread order the rule steers to: ``order``, or that of the line from the first
    level's spread to ``error`` at the finest level."""
    if rule.order is not None:
        return float(rule.order)
    return math.log(first.sigma / rule.error) / math.log(first.dx / dx_finest)


def decide(
    measured: list[Measured],
    order: float,
    dx_levels: list[float],
    steer: bool,
    pilot: tuple[Measured, Measured] | None = None,
) -> Decision:
    """The parcels per cell of the level after the ``len(measured)`` measured ones
    (``dx_levels``: the cell sizes of all the rule's levels, coarsest first).

    The target is the line of ``order`` through the first measured spread. With ``steer``,
    the levels still to come are aimed a common factor ``exp(rho)`` off the line so that
    the least-squares slope over all levels, the spread order the report gives, is
    ``order``: with ``r_i = log(sigma_i / sigma*_i)`` of the measured levels and the slope
    weights ``c_k = (x_k - x_m) / sum (x - x_m)^2`` (``x = log dx``), ``rho = -sum_i c_i
    r_i / sum_(j to come) c_j``. The parcels then come from the pilot's step (``pilot``:
    its spreads at the last measured level and the next) or else from the spread model
    fitted to the measured levels (module docstring).
    """
    first, last = measured[0], measured[-1]
    dx_next = dx_levels[len(measured)]
    x_all = np.log(dx_levels)
    c = (x_all - x_all.mean()) / np.sum((x_all - x_all.mean()) ** 2)
    k = len(measured)
    line = first.sigma * (np.asarray(dx_levels) / first.dx) ** order
    rho = 0.0
    if steer and abs(c[k:].sum()) > 1e-12:
        r = np.log([m.sigma for m in measured]) - np.log(line[:k])
        rho = -float(c[:k] @ r) / float(c[k:].sum())
    target = float(line[k]) * math.exp(rho)
    if pilot is not None:
        now, following = pilot
        law = (following.sigma / now.sigma) ** 2 * (following.ppc / now.ppc)
        ppc = last.ppc * law * (last.sigma / target) ** 2
        alpha = math.log(law) / math.log(dx_next / last.dx)
        return Decision(ppc, target, alpha, "the pilot's step")
    model = spread.fit(
        np.array([m.dx for m in measured]),
        np.array([m.ppc for m in measured]),
        np.array([m.sigma for m in measured]),
        gamma=1.0,
    )
    basis = "fitted" if model.alpha_fitted else "assumed, one level measured"
    return Decision(model.ppc(dx_next, target), target, model.alpha, basis)


ROUNDOFF = 1e-10
"""A level's spread at most this fraction of the norm of its seed mean is round-off: the seeds
do not change the metric (a spray without a sampled quantity), and no parcel number steers it."""


def level_spread(
    rule: ParcelRule, campaign: Campaign, jobs: list[Job]
) -> tuple[float, float, float]:
    """The spread of the rule's metric over the seeds of one level's ``jobs`` (of this rule
    or its pilot; ``metrics.cell_spread``), the norm of their mean (its scale) and the
    parcels the runs were set to (``n_parcels_target``, all sources)."""
    metric = next(m for m in campaign.metric if m.name == rule.metric)
    samples = []
    for job in jobs:
        with open_fields(job.out_dir) as ds:  # fields.nc and the files continuing it
            parcels = float(ds.attrs["n_parcels_target"])
            if metric.field is not None:
                samples.append(metrics.field_at(ds, metric.field, metric.time))
            else:
                samples.append(np.asarray(ds[metric.series].values, float))
    scale = metrics.norm(np.mean(samples, axis=0), metric.norm)
    return metrics.cell_spread(samples, metric.norm), scale, parcels


class AdaptiveRules:
    """The decisions of a campaign's adaptive rules, taken as their levels complete.

    ``decided`` holds, per adaptive rule, the parcels per source of each level decided so
    far (the first level from the start). ``advance(jobs, results)`` measures every level
    whose seeds have all completed and decides the next one; ``note`` receives one line per
    plan and decision."""

    def __init__(self, campaign: Campaign, base: Case, note: Callable[[str], None]) -> None:
        self.campaign, self.note = campaign, note
        self.dim = base.mesh.dim
        self.length = base.mesh.x[1] - base.mesh.x[0]
        self.cells_per_nx = 1.0 if self.dim == 1 else base.mesh.ny / base.mesh.nx
        self.sources = len(base.spray.cloud) + len(base.spray.injector)
        self.rules = [r for r in campaign.rule if r.rule == ADAPTIVE]
        self.measured: dict[str, list[Measured]] = {r.name: [] for r in self.rules}
        self.spreads: dict[tuple[str, str, int], Measured] = {}
        """Measured levels by (adaptive rule, measured rule, nx): a pilot's level is the next
        level of one decision and the current level of the next, read once."""
        self.stopped: set[str] = set()
        self.decided: Decided = {}
        for rule in self.rules:
            nx = self.levels(rule)[0]
            self.decided[rule.name] = {nx: rule.first_parcels(base.parcels, nx, self.dim)}
            goal = (
                f"spread order {rule.order:g}"
                if rule.order is not None
                else (f"spread {rule.error:g} at nx = {self.levels(rule)[-1]}")
            )
            self.note(
                f"adaptive rule {rule.name}: {goal} of {rule.metric} on levels "
                f"{self.levels(rule)}; nx = {nx} gets "
                f"{self.decided[rule.name][nx] * self.sources:.6g} parcels "
                f"({self.ppc(nx, self.decided[rule.name][nx]):.4g} per cell), the next "
                "levels are decided as each level completes"
            )

    def levels(self, rule: ParcelRule) -> list[int]:
        return rule.levels or self.campaign.levels

    def cells(self, nx: int) -> float:
        return self.cells_per_nx * nx**self.dim

    def ppc(self, nx: int, n_per_source: float) -> float:
        return n_per_source * self.sources / self.cells(nx)

    def advance(self, jobs: list[Job], results: dict[str, JobResult]) -> bool:
        """Decide the next level of every adaptive rule whose last decided level has
        completed (all seeds); true if any level was decided."""
        progressed = False
        for rule in self.rules:
            if rule.name in self.stopped:
                continue
            levels, decided = self.levels(rule), self.decided[rule.name]
            nx = max(decided)
            if nx == levels[-1]:
                continue
            following = levels[levels.index(nx) + 1]
            steps = [(rule.name, nx)]
            if rule.pilot is not None:
                steps += [(rule.pilot, nx), (rule.pilot, following)]
            measures: list[Measured | None] = []
            for name, at in steps:
                measures.append(self.level(rule, name, at, jobs, results))
                if measures[-1] is None:
                    break
            if measures[-1] is None:
                continue  # not run yet, or stopped (with a note)
            own, *pilot = measures
            measured = self.measured[rule.name]
            measured.append(own)
            order = target_order(rule, measured[0], self.length / levels[-1])
            dx_levels = [self.length / n for n in levels]
            pair = (pilot[0], pilot[1]) if pilot else None
            d = decide(measured, order, dx_levels, steer=rule.order is not None, pilot=pair)
            n_per_source = d.ppc * self.cells(following) / self.sources
            decided[following] = n_per_source
            progressed = True
            how = d.basis
            if pilot:
                how += f" {rule.pilot} at nx = {nx} -> {following}"
            line = (
                f"adaptive rule {rule.name}: {rule.metric} spread {measured[-1].sigma:.4g} at "
                f"nx = {nx}; alpha = {d.alpha:.3g} ({how}); nx = {following} gets "
                f"{n_per_source * self.sources:.6g} parcels ({d.ppc:.4g} per cell) for the "
                f"target spread {d.sigma_target:.4g} (order {order:.3g})"
            )
            if d.ppc < 1:
                line += "; warning: fewer than one parcel per cell"
            self.note(line)
        return progressed

    def level(
        self, rule: ParcelRule, name: str, nx: int, jobs: list[Job], results: dict[str, JobResult]
    ) -> Measured | None:
        """The measured spread of rule ``name`` (``rule`` itself or its pilot) at ``nx`` in the
        metric ``rule`` steers, or ``None`` while its seeds have not all run; stops ``rule``
        (with a note) when some failed or the spread is round-off."""
        if (rule.name, name, nx) in self.spreads:
            return self.spreads[rule.name, name, nx]
        mine = [j for j in jobs if j.group == "runs" and j.rule == name and j.nx == nx]
        statuses = [results[j.label].status if j.label in results else "" for j in mine]
        if "" in statuses:
            return None  # not run yet
        runs = "its runs" if name == rule.name else f"the runs of its pilot {name}"
        if any(s not in DONE for s in statuses):
            bad = sum(s not in DONE for s in statuses)
            self.stopped.add(rule.name)
            self.note(
                f"adaptive rule {rule.name}: {bad} of {len(mine)} of {runs} at nx = {nx} did "
                "not complete, so its next levels cannot be decided; rerun the campaign to "
                "retry them"
            )
            return None
        sigma, scale, parcels = level_spread(rule, self.campaign, mine)
        if not sigma > ROUNDOFF * scale:
            self.stopped.add(rule.name)
            self.note(
                f"adaptive rule {rule.name}: the {rule.metric} spread of {runs} at nx = {nx} "
                f"is {sigma:.3g}, round-off against its mean {scale:.3g}: the seeds do not"
                " change this metric, so no parcel number steers it and the next levels are"
                " not run; give the case a sampled quantity (sizes, directions) or steer"
                " another metric"
            )
            return None
        if name == rule.name:
            ppc = self.ppc(nx, self.decided[name][nx])
        else:
            ppc = parcels / self.cells(nx)
        self.spreads[rule.name, name, nx] = Measured(self.length / nx, ppc, sigma)
        return self.spreads[rule.name, name, nx]
