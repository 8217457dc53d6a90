"""What a run costs: the work it does, and seconds per unit of work fitted to measured runs.

A time step costs a fixed overhead, a part proportional to the cells and a part proportional
to the parcels in flight, so the steady part of a run's wall time is

    T = t_step * steps + t_cell * cell_steps + t_parcel * parcel_steps

with ``cell_steps = steps * cells`` and ``parcel_steps`` the parcels in flight summed over
the steps. ``run.json`` records ``steps``, ``cell_steps``, ``parcel_steps``, the wall time
and ``startup_s``, the wall time until the first step had finished (numba's compilation or
cache load, the first output). The start-up does not scale with the work and is left out of
the fit: a pilot whose first run compiled the kernels would otherwise teach the model that
small runs are expensive.

The three coefficients are fitted by non-negative least squares on relative residuals
(every run counts alike, small or large). A pilot can fail to determine them: tiny runs whose
time is all per-step overhead say nothing of the per-parcel cost, and a single rule with a
fixed number of parcels per cell moves cells and parcels in proportion. ``CostModel.predict``
therefore returns, with each prediction, its relative standard error from the fit's
covariance (unconstrained least squares, with a floor of ``TIMING_NOISE`` on the residual
scatter, since repeated timings on a shared machine scatter by that much), plus the part of
the predicted work that lies outside what the pilot measured (a direction of the work space
its runs did not span). ``determined`` is false when either is too large to trust the figure
within a factor of two.

Before a run, its work is estimated from its case alone (``case_work``): the steps from the
time step of the initial state, the cells from the mesh and the parcels in flight from the
parcel rule and the sources. ``Estimator`` turns that work into seconds for the campaign
runner's schedule (``spraysolver.campaign.schedule``): with the coefficients fitted to the
campaign's earlier completed runs where they determine the figure, else with
``DEFAULT_COEFFICIENTS`` scaled to those runs (or as they are, before any run).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

from spraysolver.case.rules import outputs_of
from spraysolver.case.schema import Case
from spraysolver.output import RUN_FILE

TERMS = ("steps", "cell_steps", "parcel_steps")
"""The work a run does, in the order of the fitted coefficients."""

TIMING_NOISE = 0.05
"""Relative scatter of repeated timings of one run on a shared machine (about 5 % here)."""

MAX_RELATIVE_ERROR = 0.3
"""A prediction whose relative standard error is above this is not trusted (two standard
errors of 0.3 span a factor of about two)."""

MAX_UNMEASURED = 0.1
"""Largest share of a predicted run's work that may lie outside the span of the pilot."""


@dataclass(frozen=True)
class Work:
    """The work of one run: time steps, cell updates and parcel updates."""

    steps: float
    cell_steps: float
    parcel_steps: float

    def vector(self) -> np.ndarray:
        return np.array([self.steps, self.cell_steps, self.parcel_steps], float)


@dataclass(frozen=True)
class Timing:
    """One measured run: its work, steady wall time (s) and start-up time (s)."""

    work: Work
    seconds: float
    startup_s: float


def read_timing(path: Path) -> Timing | None:
    """The timing of a completed run from its ``run.json`` (``None`` if it has none)."""
    try:
        record = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if record.get("status") != "completed" or not record.get("steps"):
        return None
    if any(record.get(term) is None for term in TERMS) or record.get("startup_s") is None:
        return None  # written before run.json recorded the work
    startup = float(record["startup_s"])
    work = Work(*(float(record[term]) for term in TERMS))
    return Timing(work, max(float(record["wall_time_s"]) - startup, 0.0), startup)


def read_timings(directory: Path) -> list[Timing]:
    """Timings of every completed run below ``directory`` (a campaign's ``runs/``)."""
    timings = (read_timing(path) for path in sorted(Path(directory).rglob(RUN_FILE)))
    return [t for t in timings if t is not None and t.seconds > 0]


@dataclass(frozen=True)
class Prediction:
    """A predicted steady wall time (s), its relative standard error, the share of the work
    outside the pilot's span, and whether the figure is to be trusted within a factor 2."""

    seconds: float
    relative_error: float
    unmeasured: float

    @property
    def determined(self) -> bool:
        return self.relative_error <= MAX_RELATIVE_ERROR and self.unmeasured <= MAX_UNMEASURED


@dataclass(frozen=True)
class CostModel:
    """Seconds per step, per cell-step and per parcel-step, fitted to measured runs."""

    coefficients: np.ndarray
    """``(t_step, t_cell, t_parcel)`` in s, non-negative."""
    covariance: np.ndarray
    """Covariance of the unconstrained estimate of the coefficients (s^2)."""
    span: np.ndarray
    """Orthonormal basis (rows) of the work directions the pilot measured, in scaled units."""
    scale: np.ndarray
    """Typical size of each work term in the pilot (the units of ``span``)."""
    startup_s: float
    """Median start-up time of the pilot's runs (s)."""
    runs: int

    def predict(self, work: Work) -> Prediction:
        x = work.vector()
        seconds = float(x @ self.coefficients)
        spread = float(np.sqrt(max(x @ self.covariance @ x, 0.0)))
        scaled = x / self.scale
        inside = self.span.T @ (self.span @ scaled)
        norm = float(np.linalg.norm(scaled))
        unmeasured = float(np.linalg.norm(scaled - inside) / norm) if norm > 0 else 0.0
        relative = spread / seconds if seconds > 0 else np.inf
        return Prediction(seconds, relative, unmeasured)


