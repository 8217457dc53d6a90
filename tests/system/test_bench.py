"""``spraysolver bench``: registry, error handling, output format and a like-with-like check.

No test here asserts a speed: CI machines are slow and noisy. The workloads run at tiny
sizes through their keyword arguments. The one numerical check matters: the ratio numba /
numpy that ``bench gas`` reports only means something if both codes advance the same
initial state with the same scheme and time step, so their states after the same steps
must agree to round-off (the tolerance argument is in ``tests/unit/test_numpy_baseline.py``).
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from spraysolver import cli
from spraysolver.bench import workloads as bench
from spraysolver.spray.parcels import SORT_BYTES_PER_PARCEL, Parcels
from spraysolver.threads import usable_cores

TINY = {"sizes": ((32, 32),), "steps": 2, "baseline_steps": 2, "repeats": 1}
REQUIRED = {"workload", "value", "unit", "nx", "ny"}
GAS_KEYS = REQUIRED | {
    "baseline_value",
    "ratio",
    "steps",
    "baseline_steps",
    "warmup_s",
    "max_rel_diff",
    "split_update_primitives",
    "split_stage",
    "split_copy",
    "split_other",
    "cpu_model",
    "cpu_count",
    "numba_version",
}


@pytest.fixture
def tiny_gas(monkeypatch):
    monkeypatch.setitem(bench.WORKLOADS, "gas", functools.partial(bench.gas_workload, **TINY))


def test_registry_lists_gas_and_startup() -> None:
    assert {"gas", "parcels", "coupled", "startup"} <= set(bench.WORKLOADS)
    assert all(callable(function) for function in bench.WORKLOADS.values())


@pytest.mark.parametrize("argv", [["bench", "nope"], ["bench", "gas", "nope", "--json"]])
def test_unknown_workload_is_bad_input(argv, capsys) -> None:
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "", "nothing runs when a name is unknown"
    assert len(err.strip().splitlines()) == 1
    assert "'nope'" in err and "available: gas, gas-laminar, coupled, parcels, startup" in err


def test_gas_json_lines_one_per_thread_count(tiny_gas, capsys) -> None:
    assert bench.run_benchmarks(["gas"], as_json=True) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    records = [json.loads(line) for line in lines]
    assert [r["threads"] for r in records] == list(range(1, usable_cores() + 1))
    for r in records[1:]:  # speed-ups against the one-thread value of the same run
        assert r["speedup"] == pytest.approx(r["value"] / records[0]["value"])
        assert r["parallel_efficiency"] == pytest.approx(r["speedup"] / r["threads"])
    record = records[0]
    assert GAS_KEYS <= set(record)
    assert record["workload"] == "gas" and record["unit"] == "cell-updates/s"
    assert (record["nx"], record["ny"], record["steps"]) == (32, 32, 2)
    assert record["value"] > 0.0 and record["baseline_value"] > 0.0
    assert record["ratio"] == pytest.approx(record["value"] / record["baseline_value"])
    parts = ("update_primitives", "stage", "copy", "other")
    assert sum(record[f"split_{p}"] for p in parts) == pytest.approx(1.0)
    assert 0.0 < record["split_stage"] < 1.0


def test_gas_human_line(tiny_gas, capsys) -> None:
    assert bench.run_benchmarks(["gas"]) == 0
    line, *more = capsys.readouterr().out.strip().splitlines()
    assert line.startswith("gas 32x32: ") and "M cell-updates/s (numpy " in line
    assert "ratio" in line and line.endswith("; 1 thread")
    assert all("x one thread, efficiency" in other for other in more)


def test_gas_benchmark_compares_like_with_like() -> None:
    """The numba and numpy states after the same steps from the benchmark's state agree."""
    (result,) = bench.gas_workload(**TINY)
    assert result.record["max_rel_diff"] < 1e-11

    # ... and the agreement is not trivial: the state varies in every variable, gamma
    # varies through Y, and two steps change it well beyond the tolerance
    gas, U0, dt = bench.gas_case(32, 32)
    W = gas.interior(gas.update_primitives())
    assert np.all(W.std(axis=(1, 2)) > 1e-3 * np.abs(W).mean(axis=(1, 2)))
    gamma = gas.mixture.gamma(W[4])
    assert gamma.max() - gamma.min() > 0.1
    gas.advance(dt)
    gas.advance(dt)
    change = np.abs(gas.U - U0).max(axis=(1, 2)) / np.abs(U0).max(axis=(1, 2))
    assert np.all(change > 1e-6)


