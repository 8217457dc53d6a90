"""A campaign's runs and where they land: ``Job``, ``JobResult``, the list of runs, and
whether a run is done already.

Every run is a pure function of (base case, overrides, seed). Layout of ``DIR``::

    DIR/runs/<rule>/nx<NX>/seed<S>/{fields.nc, run.json}
    DIR/reference/<name>/nx<NX>/seed<S>/{fields.nc, run.json}
    DIR/campaign.nc

A run counts as done, and is not run again, when its ``run.json`` says ``completed``, its
``fields.nc`` opens and holds the very case the campaign asks for (its ``case_toml``
attribute equals the resolved case), and its files verify as ``run --resume`` verifies
them (``outdir.verify_completed``: the checkpoint's checksum and signature, the digests of
every record it counts), so a killed campaign resumes where it stopped, an edited campaign
file reruns exactly the runs it changed, and a damaged run is run again. Gathering uses
only runs that pass the same check (``unverified``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from spraysolver.campaign.schema import ADAPTIVE, Campaign, ParcelRule, run_overrides, seed_list
from spraysolver.case.errors import BadInput, toml_value
from spraysolver.case.load import load_case
from spraysolver.outdir import completed, verify_completed

CAMPAIGN_NC = "campaign.nc"


@dataclass(frozen=True)
class Job:
    """One run of a campaign: where it goes and the ``--set`` overrides that define it."""

    group: str
    """``runs`` or ``reference``."""
    rule: str
    nx: int
    seed: int
    case_dir: str
    overrides: tuple[str, ...]
    out_dir: str

    @property
    def label(self) -> str:
        """``runs/<rule>/nx<NX>/seed<S>``, the directory relative to the campaign output."""
        return f"{self.group}/{self.rule}/nx{self.nx}/seed{self.seed}"


@dataclass(frozen=True)
class JobResult:
    """What became of a run: ``completed``, ``skipped`` (done before), ``failed`` or
    ``interrupted`` (stopped by a signal; the campaign stops)."""

    label: str
    status: str
    reason: str = ""
    wall_time_s: float = 0.0
    signal: int = 0
    """For ``interrupted``: the signal that stopped the run."""
    seconds_left: float | None = None
    """The estimated wall time to the end of the runs under way when it finished (s)."""


Decided = dict[str, dict[int, float]]
"""Per adaptive rule, the parcels per source decided so far for each level
(``campaign.adaptive``)."""


def jobs_of(
    campaign: Campaign, case_dir: Path, out: Path, decided: Decided | None = None
) -> list[Job]:
    """Every run of the campaign, reference runs first (the metrics need them all); of an
    adaptive rule, the runs of the levels ``decided`` has parcels for."""
    base = load_case(case_dir, [f"{k}={toml_value(v)}" for k, v in campaign.set.items()])
    mesh = base.mesh
    ref = campaign.reference
    decided = decided or {}

    def make(group: str, rule: ParcelRule, nx: int, seed: int, n: float | None = None) -> Job:
        sets = run_overrides(campaign, rule, nx, seed, mesh.dim, mesh.nx, mesh.ny, n)
        where = out / group / rule.name / f"nx{nx}" / f"seed{seed}"
        return Job(group, rule.name, nx, seed, str(case_dir), tuple(sets), str(where))

    jobs = [make("reference", ref, ref.nx, s) for s in seed_list(ref)]
    for rule in campaign.rule:
        for nx in rule.levels or campaign.levels:
            if rule.rule != ADAPTIVE:
                jobs += [make("runs", rule, nx, s) for s in seed_list(campaign)]
            elif nx in decided.get(rule.name, {}):
                n = decided[rule.name][nx]
                jobs += [make("runs", rule, nx, s, n) for s in seed_list(campaign)]
    return jobs


def unverified(job: Job) -> str:
    """Why ``job``'s directory does not hold a completed, verified run of the case it asks
    for (``outdir.completed``, then ``outdir.verify_completed``), or ``""`` when it does."""
    out, case = Path(job.out_dir), load_case(job.case_dir, list(job.overrides))
    if not completed(out, case):
        return "not completed (run.json or fields.nc)"
    try:
        verify_completed(out, case)
    except BadInput as err:
        return f"fails verification: {str(err).removeprefix(f'{out}: ')}"
    return ""