def fit(timings: list[Timing]) -> CostModel:
    """The cost model of ``timings`` (``ValueError`` if there are none)."""
    if not timings:
        raise ValueError("no completed run with a recorded work and wall time")
    X = np.array([t.work.vector() for t in timings])
    T = np.array([t.seconds for t in timings])
    scale = np.where(X.max(axis=0) > 0, X.max(axis=0), 1.0)
    A = X / scale / T[:, None]  # relative residuals: row i reads sum_k A_ik beta_k = 1
    beta, _ = nnls(A, np.ones(len(T)))
    # Uncertainty of the unconstrained fit on the same rows; directions with no data (zero
    # singular values) are reported through ``span``, not through the covariance.
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s > s.max() * 1e-8 if s.size and s.max() > 0 else np.zeros(0, bool)
    free = np.linalg.lstsq(A, np.ones(len(T)), rcond=None)[0]
    dof = len(T) - int(keep.sum())
    scatter = float(np.sqrt(np.sum((A @ free - 1.0) ** 2) / dof)) if dof > 0 else 0.0
    sigma = max(scatter, TIMING_NOISE)
    inv = (Vt[keep].T / s[keep] ** 2) @ Vt[keep]
    covariance = sigma**2 * inv / np.outer(scale, scale)
    return CostModel(
        coefficients=beta / scale,
        covariance=covariance,
        span=Vt[keep],
        scale=scale,
        startup_s=float(np.median([t.startup_s for t in timings])),
        runs=len(timings),
    )


DEFAULT_COEFFICIENTS = np.array([3e-4, 1e-7, 3e-7])
"""``(t_step, t_cell, t_parcel)`` in s before any run of a campaign has been timed: tiny
runs of ``cases/evaporating-cloud-1d`` on the 2-core development VM (3e-4 s per 1D coupled
step, 3e-7 s per parcel-step of the full droplet models, ``tests/unit/test_cost_estimate.py``)
and a cell of the 2D gas step (``spraysolver bench gas``, about 1e7 cell-updates/s). Only
their ratios matter to the order of the runs; their scale is corrected by every timed run."""

DEFAULT_STARTUP_S = 0.05
"""Start-up (numba's cache load, the first output) of a run before any has been timed (s)."""


def case_work(case: Case) -> Work:
    """The work ``case`` will do, estimated before it runs.

    Steps: ``time.end / dt`` with ``dt`` the fixed step or the CFL step of the initial gas
    state (acoustic and diffusive, as ``Simulation.stable_dt``; the spray's limits are not
    known before the run), plus one shortened step per output. Parcels in flight: every
    cloud's parcels for the whole run, an injector's parcels as they are released (evenly
    over its duration); evaporated and escaped parcels are not subtracted (an upper bound,
    the same for every level of a case, so the order of the runs keeps)."""
    end = case.time.end
    if case.time.dt is not None:
        raw_steps = end / case.time.dt
    else:
        from spraysolver.case.build import build

        gas = build(case).gas
        raw_steps = end * (gas.max_signal_rate() + gas.max_diffusive_rate()) / case.cfl
    steps = math.ceil(raw_steps * (1 - 1e-9)) + outputs_of(case) - 1  # 1e-4 / 1e-6 > 100
    cells = case.mesh.nx * (case.mesh.ny or 1)
    in_flight = 0.0
    if case.spray is not None:
        per_source = case.parcels.scaling_rule().n_parcels(case.mesh.nx, case.mesh.dim)
        released = len(case.spray.cloud) + sum(
            _released_share(i.start, i.duration, end) for i in case.spray.injector
        )
        in_flight = per_source * released
    return Work(float(steps), float(steps * cells), float(steps * in_flight))


def _released_share(start: float, duration: float, end: float) -> float:
    """Mean over ``[0, end]`` of the share of an injector's parcels released by then."""
    a, b = min(max(start, 0.0), end), min(max(start + duration, 0.0), end)
    ramp = ((b - start) ** 2 - (a - start) ** 2) / (2 * duration)
    return (ramp + end - b) / end


@dataclass(frozen=True)
class Estimator:
    """Seconds a run will take on one thread, from its estimated work."""

    model: CostModel | None
    """The fit to the campaign's timed runs, if there were any."""
    scale: float
    """Median measured / default-predicted steady time of those runs (1 without runs)."""

    def seconds(self, work: Work) -> float:
        """Estimated wall time of a run doing ``work``, start-up included (s)."""
        if self.model is not None:
            guess = self.model.predict(work)
            if guess.determined:
                return guess.seconds + self.model.startup_s
        startup = self.model.startup_s if self.model is not None else DEFAULT_STARTUP_S
        return self.scale * float(work.vector() @ DEFAULT_COEFFICIENTS) + startup


def estimator(timings: list[Timing]) -> Estimator:
    """The estimator of a campaign whose completed runs took ``timings`` (may be empty)."""
    if not timings:
        return Estimator(None, 1.0)
    ratios = [t.seconds / float(t.work.vector() @ DEFAULT_COEFFICIENTS) for t in timings]
    return Estimator(fit(timings), float(np.median(ratios)))
