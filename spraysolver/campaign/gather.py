"""``DIR/campaign.nc``: the metrics of every run on dimensions ``(rule, nx, seed)``.

For each ``[[metric]]`` named ``M`` the file holds

- ``M(rule, nx, seed)``: the norm of ``run - reference`` (``metrics.norm``), the reference
  being the mean over the reference seeds, restricted to the run's mesh by exact cell
  averaging (field metrics) or taken on the common output times (series metrics);
- ``M_bias(rule, nx)``: the norm of ``mean over seeds(run) - reference`` (deterministic
  part, plus the residual noise of a finite ensemble);
- ``M_cell_std(rule, nx)``: the norm of the per-cell (per-time) standard deviation over
  the seeds, ``ddof = 1`` (statistical part);
- ``M_deviation(rule, nx, seed)``: the norm of ``run - mean over seeds(run)``; for L2
  metrics ``M_cell_std^2 = sum_s M_deviation^2 / (n - 1)``, which lets the analysis resample
  the spread over seeds;
- ``M_functional(rule, nx, seed)``: the volume (time) average of the field (series), a
  scalar for Richardson extrapolation; ``M_reference_functional`` is the reference's.

and, per run, ``completed``, ``steps`` and ``n_parcels_end``; per rule ``exponent_b``, per
rule and level ``planned`` (a rule may run on some levels only) and ``n_parcels_target``.
A missing value (failed run, failed reference, level not planned) is
NaN; ``failed_runs`` (global attribute, JSON) says which and why. Nothing in the file
depends on wall-clock time or on the executor, so two executions give identical data.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from spraysolver import __version__
from spraysolver.analysis.cf import cf_dataset
from spraysolver.analysis.outputs import open_fields
from spraysolver.campaign import metrics
from spraysolver.campaign.jobs import CAMPAIGN_NC, Job, unverified
from spraysolver.campaign.schema import ADAPTIVE, Campaign, Metric, ParcelRule, seed_list
from spraysolver.case.errors import toml_value
from spraysolver.case.load import load_case
from spraysolver.case.schema import Case
from spraysolver.output import RUN_FILE


def _extract(ds: xr.Dataset, metric: Metric) -> tuple[np.ndarray, np.ndarray | None]:
    """``(values, times)``: the field at the metric's time (times None), or the series."""
    if metric.field is not None:
        return metrics.field_at(ds, metric.field, metric.time), None
    return np.asarray(ds[metric.series].values, float), np.asarray(ds["time"].values, float)


def _units(ds: xr.Dataset, metric: Metric) -> str:
    return str(ds[metric.field or metric.series].attrs.get("units", "1"))


def write_campaign_nc(
    campaign: Campaign,
    case_dir: Path,
    out: Path,
    jobs: list[Job],
    failed: dict[str, str],
    campaign_text: str,
) -> Path:
    """Gather every run's metrics into ``out/campaign.nc`` (replaced atomically).

    Only runs that completed and verify (``jobs.unverified``) are read; every other run not
    in ``failed`` is added to it with the reason, so ``failed_runs`` names it and its values
    are NaN. The figures of each run (steps, parcels, the rule's ``b`` and parcel target)
    are read from what the run recorded (``run.json``, the attributes of ``fields.nc``)."""
    base = load_case(case_dir, [f"{k}={toml_value(v)}" for k, v in campaign.set.items()])
    failed = dict(failed)
    for job in jobs:
        if job.label not in failed and (why := unverified(job)):
            failed[job.label] = why
    reference, ref_units, ref_used = _reference(campaign, jobs, failed)
    table = _Table(campaign)
    by_level: dict[tuple[str, int], list[Job]] = {}
    for job in jobs:
        if job.group == "runs":
            by_level.setdefault((job.rule, job.nx), []).append(job)
    for (rule, nx), level_jobs in by_level.items():
        table.gather_level(rule, nx, level_jobs, failed, reference)
    data: dict[str, tuple] = {}
    for metric in campaign.metric:
        data.update(
            _metric_variables(
                metric,
                table.per_metric[metric.name],
                ref_units.get(metric.name, "1"),
                ref_used,
                reference.get(metric.name),
            )
        )
    data.update(table.run_variables(base))
    length = base.mesh.x[1] - base.mesh.x[0]
    ds = xr.Dataset(data, coords=table.coordinates(length))
    ds.attrs = {
        "Conventions": "CF-1.10",
        "title": " ".join(campaign.description.split()),
        "spraysolver_version": __version__,
        "campaign_toml": campaign_text,
        "base_case_toml": base.to_toml(),
        "dim": base.mesh.dim,
        "domain_length_x": length,
        "reference_nx": campaign.reference.nx,
        "reference_runs": ref_used,
        "failed_runs": json.dumps(dict(sorted(failed.items()))),
        "n_failed_runs": len(failed),
    }
    path = out / CAMPAIGN_NC
    tmp = path.with_suffix(".nc.tmp")
    cf_dataset(ds, "spraysolver campaign run").to_netcdf(tmp, format="NETCDF4")
    os.replace(tmp, path)
    return path