def test_time_split_leaves_the_solver_as_it_was() -> None:
    """The instrumented steps are the real ``advance`` and the wrappers are removed."""
    gas, U0, dt = bench.gas_case(16, 16)
    split = bench._time_split(gas, dt, 2)
    assert None not in split.values()
    instrumented = gas.U.copy()
    assert "update_primitives" not in vars(gas)
    np.copyto(gas.U, U0)
    gas.advance(dt)
    gas.advance(dt)
    np.testing.assert_array_equal(gas.U, instrumented)


def test_missing_baseline_is_reported_not_fatal(monkeypatch, capsys) -> None:
    monkeypatch.setattr(bench, "numpy_baseline", lambda: (None, "benchmarks/ not found"))
    monkeypatch.setitem(bench.WORKLOADS, "gas", functools.partial(bench.gas_workload, **TINY))
    assert bench.run_benchmarks(["gas"], as_json=True) == 0
    record = json.loads(capsys.readouterr().out.splitlines()[0])
    assert record["value"] > 0.0
    assert record["baseline_value"] is None and record["ratio"] is None
    assert record["baseline_unavailable"] == "benchmarks/ not found"
    assert bench.run_benchmarks(["gas"]) == 0
    assert "numpy baseline unavailable" in capsys.readouterr().out


def test_startup_without_the_case_is_reported_unavailable(tmp_path) -> None:
    (result,) = bench.startup_workload(case_dir=tmp_path / "absent")
    assert result.record["value"] is None and "unavailable" in result.record
    assert REQUIRED <= set(result.record)
    assert result.text.startswith("startup: unavailable")


def test_startup_run_failure_exits_1(tmp_path, monkeypatch, capsys) -> None:
    """A case that does not run makes the workload fail with the reason, exit status 1."""
    (tmp_path / "case.toml").write_text("[mesh]\ndim = 7\n")
    workload = functools.partial(bench.startup_workload, case_dir=tmp_path, repeats=1)
    monkeypatch.setitem(bench.WORKLOADS, "startup", workload)
    assert bench.run_benchmarks(["startup"]) == 1
    out, err = capsys.readouterr()
    assert out == ""
    assert "bench startup failed" in err and "exited 2" in err


def test_parcels_record_has_sizes_and_respects_the_memory_bound() -> None:
    (result,) = bench.parcels_workload(nx=16, ny=16, n_parcels=300, steps=1, repeats=1)
    record = result.record
    assert record["workload"] == "parcels" and record["unit"] == "parcel-steps/s"
    assert (record["n_parcels"], record["nx"], record["ny"]) == (300, 16, 16)
    assert record["bytes_state_per_parcel"] <= 120  # the bound on parcel state
    windows = record["bytes_windows_per_parcel"]
    assert record["bytes_per_parcel"] == pytest.approx(61 + SORT_BYTES_PER_PARCEL + windows)
    assert record["ns_per_parcel_step"] == pytest.approx(1e9 / record["value"])
    # the bytes a step must move: every parcel array read, all but count and status written
    p = Parcels()
    arrays = [p.x, p.y, p.u, p.v, p.d, p.T, p.count, p.status]
    moved = sum(a.itemsize for a in arrays) + sum(a.itemsize for a in arrays[:6])
    assert record["bytes_moved_per_parcel_step"] == moved
    bound = moved / (record["memory_bandwidth_GBps"] * 1e9) * 1e9
    assert record["bandwidth_bound_ns"] == pytest.approx(bound)
    assert record["times_bandwidth_bound"] == pytest.approx(record["ns_per_parcel_step"] / bound)
    assert 0.1 < record["memory_bandwidth_GBps"] < 1e4  # a copy is neither free nor stalled


def test_coupled_split_accounts_for_the_whole_step() -> None:
    (result,) = bench.coupled_workload(nx=24, ny=16, n_parcels=2000, steps=2)
    record = result.record
    assert REQUIRED <= set(record)
    assert (record["workload"], record["unit"]) == ("coupled", "parcel-steps/s")
    split = {k: v for k, v in record.items() if k.startswith("split_")}
    assert {"split_gas", "split_parcels", "split_boundaries", "split_other"} <= set(split)
    # the parts are timed inside the step: their fractions add up to the whole step, and
    # no part is negative ("other" is the remainder)
    assert sum(split.values()) == pytest.approx(1.0)
    assert min(split.values()) >= -1e-9
    assert record["ratio_to_parts"] == pytest.approx(
        record["step_s"] / (record["gas_alone_s"] + record["parcels_alone_s"])
    )
