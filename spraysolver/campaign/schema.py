"""Campaign files: ``campaign.toml`` read with ``tomllib`` and validated like case files.

A campaign names a base case, the refinement levels (``mesh.nx`` values), the parcel rules,
the seeds, a reference and the error metrics (docs/theory.md section 5). The
pydantic schema below is strict (unknown keys, wrong types and non-finite numbers are
refused); ``_check_consistency`` then applies the rules that involve several keys and
validates *every* case the campaign will run (base case + overrides + level + rule + seed),
so a campaign that would fail on bad input is refused before anything is written. Every
refusal is one ``spraysolver.case.errors.ConfigError`` line naming the file, the dotted key and
what is allowed; the words come from the same ``allowed`` text the case schema uses, and
``docs/campaign-reference.md`` is generated from these models (``python -m
spraysolver.campaign.docs``).
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator

from spraysolver.case.errors import ConfigError, toml_value
from spraysolver.case.load import load_case, not_a_file, read_toml, validate_model
from spraysolver.case.rules import check_rule_keys
from spraysolver.case.schema import (
    INT64_MAX,
    SAMPLING,
    NxRef,
    ParcelsTable,
    Positive,
    Strict,
)
from spraysolver.output import FIELD_ATTRS, SERIES_ATTRS
from spraysolver.spray.scaling import RULES as PARCEL_RULES

CAMPAIGN_FILE = "campaign.toml"

Count = Annotated[int, Field(ge=1, le=2**31 - 1)]
Seed = Annotated[int, Field(ge=0, le=INT64_MAX)]
Cells = Annotated[int, Field(ge=2, le=2**31 - 1)]
Overrides = dict[str, Any]
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
"""Rule and metric names become directory names and netCDF labels: no spaces or slashes."""


SET_ALLOWED = 'a table of case keys and values, e.g. {"time.end" = 1e-3}'
"""What a ``set`` table accepts (its type, ``dict[str, Any]``, has no schema words)."""

THREADS_ALLOWED = '"auto" or an integer >= 1'
"""What ``threads`` accepts (checked by ``_check_consistency``: its type is ``Any``, since the
schema words have no union of a string and a number)."""


def _flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"time": {"end": 1}}`` and ``{"time.end": 1}`` both mean ``{"time.end": 1}``."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


class _WithSet(Strict):
    @field_validator("set", check_fields=False)
    @classmethod
    def _dotted(cls, value: dict[str, Any]) -> dict[str, Any]:
        return _flatten(value)


class _Named(_WithSet):
    name: str = Field(
        description="label of the rule: runs go to DIR/runs/<name>/ (letters, digits, _ . -)"
    )


class _RuleKeys(ParcelsTable, _Named):
    """The keys a rule and the reference share: a name, the case's ``[parcels]`` keys (the
    one model of the parcel rule, ``case.schema.ParcelsTable``) and ``set``."""

    rule: Literal[PARCEL_RULES] = Field(  # type: ignore[valid-type]
        description="parcel-scaling rule (docs/theory.md section 1)"
    )
    n_ref: Positive | None = Field(
        None, description="parcels per source on the reference mesh; default the case's"
    )
    nx_ref: NxRef | None = Field(
        None, description="cells in x of the reference mesh; default the case's"
    )
    sampling: Literal[SAMPLING.names] | None = Field(  # type: ignore[valid-type]
        None, description="unit sequence of the sampling; default the case's"
    )
    set: Overrides = Field({}, description="extra case overrides for this rule, dotted keys")

    def overrides(self) -> list[tuple[str, Any]]:
        """The ``(dotted key, value)`` overrides of this rule, ``[parcels]`` keys first."""
        keys = ("rule", "exponent", "order", "n_ref", "nx_ref", "sampling")
        out = [(f"parcels.{k}", getattr(self, k)) for k in keys if getattr(self, k) is not None]
        return out + list(self.set.items())


ADAPTIVE = "adaptive"
"""The campaign-only rule whose parcels are decided level by level (``campaign.adaptive``)."""


class ParcelRule(_RuleKeys):
    """``[[rule]]``: one parcel-scaling rule of the study (the case's ``[parcels]`` keys).

    Each key is passed to every run of the rule as ``--set parcels.<key>=<value>``; a key
    left out keeps the base case's value. ``set`` adds further overrides for this rule only
    (e.g. another deposition kernel, to compare kernels on the same footing). ``levels``
    runs the rule on some of the campaign's levels only (a rule whose finest levels cost too
    much); its other levels are NaN in ``campaign.nc``.

    ``rule = "adaptive"`` decides its parcels level by level (``spraysolver.campaign.adaptive``):
    the first level gets ``n_ref`` parcels per source scaled per cell from ``nx_ref``; after
    each completed level the spread of ``metric`` is measured and the next level gets the
    parcels that keep the spread on the line of order ``order`` (or that reach the spread
    ``error`` at the finest level). Its runs are ``fixed-total`` runs of the decided number.
    """

    rule: Literal[(*PARCEL_RULES, ADAPTIVE)] = Field(  # type: ignore[valid-type]
        description="parcel-scaling rule (docs/theory.md section 1), or adaptive"
    )
    levels: Annotated[list[Cells], Field(min_length=2)] | None = Field(
        None, description="the campaign levels this rule runs on; default all"
    )
    metric: str | None = Field(
        None, description="metric whose spread an adaptive rule steers; adaptive only"
    )
    error: Positive | None = Field(
        None,
        description="spread of metric wanted at the finest level, instead of order (metric "
        "units); adaptive only",
    )
    pilot: str | None = Field(
        None,
        description="a non-adaptive rule run on all of this rule's levels whose step to each "
        "next level predicts it (campaign.adaptive); adaptive only",
    )
    expected_order: Positive | None = Field(
        None,
        description="order the rule is built for, shown as the report's theory (e.g. the "
        "target of campaign plan); power only",
    )

    def overrides(self) -> list[tuple[str, Any]]:
        """The rule's overrides; an adaptive rule's parcels come from its decisions."""
        if self.rule == ADAPTIVE:
            raise TypeError("an adaptive rule's overrides depend on its level (adaptive_overrides)")
        return super().overrides()

    def first_parcels(self, base: ParcelsTable, nx: int, dim: int) -> float:
        """An adaptive rule's parcels per source on its first level ``nx``: ``n_ref`` at
        ``nx_ref`` (the base case's where not given), the same parcels per cell."""
        n_ref = base.n_ref if self.n_ref is None else self.n_ref
        nx_ref = base.nx_ref if self.nx_ref is None else self.nx_ref
        return float(n_ref) * (nx / nx_ref) ** dim

    def adaptive_overrides(self, n_per_source: float) -> list[tuple[str, Any]]:
        """An adaptive rule's overrides on a level decided to have ``n_per_source`` parcels."""
        keys = [("parcels.rule", "fixed-total"), ("parcels.n_ref", n_per_source)]
        if self.sampling is not None:
            keys.append(("parcels.sampling", self.sampling))
        return keys + list(self.set.items())


class Reference(_RuleKeys):
    """``[reference]``: the finer, better-sampled runs whose ensemble mean is the reference.

    Each metric's reference is the mean over the reference seeds, restricted to each level
    by exact cell averaging, so ``nx`` must be an integer multiple of every level.
    """

    name: str = Field("reference", description="label of the reference (letters, digits, _ . -)")
    nx: Cells = Field(
        description="cells in x of the reference runs (2D: mesh.ny scaled by the same factor)"
    )
    seeds: Count = Field(4, description="number n of reference seeds")
    first_seed: Seed = Field(1, description="reference seeds are first_seed .. first_seed + n - 1")


class Metric(Strict):
    """``[[metric]]``: an error norm of a field at one output time, or of a time series.

    Field metric (``field``): the norm of ``run - reference`` on the run's mesh, the
    reference restricted conservatively to the run's cells. Series metric (``series``):
    the norm over the output times the run and the reference share. Norms are
    volume (or time) averages, in the units of the field: ``L1 = sum |e| dV / V``,
    ``L2 = sqrt(sum e^2 dV / V)``, ``Linf = max |e|``.
    """

    name: str = Field(description="name of the metric in campaign.nc (letters, digits, _ . -)")
    field: Literal[tuple(FIELD_ATTRS)] | None = Field(  # type: ignore[valid-type]
        None, description="a field of fields.nc; give field or series"
    )
    series: Literal[tuple(SERIES_ATTRS)] | None = Field(  # type: ignore[valid-type]
        None, description="a time series of fields.nc; give field or series"
    )
    norm: Literal["L1", "L2", "Linf"] = Field("L2", description="error norm")
    time: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] | None = Field(
        None, description="output time of a field metric (s); default the last; field only"
    )


