"""The planner's models: cost fitted to run.json records, the spread model fitted to a campaign.

Synthetic pilots have known coefficients, so the fits can be checked against the truth; a real
run checks that ``run.json`` records the work it did.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import CASES

from spraysolver import cli
from spraysolver.campaign import cost

TRUE = np.array([2e-4, 4e-7, 3e-7])  # s per step, per cell-step, per parcel-step


def pilot(levels, ppc, noise, seed=0, cost_of=TRUE):
    """Timings of 1D runs at ``levels`` with ``ppc`` parcels per cell (steps = 3 nx), each
    with a multiplicative timing noise of relative size ``noise``."""
    rng = np.random.default_rng(seed)
    out = []
    for nx in levels:
        for n_ppc in ppc:
            steps = 3 * nx
            work = cost.Work(steps, steps * nx, steps * nx * n_ppc)
            seconds = float(work.vector() @ cost_of) * (1 + noise * rng.standard_normal())
            out.append(cost.Timing(work, seconds, startup_s=1.5))
    return out


def test_a_pilot_that_varies_cells_and_parcels_predicts_the_next_level():
    model = cost.fit(pilot([16, 32, 64, 128], [8, 64], noise=0.05))
    nx, n_ppc = 256, 128
    work = cost.Work(3 * nx, 3 * nx * nx, 3 * nx * nx * n_ppc)
    guess = model.predict(work)
    truth = float(work.vector() @ TRUE)
    # 8 runs with 5 % noise: the extrapolation to twice the finest level is good to about
    # 10 % (two standard errors); the fit must know it is determined and say how well
    assert guess.determined
    assert guess.seconds == pytest.approx(truth, rel=0.15)
    assert abs(guess.seconds / truth - 1) < 3 * guess.relative_error
    assert model.startup_s == 1.5  # the start-up is kept apart, not fitted as work


def test_a_pilot_of_tiny_runs_does_not_determine_the_parcel_cost():
    # per-step overhead of 10 ms dwarfs cells and parcels at these sizes (the parcels make
    # 0.2 % of the time): the fit cannot tell 0 s from the true cost per parcel-step
    overhead = np.array([1e-2, 4e-7, 3e-7])
    # (two parcel loadings, so the work itself spans every direction)
    for seed in range(5):
        model = cost.fit(pilot([16, 32], [8, 16], noise=0.05, cost_of=overhead, seed=seed))
        nx, n_ppc = 128, 4096  # a level where the parcels dominate: 4.6x the overhead
        guess = model.predict(cost.Work(3 * nx, 3 * nx * nx, 3 * nx * nx * n_ppc))
        assert guess.unmeasured < 1e-6  # the reason is the noise, not a missing direction
        assert not guess.determined


def test_a_single_fixed_per_cell_rule_cannot_separate_cells_from_parcels():
    model = cost.fit(pilot([16, 32, 64, 128], [64], noise=0.0))
    same = model.predict(cost.Work(3 * 256, 3 * 256**2, 3 * 256**2 * 64))
    other = model.predict(cost.Work(3 * 256, 3 * 256**2, 3 * 256**2 * 1024))
    assert same.determined  # along the pilot's own line the cost is known (noise floor only)
    assert same.unmeasured < 1e-6
    assert not other.determined  # ppc = 1024 is a direction the pilot never moved in
    assert other.unmeasured > cost.MAX_UNMEASURED


def test_an_empty_pilot_is_refused():
    with pytest.raises(ValueError, match="no completed run"):
        cost.fit([])


def test_run_json_records_the_work_of_a_real_run(tmp_path):
    out = tmp_path / "out"
    assert cli.main(["run", str(CASES / "relaxation-box"), "--out", str(out), "--quiet"]) == 0
    record = json.loads((out / "run.json").read_text())
    # a periodic box without evaporation keeps every parcel: the parcel work is exactly the
    # parcels times the steps, and the cell work the cells times the steps
    assert record["parcel_steps"] == record["steps"] * record["n_parcels"]
    assert record["cell_steps"] == record["steps"] * 8  # nx = 8 cells
    assert 0 < record["startup_s"] < record["wall_time_s"]
    timing = cost.read_timing(out / "run.json")
    assert timing.seconds == pytest.approx(record["wall_time_s"] - record["startup_s"])