RefValues = dict[str, tuple[np.ndarray, np.ndarray | None]]
"""Per metric, the reference values and their output times (``None`` for a field)."""


class _Table:
    """The arrays of ``campaign.nc`` on ``(rule, nx, seed)``, filled level by level."""

    def __init__(self, campaign: Campaign) -> None:
        self.campaign = campaign
        self.rules = [r.name for r in campaign.rule]
        self.levels, self.seeds = campaign.levels, seed_list(campaign)
        shape = (len(self.rules), len(self.levels), len(self.seeds))
        self.completed = np.zeros(shape, np.int8)
        self.steps = np.full(shape, -1, np.int64)
        self.n_end = np.full(shape, -1, np.int64)
        self.exponent_b = np.full(len(self.rules), np.nan)
        self.n_target = np.full(shape[:2], np.nan)
        self.planned = np.zeros(shape[:2], np.int8)
        self.per_metric = {
            m.name: {
                "error": np.full(shape, np.nan),
                "functional": np.full(shape, np.nan),
                "deviation": np.full(shape, np.nan),
                "bias": np.full(shape[:2], np.nan),
                "cell_std": np.full(shape[:2], np.nan),
            }
            for m in campaign.metric
        }

    def gather_level(
        self, rule: str, nx: int, jobs: list[Job], failed: dict[str, str], reference: RefValues
    ) -> None:
        """Read the runs of one ``(rule, nx)`` and their ensemble statistics."""
        r, lv = self.rules.index(rule), self.levels.index(nx)
        self.planned[r, lv] = 1
        samples: dict[str, list[tuple[int, np.ndarray, np.ndarray]]] = {
            m.name: [] for m in self.campaign.metric
        }
        for job in jobs:
            s = self.seeds.index(job.seed)
            if job.label in failed:
                continue
            record = json.loads((Path(job.out_dir) / RUN_FILE).read_text(encoding="utf-8"))
            self.completed[r, lv, s] = 1
            self.steps[r, lv, s] = record["steps"]
            self.n_end[r, lv, s] = record.get("n_parcels", -1)
            with open_fields(job.out_dir) as ds:  # fields.nc and the files continuing it
                self.exponent_b[r] = ds.attrs["parcel_exponent_b"]
                self.n_target[r, lv] = ds.attrs["n_parcels_target"]
                for metric in self.campaign.metric:
                    ref = reference.get(metric.name)
                    if ref is not None:
                        samples[metric.name].append((s, *_paired(ds, metric, ref, nx)))
        for metric in self.campaign.metric:
            if samples[metric.name]:
                self._statistics(metric, r, lv, samples[metric.name])

    def _statistics(
        self, metric: Metric, r: int, lv: int, found: list[tuple[int, np.ndarray, np.ndarray]]
    ) -> None:
        stats = metrics.ensemble_statistics([v for _, v, _ in found], found[0][2], metric.norm)
        slot = self.per_metric[metric.name]
        pairs = zip(found, stats["error"], stats["deviation"], strict=True)
        for (s, values, _), error, deviation in pairs:
            slot["error"][r, lv, s] = error
            slot["deviation"][r, lv, s] = deviation
            slot["functional"][r, lv, s] = float(np.mean(values))
        slot["bias"][r, lv] = stats["bias"]
        slot["cell_std"][r, lv] = stats["cell_std"]

    def run_variables(self, base: Case) -> dict[str, tuple]:
        """The per-run and per-level variables other than the metrics."""
        dims3, dims2 = ("rule", "nx", "seed"), ("rule", "nx")
        data: dict[str, tuple] = {}
        data["completed"] = (
            dims3, self.completed, {"units": "1", "long_name": "1 if the run completed"}
        )  # fmt: skip
        data["planned"] = (
            dims2, self.planned, {"units": "1", "long_name": "1 if the rule runs on this level"}
        )  # fmt: skip
        data["steps"] = (dims3, self.steps, {"units": "1", "long_name": "time steps of the run"})
        data["n_parcels_end"] = (
            dims3, self.n_end, {"units": "1", "long_name": "parcels at the end"}
        )  # fmt: skip
        cells = _cells(self.levels, base)
        for r, rule in enumerate(self.campaign.rule):
            if rule.rule == ADAPTIVE:  # the b of its decisions, fitted: ppc ~ dx^-b
                ok = np.isfinite(self.n_target[r])
                self.exponent_b[r] = np.nan
                if ok.sum() >= 2:
                    ppc = self.n_target[r, ok] / cells[ok]
                    dx = 1.0 / np.asarray(self.levels, float)[ok]
                    self.exponent_b[r] = -np.polyfit(np.log(dx), np.log(ppc), 1)[0]
        data["exponent_b"] = (
            ("rule",), self.exponent_b,
            {"units": "1", "long_name": "b of ppc ~ dx^-b (adaptive: fitted to its levels)"},
        )  # fmt: skip
        expected = [_expected_order(rule) for rule in self.campaign.rule]
        data["expected_order"] = (
            ("rule",),
            np.array([e for e, _ in expected], float),
            {"units": "1", "long_name": "spread order the rule is built for (NaN: none given)"},
        )
        data["expected_source"] = (
            ("rule",),
            np.array([w for _, w in expected], dtype=object),
            {"long_name": "where expected_order comes from"},
        )
        data["n_parcels_target"] = (
            dims2, self.n_target,
            {"units": "1", "long_name": "parcels the rule asks for, all sources"},
        )  # fmt: skip
        data["n_cells"] = (("nx",), cells, {"units": "1", "long_name": "cells of the mesh"})
        return data

    def coordinates(self, length: float) -> dict[str, tuple]:
        """``rule``, ``nx``, ``seed`` and the cell size ``dx`` of every level."""
        levels = self.levels
        return {
            "rule": ("rule", np.array(self.rules, dtype=object), {"long_name": "parcel rule"}),
            "nx": ("nx", np.array(levels, np.int64), {"units": "1", "long_name": "cells in x"}),
            "seed": (
                "seed",
                np.array(self.seeds, np.int64),
                {"units": "1", "long_name": "case seed"},
            ),
            "dx": (
                "nx",
                length / np.array(levels, float),
                {"units": "m", "long_name": "cell size"},
            ),
        }