class Campaign(_WithSet):
    """A whole campaign file."""

    description: str = Field("", description="free text saying what the study shows")
    case: str = Field(description="base case directory, relative to the campaign file")
    levels: Annotated[list[Cells], Field(min_length=1)] = Field(
        description="mesh.nx of each level, increasing (2D: mesh.ny scaled alike)"
    )
    seeds: Count = Field(description="number n of seeds of every (rule, level)")
    first_seed: Seed = Field(
        1, description="seeds are first_seed .. first_seed + n - 1 (raise it to add seeds later)"
    )
    set: Overrides = Field({}, description="case overrides applied to every run, dotted keys")
    threads: Any = Field(
        "auto",
        description='threads of each run: "auto" (more for the runs that dominate the work,'
        " within the usable cores) or the same number for every run; not part of a run's case",
    )
    rule: Annotated[list[ParcelRule], Field(min_length=1)] = Field(
        description="the parcel rules compared, see [[rule]]"
    )
    reference: Reference = Field(description="the reference runs, see [reference]")
    metric: Annotated[list[Metric], Field(min_length=1)] = Field(
        description="the error metrics, see [[metric]]"
    )


def seed_list(table: Campaign | Reference) -> range:
    """The seeds of a campaign or of its reference: ``first_seed .. first_seed + seeds - 1``
    (a range: nothing is expanded before ``MAX_RUNS`` is checked)."""
    return range(table.first_seed, table.first_seed + table.seeds)


