"""``spraysolver bench campaign``: its record and its shipped campaign (``-m slow``: the
workload runs the 17-run campaign twice, about a minute). No speed is asserted."""

from __future__ import annotations

import json

import pytest
from helpers import CASES

from spraysolver import cli
from spraysolver.bench import campaign as bench_campaign
from spraysolver.bench.common import BENCH_CASES


def test_the_bench_campaign_runs_the_shipped_example_case():
    packaged = BENCH_CASES / "evaporating-cloud-1d" / "case.toml"
    assert packaged.read_bytes() == (CASES / "evaporating-cloud-1d" / "case.toml").read_bytes()
    assert bench_campaign.CAMPAIGN.is_file()


@pytest.mark.slow
def test_bench_campaign_record(capsys):
    assert cli.main(["bench", "campaign", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["workload"] == "campaign" and record["runs"] == 17
    assert record["same_results"] is True
    total, longest = record["single_thread_total_s"], record["longest_run_s"]
    assert 0 < longest < total
    assert record["bound_s"] == pytest.approx(1.15 * max(total / record["cores"], longest))
    assert record["meets_target"] == (record["value"] <= record["bound_s"])
