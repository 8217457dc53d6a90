"""``spraysolver bench campaign``: a small fixed campaign run end to end by the scheduler.

The campaign (``bench_cases/campaign-1d``, 17 runs of the evaporating cloud whose costs
differ by a factor of about 300) is run twice into temporary directories:

1. every run alone, one after the other, in this process on one thread (the numba cache is
   loaded by an untimed warm-up run first): the sum of their wall times is the campaign's
   single-thread work ``total``, the largest is ``longest``;
2. ``campaign run`` as a user runs it, with the default workers (the usable cores) and
   ``threads = "auto"``: its wall time end to end (estimating the runs, starting the worker
   processes, the runs, gathering ``campaign.nc``) is the value.

The target bound is ``1.15 * max(total / cores, longest)``; ``meets_target`` says whether
the wall time is within it. ``same_results`` checks that both passes wrote the same
``campaign.nc`` (the schedule never changes a result).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from spraysolver.bench.common import BENCH_CASES, BenchmarkError, Result

CAMPAIGN = BENCH_CASES / "campaign-1d" / "campaign.toml"
BOUND_FACTOR = 1.15
"""Target: a campaign's wall time is at most this times max(total / cores, longest run)."""


def _run(campaign_file: Path, out: Path, workers: int, threads: int | str) -> tuple[float, list]:
    """Wall seconds of ``run_campaign`` into ``out``, and its results."""
    from spraysolver.campaign.runner import run_campaign
    from spraysolver.campaign.schema import load_campaign

    campaign, case_dir = load_campaign(campaign_file)
    text = campaign_file.read_text(encoding="utf-8")
    start = time.perf_counter()
    results = run_campaign(campaign, case_dir, out, text, workers, threads=threads)
    wall = time.perf_counter() - start
    failed = [r for r in results if r.status != "completed"]
    if failed:
        raise BenchmarkError(f"{failed[0].label} {failed[0].status}: {failed[0].reason}")
    return wall, results


def campaign_workload(
    campaign_file: Path = CAMPAIGN, workers: int | None = None
) -> Iterator[Result]:
    """The scheduled campaign's wall time against its runs' single-thread times."""
    from spraysolver.campaign.jobs import CAMPAIGN_NC, jobs_of
    from spraysolver.campaign.runner import default_workers, run_job
    from spraysolver.campaign.schema import load_campaign
    from spraysolver.threads import usable_cores

    campaign_file = Path(campaign_file)
    cores, workers = usable_cores(), workers or default_workers()
    with tempfile.TemporaryDirectory(prefix="spraysolver-bench-") as tmp:
        campaign, case_dir = load_campaign(campaign_file)
        warmup = jobs_of(campaign, case_dir, Path(tmp) / "warmup")[-1]
        run_job(warmup, 1)
        _, serial = _run(campaign_file, Path(tmp) / "serial", 1, 1)
        wall, _ = _run(campaign_file, Path(tmp) / "scheduled", workers, "auto")
        same = (Path(tmp) / "serial" / CAMPAIGN_NC).read_bytes() == (
            Path(tmp) / "scheduled" / CAMPAIGN_NC
        ).read_bytes()
    times = [r.wall_time_s for r in serial]
    total, longest = sum(times), max(times)
    bound = BOUND_FACTOR * max(total / cores, longest)
    record = {
        "workload": "campaign",
        "value": wall,
        "unit": "s",
        "campaign": campaign_file.parent.name,
        "nx": max(campaign.levels),
        "ny": 1,
        "runs": len(times),
        "workers": workers,
        "cores": cores,
        "threads_per_run": "auto",
        "single_thread_total_s": total,
        "longest_run_s": longest,
        "bound_s": bound,
        "ratio_to_bound": wall / bound,
        "same_results": same,
        "target_value": bound,
        "meets_target": wall <= bound,
    }
    met = "met" if record["meets_target"] else "not met"
    text = (
        f"campaign {record['campaign']} ({len(times)} runs, {workers} workers, {cores} cores): "
        f"{wall:.2f} s end to end; single-thread runs {total:.2f} s in all, longest "
        f"{longest:.2f} s; bound {BOUND_FACTOR} x max(total / cores, longest) = {bound:.2f} s:"
        f" {met}; campaign.nc {'identical' if same else 'DIFFERS'} to the one-thread pass"
    )
    yield Result(record, text)