MAX_RUNS = 100_000
"""Most runs a campaign may hold. Each run costs the driver a job record and a done-check
(0.9 kB per job, measured with tracemalloc over ``jobs_of``; a netCDF open per check), and
the disk a directory of at least 130 kB even for the tiniest run (``fields.nc``, ``run.json``
and ``checkpoint.npz`` of 16 cells and 3 outputs, measured), so 1e5 runs take 13 GB before
any data; ``campaign.nc`` holds 2 doubles per run and metric. At the few tenths of a second a
tiny run takes, 1e5 runs are already a day of CPU time."""


def run_count(campaign: Campaign) -> int:
    """Runs of the campaign: reference seeds plus seeds x levels of every rule."""
    levels = sum(len(rule.levels or campaign.levels) for rule in campaign.rule)
    return campaign.reference.seeds + campaign.seeds * levels


RULES = (
    "`levels` increase strictly; a rule's `levels` are some of them, increasing.",
    "Rule and metric names are unique, of letters, digits, `_`, `.` and `-`; so is"
    " `reference.name` (it names a directory: `..` or a slash is refused).",
    f"A campaign holds at most {MAX_RUNS} runs (reference seeds plus seeds x levels of every"
    " rule), and `campaign run` refuses to start runs whose outputs would not fit on the disk.",
    "`reference.nx` is an integer multiple of every level (exact conservative restriction).",
    "A metric gives exactly one of `field` and `series`; `time` is for fields only, and a"
    " numeric `time` must be one of the base case's output times.",
    "`exponent` is for rule `power` only (and required there), `order` for `target-order`"
    " and `adaptive`; `expected_order` for `power` only.",
    "An `adaptive` rule names one of the campaign's metrics in `metric`, takes exactly one of"
    " `order` and `error`, and needs `seeds` >= 2; its `pilot`, if given, names a"
    " non-adaptive rule that runs on all of its levels.",
    "`set` keys must not be `mesh.nx`, `mesh.ny` or `seed` (the campaign sets them).",
    "Every run the campaign implies (each rule at each level, and the reference) must be a"
    " valid case; a refusal names the campaign key that leads to it.",
)
"""The rules ``_check_consistency`` applies, in words (rendered in the reference)."""

_CAMPAIGN_KEYS = ("mesh.nx", "mesh.ny", "seed")


def load_campaign(path: str | os.PathLike) -> tuple[Campaign, Path]:
    """Read and validate a campaign file; returns the campaign and its base case directory.

    Raises ``ConfigError`` (one line: file, dotted key, what is allowed) on any refusal.
    """
    path = Path(path)
    if path.is_dir():
        path = path / CAMPAIGN_FILE
    if not path.is_file():
        raise ConfigError(path, "", f"{not_a_file(path)}; give a campaign file (TOML)")
    raw = read_toml(path)
    _check_set_tables(raw, path)
    campaign = validate_model(raw, path, Campaign)
    case_dir = (path.parent / campaign.case).resolve()
    try:
        _check_consistency(campaign, case_dir)
    except ConfigError as err:
        raise ConfigError(path, err.key, err.message) from None
    return campaign, case_dir