def _cells(levels: list[int], base: Case) -> np.ndarray:
    """Cells of the mesh of each level (2D: ``mesh.ny`` scaled like ``nx``)."""
    nx = np.array(levels, np.int64)
    if base.mesh.dim == 1:
        return nx
    return (nx * nx * base.mesh.ny // base.mesh.nx).astype(np.int64)


def _expected_order(rule: ParcelRule) -> tuple[float, str]:
    """The spread order a rule is built for and where it comes from; NaN when it names
    none (the analysis then shows the paper's ``(1 + b) / 2``)."""
    if rule.rule == "target-order":
        return float(rule.order), "target-order rule: order p, b = 2p - 1"
    if rule.rule == ADAPTIVE:
        if rule.order is not None:
            return float(rule.order), "adaptive rule: its target order"
        return float("nan"), ""
    if rule.expected_order is not None:
        return float(rule.expected_order), "expected_order of the rule (a plan's target)"
    return float("nan"), ""


def _paired(
    ds: xr.Dataset, metric: Metric, ref: tuple[np.ndarray, np.ndarray | None], nx: int
) -> tuple[np.ndarray, np.ndarray]:
    """A run's values of ``metric`` and the reference's on the same cells (restricted) or the
    same output times."""
    values, times = _extract(ds, metric)
    if times is None:
        return values, metrics.restrict(ref[0], metrics.ratio(ref[0].shape[-1], nx))
    ia, ib = metrics.common_times(times, ref[1])
    return values[ia], ref[0][ib]


def _metric_variables(
    metric: Metric,
    slot: dict[str, np.ndarray],
    units: str,
    ref_used: str,
    ref: tuple[np.ndarray, np.ndarray | None] | None,
) -> dict[str, tuple]:
    """The variables of one metric: the errors, bias, spread, deviations and functionals."""
    dims3, dims2 = ("rule", "nx", "seed"), ("rule", "nx")
    what = (
        f"{metric.field} at t = {'end' if metric.time is None else metric.time} s"
        if metric.field
        else f"time series {metric.series} on the common output times"
    )
    attrs = {
        "units": units,
        "metric_quantity": metric.field or metric.series,
        "metric_kind": "field" if metric.field else "series",
        "norm": metric.norm,
        "norm_definition": {
            "L1": "sum |e| dV / V",
            "L2": "sqrt(sum e^2 dV / V)",
            "Linf": "max |e|",
        }[metric.norm],
        "reference": ref_used,
        "restriction": "exact conservative cell averaging over reference.nx / nx fine cells"
        if metric.field
        else "none (common output times)",
    }
    name = metric.name
    return {
        name: (dims3, slot["error"], {**attrs, "long_name": f"{metric.norm} error of {what}"}),
        f"{name}_bias": (
            dims2,
            slot["bias"],
            {**attrs, "long_name": f"{metric.norm} norm of ensemble mean minus reference, {what}"},
        ),
        f"{name}_cell_std": (
            dims2,
            slot["cell_std"],
            {**attrs, "long_name": f"{metric.norm} norm of the per-cell std over seeds, {what}"},
        ),
        f"{name}_deviation": (
            dims3,
            slot["deviation"],
            {"units": units, "long_name": f"{metric.norm} norm of run minus ensemble mean, {what}"},
        ),
        f"{name}_functional": (
            dims3,
            slot["functional"],
            {"units": units, "long_name": f"mean of {what} over the domain (or times)"},
        ),
        f"{name}_reference_functional": (
            (),
            float(np.mean(ref[0])) if ref is not None else np.nan,
            {"units": units, "long_name": f"mean of the reference {what}"},
        ),
    }


def _reference(
    campaign: Campaign, jobs: list[Job], failed: dict[str, str]
) -> tuple[RefValues, dict[str, str], str]:
    """The ensemble mean of the completed reference runs, per metric, and their units."""
    ref_jobs = [j for j in jobs if j.group == "reference" and j.label not in failed]
    if not ref_jobs:
        return {}, {}, "none: every reference run failed"
    values: dict[str, list[np.ndarray]] = {m.name: [] for m in campaign.metric}
    times: dict[str, np.ndarray | None] = {}
    units: dict[str, str] = {}
    for job in ref_jobs:
        with open_fields(job.out_dir) as ds:  # fields.nc and the files continuing it
            for metric in campaign.metric:
                v, t = _extract(ds, metric)
                values[metric.name].append(v)
                times[metric.name] = t
                units[metric.name] = _units(ds, metric)
    seeds = " ".join(str(j.seed) for j in ref_jobs)
    used = (
        f"mean of {len(ref_jobs)} runs of {campaign.reference.name} at nx = {ref_jobs[0].nx}, "
        f"seeds {seeds}"
    )
    mean = {name: (np.mean(np.stack(v), axis=0), times[name]) for name, v in values.items()}
    return mean, units, used


def undefined_metrics(path: Path) -> list[str]:
    """Metrics of a ``campaign.nc`` that are NaN in every completed run although some run
    completed (the metric's field or series is itself undefined, e.g. NaN in the runs'
    files), each as ``'<name>: <why>'``; a metric is a variable ``M(rule, nx, seed)`` with
    an ``M_functional`` beside it. Empty for a campaign whose metrics are all defined."""
    with xr.open_dataset(path) as ds:
        if "completed" not in ds:
            return []
        done = ds["completed"].values == 1
        out = []
        for name in ds.data_vars:
            if f"{name}_functional" not in ds or not done.any():
                continue
            values = ds[name].values[done]
            if np.isnan(values).all():
                out.append(
                    f"{name}: NaN in all {int(done.sum())} completed runs (its "
                    f"{ds[name].attrs.get('long_name', 'values')} is undefined; look for NaN "
                    "in the runs' fields.nc)"
                )
        return out
