"""The cost a campaign runner estimates before a run (``campaign.cost.case_work`` and the
default ``Estimator``) orders real runs as their measured wall times do.

Five tiny runs of ``cases/evaporating-cloud-1d`` (16 to 64 cells, 1e2 to 3e4 parcels, 1e-4
s simulated) are timed in this process after a warm-up run (numba's cache loaded), on one
thread and by this process's CPU time, not by the clock: the fast suite runs two pytest
workers on two cores, and while the other worker runs a threaded test the clock also counts
the time this process waits for a core (in one such run, a run estimated at more than twice
the work of another came out faster by the clock, 0.26 s against 0.31 s). On one thread a
run's CPU time is its wall time on a quiet machine. The noise left (caches and memory
shared with the other worker, clock frequency) is about 5 % for runs of a second
(``cost.TIMING_NOISE``) and larger for runs of a few hundredths of a second; so only pairs
whose estimates differ by more than a factor 2 must come out in the same order, a gap no
such noise closes (at least 5 of the 10 pairs do).
"""

from __future__ import annotations

import itertools
import math
import time

import pytest
from helpers import CASES

from spraysolver.campaign import cost
from spraysolver.case.load import load_case
from spraysolver.case.rules import outputs_of

CASE = CASES / "evaporating-cloud-1d"
COMMON = ["time.end=1e-4", "output.interval=5e-5", "output.checkpoint_every=0"]
RUNS = {
    "nx16-few": ["mesh.nx=16", "parcels.n_ref=8", "parcels.nx_ref=16"],
    "nx64-few": ["mesh.nx=64", "parcels.n_ref=8", "parcels.nx_ref=16"],
    "nx16-many": ["mesh.nx=16", "parcels.n_ref=2048", "parcels.nx_ref=16"],
    "nx32-many": ["mesh.nx=32", "parcels.n_ref=2048", "parcels.nx_ref=16"],
    "nx64-most": ["mesh.nx=64", "parcels.n_ref=2048", "parcels.nx_ref=16"],
}
FACTOR = 2.0
"""Estimated ratio above which the measured order must agree (see the module text)."""


def _measure(overrides: list[str], tmp_path) -> float:
    from spraysolver.run.driver import run_simulation
    from spraysolver.simulation import Simulation
    from spraysolver.threads import threads_for

    case = load_case(CASE, COMMON + overrides)
    with threads_for(1):  # CPU time is wall time only on one thread (see the module text)
        start = time.process_time()
        run_simulation(Simulation(case), tmp_path / "_".join(overrides).replace("=", ""))
        return time.process_time() - start


def test_estimates_order_real_runs_as_their_wall_times(tmp_path):
    estimate = cost.estimator([])
    _measure(RUNS["nx16-few"], tmp_path / "warmup")
    guess, spent = {}, {}
    for name, overrides in RUNS.items():
        guess[name] = estimate.seconds(cost.case_work(load_case(CASE, COMMON + overrides)))
        spent[name] = min(_measure(overrides, tmp_path / f"{name}-{k}") for k in range(2))
    compared = 0
    for a, b in itertools.permutations(RUNS, 2):
        if guess[a] > FACTOR * guess[b]:
            compared += 1
            assert spent[a] > spent[b], (a, b, guess, spent)
    assert compared >= 5, guess  # the check is not vacuous


def test_work_of_a_case_counts_steps_cells_and_parcels():
    case = load_case(CASE, COMMON + RUNS["nx32-many"])
    work = cost.case_work(case)
    # u + c of the initial gas (50 m/s + c at 1000 K) over dx = 0.05 m / 32 at CFL 0.5
    from spraysolver.case.build import build

    gas = build(case).gas
    shortened = outputs_of(case) - 1  # at most one shortened step per output interval
    steps = math.ceil(1e-4 * gas.max_signal_rate() / 0.5) + shortened
    assert work.steps == steps and 80 < steps < 100
    assert work.cell_steps == steps * 32
    assert work.parcel_steps == pytest.approx(steps * case.n_parcels_target())
    # a fixed step, and an injector's parcels counted as they are released
    fixed = cost.case_work(load_case(CASE, COMMON + ["time.dt=1e-6"]))
    assert fixed.steps == 100 + shortened
    assert cost._released_share(0.0, 1.0, 1.0) == pytest.approx(0.5)
    assert cost._released_share(0.5, 0.25, 1.0) == pytest.approx((0.125 + 0.25) / 1.0)