def _check_set_tables(raw: dict, path: Path) -> None:
    """Refuse a ``set`` that is not a table, in the words of ``SET_ALLOWED``."""
    places = [("set", raw.get("set", {}))]
    rules = raw.get("rule", [])
    if isinstance(rules, list):
        places += [
            (f"rule[{n}].set", r.get("set", {})) for n, r in enumerate(rules) if isinstance(r, dict)
        ]
    ref = raw.get("reference", {})
    if isinstance(ref, dict):
        places.append(("reference.set", ref.get("set", {})))
    for key, value in places:
        if not isinstance(value, dict):
            raise ConfigError(path, key, f"must be {SET_ALLOWED} (got {toml_value(value)})")


def run_overrides(
    campaign: Campaign,
    rule: ParcelRule,
    nx: int,
    seed: int,
    dim: int,
    nx_base: int,
    ny_base: int | None,
    n_per_source: float | None = None,
) -> list[str]:
    """The ``--set`` strings of one run: campaign ``set``, the rule, the level and the seed
    (for an adaptive rule, the parcels per source decided for the level: ``n_per_source``).

    In 2D ``mesh.ny`` is the base case's ``ny`` scaled by ``nx / nx_base`` (rounded; the
    consistency check refuses levels where it is not an integer).
    """
    own = rule.overrides() if n_per_source is None else rule.adaptive_overrides(n_per_source)
    pairs = [*campaign.set.items(), *own, ("mesh.nx", nx), ("seed", seed)]
    if dim == 2:
        pairs.append(("mesh.ny", ny_base * nx // nx_base))
    return [f"{key}={toml_value(value)}" for key, value in pairs]


def _check_consistency(campaign: Campaign, case_dir: Path) -> None:
    """Rules that involve several keys; raise ``ConfigError`` (without file) on the first."""
    threads = campaign.threads
    if threads != "auto" and not (type(threads) is int and 1 <= threads <= 2**31 - 1):
        raise ConfigError("", "threads", f"must be {THREADS_ALLOWED} (got {toml_value(threads)})")
    levels = campaign.levels
    if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
        raise ConfigError("", "levels", f"must increase strictly (got {toml_value(levels)})")
    runs = run_count(campaign)
    if runs > MAX_RUNS:
        key = "reference.seeds" if campaign.reference.seeds > MAX_RUNS // 2 else "seeds"
        raise ConfigError(
            "",
            key,
            f"the campaign would hold {runs:.3g} runs; at most {MAX_RUNS} are allowed (each "
            "run needs at least about 130 kB of disk and 1 kB of the driver's memory, so "
            f"{MAX_RUNS} runs take 13 GB before any data)",
        )
    if not NAME_PATTERN.fullmatch(campaign.reference.name):
        raise ConfigError(
            "",
            "reference.name",
            "must be letters, digits, _ . - starting with a letter or digit (it names the "
            f"directory DIR/reference/<name>) (got {toml_value(campaign.reference.name)})",
        )
    for table, items in (("rule", campaign.rule), ("metric", campaign.metric)):
        names = [item.name for item in items]
        for n, name in enumerate(names):
            if not NAME_PATTERN.fullmatch(name):
                raise ConfigError(
                    "",
                    f"{table}[{n}].name",
                    f"must be letters, digits, _ . - starting with a letter or digit "
                    f"(got {toml_value(name)})",
                )
            if name in names[:n]:
                raise ConfigError("", f"{table}[{n}].name", f"{name!r} is used twice; be unique")
    for n, rule in enumerate(campaign.rule):
        own = rule.levels or levels
        if any(nx not in levels for nx in own) or own != sorted(set(own)):
            raise ConfigError(
                "",
                f"rule[{n}].levels",
                f"must be some of the campaign levels {toml_value(levels)}, increasing "
                f"(got {toml_value(own)})",
            )
    ref = campaign.reference
    for nx in levels:
        if ref.nx % nx:
            raise ConfigError(
                "",
                "reference.nx",
                f"must be an integer multiple of every level for exact cell averaging "
                f"({ref.nx} / {nx} = {ref.nx / nx:.6g})",
            )
    rules = [(f"rule[{n}]", rule) for n, rule in enumerate(campaign.rule)]
    for key, rule in [*rules, ("reference", ref)]:
        if rule is not ref:
            _check_rule_kind(campaign, rule, key)
        if rule is ref or rule.rule != ADAPTIVE:
            check_rule_keys(rule, key, "rule")
    for key, table in (
        [("set", campaign.set)]
        + [(f"{k}.set", r.set) for k, r in rules]
        + [("reference.set", ref.set)]
    ):
        for name in table:
            if name in _CAMPAIGN_KEYS:
                raise ConfigError("", f"{key}.{_quoted(name)}", "set by the campaign; remove it")
    base = _load(case_dir, [f"{k}={toml_value(v)}" for k, v in campaign.set.items()], "case")
    dim, nx0, ny0 = base.mesh.dim, base.mesh.nx, base.mesh.ny
    if base.spray is None:
        raise ConfigError("", "case", f"{case_dir} has no [spray]: nothing for parcel rules")
    for nx in [*levels, ref.nx]:
        if dim == 2 and (ny0 * nx) % nx0:
            raise ConfigError(
                "", "levels", f"nx = {nx} scales mesh.ny = {ny0} to a non-integer in 2D"
            )
    for key, rule in [*rules, ("reference", ref)]:
        own = [ref.nx] if rule is ref else rule.levels or levels
        first = None
        if rule is not ref and rule.rule == ADAPTIVE:  # checked with its first level's parcels
            first = rule.first_parcels(base.parcels, own[0], dim)
        for nx in own:
            seeds = seed_list(ref if rule is ref else campaign)
            # seeds only enter the random streams; one seed stands for all
            sets = run_overrides(campaign, rule, nx, seeds[0], dim, nx0, ny0, first)
            _load(case_dir, sets, key)
    _check_metrics(campaign, base)


def _check_rule_kind(campaign: Campaign, rule: ParcelRule, key: str) -> None:
    """The keys only an adaptive rule takes (``metric``, ``error``; ``order`` or ``error``
    required) and ``expected_order``, for ``power`` only."""
    adaptive = rule.rule == ADAPTIVE
    for name in ("metric", "error", "pilot"):
        if getattr(rule, name) is not None and not adaptive:
            raise ConfigError("", f"{key}.{name}", f'only allowed when rule = "{ADAPTIVE}"')
    if rule.expected_order is not None and rule.rule != "power":
        raise ConfigError("", f"{key}.expected_order", 'only allowed when rule = "power"')
    if not adaptive:
        return
    if rule.exponent is not None:
        raise ConfigError("", f"{key}.exponent", 'only allowed when rule = "power"')
    if (rule.order is None) == (rule.error is None):
        raise ConfigError(
            "", f"{key}.order", "an adaptive rule takes exactly one of order and error"
        )
    names = [m.name for m in campaign.metric]
    if rule.metric not in names:
        got = "missing" if rule.metric is None else f"got {toml_value(rule.metric)}"
        raise ConfigError(
            "", f"{key}.metric", f"must name one of the metrics {toml_value(names)} ({got})"
        )
    if campaign.seeds < 2:
        raise ConfigError(
            "",
            "seeds",
            f"an adaptive rule measures a spread over seeds: needs >= 2 (got {campaign.seeds})",
        )
    if rule.pilot is not None:
        others = {r.name: r for r in campaign.rule if r.rule != ADAPTIVE}
        pilot = others.get(rule.pilot)
        own = rule.levels or campaign.levels
        runs_on = [] if pilot is None else pilot.levels or campaign.levels
        if pilot is None or not set(own) <= set(runs_on):
            got = "" if pilot is None else f", which runs on {toml_value(runs_on)}"
            raise ConfigError(
                "",
                f"{key}.pilot",
                f"must name a non-adaptive rule of the campaign ({toml_value(sorted(others))}) "
                f"that runs on all of this rule's levels {toml_value(own)} (got "
                f"{toml_value(rule.pilot)}{got})",
            )


def _check_metrics(campaign: Campaign, base: Any) -> None:
    end, interval = base.time.end, base.output_interval
    for n, metric in enumerate(campaign.metric):
        key = f"metric[{n}]"
        if (metric.field is None) == (metric.series is None):
            raise ConfigError("", key, "give exactly one of field and series")
        if metric.series is not None and "time" in metric.model_fields_set:
            raise ConfigError("", f"{key}.time", "only allowed with field")
        if metric.time is not None:
            k = round(metric.time / interval)
            if not (0 <= k * interval <= end and math.isclose(k * interval, metric.time)):
                raise ConfigError(
                    "",
                    f"{key}.time",
                    f"must be an output time, a multiple of {interval:g} s up to "
                    f"{end:g} s (got {metric.time:g})",
                )


def _load(case_dir: Path, overrides: list[str], key: str) -> Any:
    """``load_case`` with a refusal re-worded to name the campaign key that caused it."""
    try:
        return load_case(case_dir, overrides)
    except ConfigError as err:
        where = f"{err.source}: {err.key}: " if err.key else f"{err.source}: "
        raise ConfigError("", key, f"gives a refused run ({where}{err.message})") from None


def _quoted(name: str) -> str:
    return toml_value(name) if "." in name else name
