"""Campaigns: bad files refused, resuming runs nothing twice, executor independence, failures.

Every campaign here is a tiny study of ``cases/evaporating-cloud-1d`` (2 levels of 16 and
32 cells, 2 seeds, a reference at 64 cells, 1e-4 s simulated): a run takes a few hundredths
of a second once numba's cache is warm, so each campaign costs about a second, most of it
loading and validating cases.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from helpers import CASES, REPO

from spraysolver import cli
from spraysolver.campaign import metrics
from spraysolver.campaign.jobs import JobResult, jobs_of
from spraysolver.campaign.runner import run_campaign
from spraysolver.campaign.schema import load_campaign

CASE = CASES / "evaporating-cloud-1d"

CAMPAIGN = f"""\
description = "tiny test campaign"
case = "{CASE}"
levels = [16, 32]
seeds = 2
set = {{ "time.end" = 1e-4, "output.interval" = 5e-5 }}

[[rule]]
name = "b1"
rule = "power"
exponent = 1.0
n_ref = 64
nx_ref = 16

[[rule]]
name = "ppc"
rule = "fixed-per-cell"
n_ref = 64
nx_ref = 16

[reference]
nx = 64
rule = "power"
exponent = 1.0
n_ref = 128
nx_ref = 16
seeds = 2

[[metric]]
name = "Yv_L1"
field = "Y_vapor"
norm = "L1"

[[metric]]
name = "liquid_series"
series = "liquid_mass"
norm = "Linf"
"""

RUNS = 2 + 2 * 2 * 2
"""Reference seeds + rules x levels x seeds of CAMPAIGN."""


def write(tmp_path: Path, text: str = CAMPAIGN) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(text, encoding="utf-8")
    return path


def edit(*pairs: tuple[str, str]) -> str:
    text = CAMPAIGN
    for old, new in pairs:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    return text


def run(path: Path, out: Path, workers: int = 1, report=None) -> list[JobResult]:
    campaign, case_dir = load_campaign(path)
    return run_campaign(campaign, case_dir, out, path.read_text(), workers, report=report)


BAD = [
    (edit(("levels =", "levelz =")), "levelz", "unknown key"),
    (edit(("[16, 32]", "[32, 16]")), "levels", "increase"),
    (edit(("nx = 64", "nx = 48")), "reference.nx", "integer multiple"),
    (
        edit(('rule = "power"\nexponent = 1.0\nn_ref = 64', 'rule = "power"\nn_ref = 64')),
        "rule[0].exponent",
        "required",
    ),
    (edit(('field = "Y_vapor"', 'field = "Y_vap"')), "metric[0].field", '"Y_vapor"'),
    (
        edit(('field = "Y_vapor"', 'field = "Y_vapor"\nseries = "liquid_mass"')),
        "metric[0]",
        "exactly one",
    ),
    (edit(('"time.end" = 1e-4', '"mesh.nx" = 8')), 'set."mesh.nx"', "set by the campaign"),
    (edit(('"time.end" = 1e-4', '"time.end" = -1.0')), "case", "time.end"),
    (edit(("seeds = 2\nset", "seeds = 0\nset")), "seeds", ">= 1"),
    (edit(('norm = "L1"', 'norm = "L1"\ntime = 3e-5')), "metric[0].time", "output time"),
    (edit(('name = "ppc"', 'name = "b1"')), "rule[1].name", "twice"),
    (edit(('name = "ppc"', 'name = "a/b"')), "rule[1].name", "letters, digits"),
    (edit((f'case = "{CASE}"', 'case = "no-such-case"')), "case", "not a directory"),
    (
        edit(("n_ref = 64\nnx_ref = 16\n\n[[rule]]", "n_ref = 0\nnx_ref = 16\n\n[[rule]]")),
        "rule[0].n_ref",
        "> 0",
    ),
    ("levels = [16, \n", "levels", "not valid TOML"),
    (edit(('name = "ppc"', 'name = "ppc"\nlevels = [16, 64]')), "rule[1].levels", "some of"),
    (edit(('name = "ppc"', 'name = "ppc"\nlevels = [32, 16]')), "rule[1].levels", "increasing"),
    (
        edit(('set = { "time.end" = 1e-4, "output.interval" = 5e-5 }', "set = 3")),
        "set",
        "a table of case keys",
    ),
    (
        edit(
            (
                "n_ref = 128\nnx_ref = 16\nseeds = 2",
                'n_ref = 128\nnx_ref = 16\nseeds = 2\nset = { "coupling.deposition" = "cubic" }',
            )
        ),
        "reference",
        "coupling.deposition",
    ),
]


@pytest.mark.parametrize(("text", "key", "words"), BAD)
def test_bad_campaign_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, text, key, words):
    path = write(tmp_path, text)
    out = tmp_path / "out"
    status = cli.main(["campaign", "run", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1, err
    assert str(path) in err and f": {key}: " in err and words in err, err
    assert not out.exists()


def test_bad_worker_count_is_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main(["campaign", "run", str(write(tmp_path)), "--workers", "0"])
    assert stop.value.code == 2
    assert "--workers" in capsys.readouterr().err


def _stamps(out: Path) -> dict[str, int]:
    """fields.nc modification time (ns) of every run: changes exactly when a run reruns."""
    return {str(p.parent.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob("fields.nc")}


def test_interrupted_campaign_resumes_without_running_anything_twice(tmp_path):
    path, out = write(tmp_path), tmp_path / "out"

    class Killed(Exception):
        pass

    def kill_after_three(result, done, total, left):
        if done == 3:
            raise Killed

    with pytest.raises(Killed):
        run(path, out, report=kill_after_three)
    first = _stamps(out)
    assert len(first) == 3 and not (out / "campaign.nc").exists()
    # one finished run whose record was lost mid-write counts as not done, and reruns
    # (the runs start most expensive first: the two references, then a 32-cell run)
    label = next(label for label in sorted(first) if label.startswith("runs/"))
    victim = out / label
    record = json.loads((victim / "run.json").read_text())
    (victim / "run.json").write_text(json.dumps({**record, "status": "running"}))

    results = run(path, out)
    statuses = {r.label: r.status for r in results}
    assert sum(s == "skipped" for s in statuses.values()) == 2
    assert sum(s == "completed" for s in statuses.values()) == RUNS - 2
    assert statuses[label] == "completed"
    second = _stamps(out)
    for done, stamp in first.items():
        assert (second[done] == stamp) == (done != label), done
    assert len(second) == RUNS
    # a third call finds everything done
    assert all(r.status == "skipped" for r in run(path, out))
    assert _stamps(out) == second


def test_changed_campaign_reruns_only_what_changed(tmp_path):
    out = tmp_path / "out"
    run(write(tmp_path), out)
    before = _stamps(out)
    changed = edit(
        (
            'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 64',
            'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 32',
        )
    )
    results = run(write(tmp_path, changed), out)
    rerun = {r.label for r in results if r.status == "completed"}
    assert rerun == {f"runs/ppc/nx{nx}/seed{s}" for nx in (16, 32) for s in (1, 2)}
    after = _stamps(out)
    assert all(after[k] == v for k, v in before.items() if not k.startswith("runs/ppc"))


def _data(path: Path) -> xr.Dataset:
    with xr.open_dataset(path) as ds:
        return ds.load()


def test_results_do_not_depend_on_the_executor(tmp_path):
    path = write(tmp_path)
    run(path, tmp_path / "one", workers=1)  # in this process
    run(path, tmp_path / "two", workers=2)  # a spawn process pool, runs finish in any order
    a, b = _data(tmp_path / "one" / "campaign.nc"), _data(tmp_path / "two" / "campaign.nc")
    xr.testing.assert_identical(a, b)  # bit for bit, attributes included
    assert np.isfinite(a["Yv_L1"]).all() and (a["Yv_L1"] > 0).all()


def test_campaign_nc_layout_and_metrics(tmp_path):
    path, out = write(tmp_path), tmp_path / "out"
    run(path, out)
    ds = _data(out / "campaign.nc")
    assert ds["Yv_L1"].dims == ("rule", "nx", "seed")
    assert list(ds["rule"].values) == ["b1", "ppc"] and list(ds["nx"].values) == [16, 32]
    assert ds["Yv_L1"].attrs["norm"] == "L1" and ds["dx"].attrs["units"] == "m"
    np.testing.assert_allclose(ds["dx"], 0.05 / np.array([16, 32]), rtol=1e-15)
    assert (ds["completed"] == 1).all() and ds.attrs["n_failed_runs"] == 0
    np.testing.assert_array_equal(ds["exponent_b"], [1.0, 0.0])
    # N = n_ref (nx / nx_ref)^(d + b): 64 * 2^2 for b = 1, 64 * 2 for b = 0 at nx = 32
    np.testing.assert_allclose(ds["n_parcels_target"], [[64, 256], [64, 128]])
    # recompute one error by hand from the files: L1 of run - restricted reference mean
    refs = [
        xr.open_dataset(out / "reference" / "reference" / "nx64" / f"seed{s}" / "fields.nc")
        for s in (1, 2)
    ]
    ref = np.mean([r["Y_vapor"].isel(time=-1).values for r in refs], axis=0)
    with xr.open_dataset(out / "runs" / "ppc" / "nx32" / "seed2" / "fields.nc") as r:
        mine = r["Y_vapor"].isel(time=-1).values
    coarse = ref.reshape(32, 2).mean(axis=1)
    expected = np.mean(np.abs(mine - coarse))
    assert ds["Yv_L1"].sel(rule="ppc", nx=32, seed=2).item() == pytest.approx(expected, 1e-14)
    for r in refs:
        r.close()
    # at nx = nx_ref both rules ask for the same parcels: same seed, same run, same error
    np.testing.assert_array_equal(
        ds["Yv_L1"].sel(rule="b1", nx=16), ds["Yv_L1"].sel(rule="ppc", nx=16)
    )


def test_a_campaign_of_runs_split_into_files_gathers_every_output(tmp_path):
    """One output per file (fields.nc, fields_000001.nc, fields_000002.nc in every run):
    the metrics, which read the last output and whole time series, are those of the runs
    in one file, bit for bit; reading fields.nc alone would give other numbers."""
    (tmp_path / "one").mkdir(), (tmp_path / "split").mkdir()
    run(write(tmp_path / "one"), tmp_path / "one" / "out")
    split = edit(
        ('"output.interval" = 5e-5 }', '"output.interval" = 5e-5, "output.records_per_file" = 1 }')
    )
    run(write(tmp_path / "split", split), tmp_path / "split" / "out")
    files = sorted(p.name for p in (tmp_path / "split" / "out").rglob("nx32/seed1/fields*.nc"))
    assert files == [
        "fields.nc",
        "fields.nc",
        "fields_000001.nc",
        "fields_000001.nc",
        "fields_000002.nc",
        "fields_000002.nc",
    ]
    a = _data(tmp_path / "one" / "out" / "campaign.nc")
    b = _data(tmp_path / "split" / "out" / "campaign.nc")
    for name in ("Yv_L1", "liquid_series", "completed", "n_parcels_target"):
        xr.testing.assert_equal(a[name], b[name])
    assert (b["completed"] == 1).all()


def test_failing_run_is_recorded_and_the_rest_completes(tmp_path, capsys):
    text = edit(
        (
            'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 64\nnx_ref = 16',
            'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 64\nnx_ref = 16\n'
            'set = { "time.max_steps" = 3 }',
        )
    )
    path, out = write(tmp_path, text), tmp_path / "out"
    status = cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"])
    captured = capsys.readouterr()
    assert status == 1
    assert "4 run(s) failed" in captured.err
    ds = _data(out / "campaign.nc")
    assert (ds["completed"].sel(rule="ppc") == 0).all()
    assert (ds["completed"].sel(rule="b1") == 1).all()
    assert np.isnan(ds["Yv_L1"].sel(rule="ppc")).all()
    assert np.isfinite(ds["Yv_L1"].sel(rule="b1")).all()
    failed = json.loads(ds.attrs["failed_runs"])
    assert len(failed) == 4 and all("max_steps" in why for why in failed.values())
    record = json.loads((out / "runs" / "ppc" / "nx16" / "seed1" / "run.json").read_text())
    assert record["status"] == "failed" and "max_steps" in record["reason"]
    assert captured.out.count("failed: reached time.max_steps") == 4  # one line per run


def assert_cf_1_8_integers_and_history(path, command: str) -> None:
    """No 64-bit integer variable or attribute (CF-1.8 has none; compliance-checker's
    cf:1.8 reports each as an error), and a ``history`` naming the command that wrote it."""
    with netCDF4.Dataset(path) as ds:
        assert f"spraysolver {command}" in ds.history
        wide = [n for n, v in ds.variables.items() if v.dtype in (np.int64, np.uint64)]
        for owner in (ds, *ds.variables.values()):
            for key in owner.ncattrs():
                value = owner.getncattr(key)
                if isinstance(value, np.ndarray | np.integer) and value.dtype.itemsize == 8:
                    wide += [f"{getattr(owner, 'name', '/')}:{key}"] * (value.dtype.kind in "iu")
        assert wide == [], wide
        assert ds["nx"].dtype == np.int32


def test_report_and_plan_from_a_campaign(tmp_path, capsys):
    path, out = write(tmp_path), tmp_path / "out"
    run(path, out)
    assert cli.main(["campaign", "report", str(out), "--half-width", "0.1"]) == 0
    text = capsys.readouterr().out
    assert "Yv_L1" in text and "order" in text
    for name in ("convergence.nc", "convergence.csv", "convergence_Yv_L1.png"):
        assert (out / name).stat().st_size > 0
    for name, command in (("campaign.nc", "campaign run"), ("convergence.nc", "campaign report")):
        assert_cf_1_8_integers_and_history(out / name, command)
    conv = _data(out / "convergence.nc")
    assert conv["theoretical_order"].sel(metric="Yv_L1").values.tolist() == [1.0, 0.5]
    plan = ["campaign", "plan", str(out), "--order", "1", "--levels", "16", "32", "64"]
    assert cli.main(plan) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.split() and line.split()[0].isdigit()]
    ppc = [float(r[3]) for r in rows]
    model = next(line for line in lines if "sigma^2 = C dx^alpha / ppc^gamma" in line)
    alpha = float(model.split("alpha = ")[1].split()[0].rstrip(","))
    gamma = float(model.split("gamma = ")[1].split()[0].rstrip(","))
    exponent = float(
        next(line for line in lines if "exponent =" in line).split("exponent = ")[1].split(",")[0]
    )
    # sigma^2 = C dx^alpha / ppc^gamma at sigma ∝ dx^p: ppc ∝ dx^((alpha - 2p) / gamma), so ppc
    # grows by 2^((2p - alpha) / gamma) per halving of dx and the rule's exponent is that
    # power (exactly by the model; the tolerances are the rounding of the 4 printed digits)
    b = (2 - alpha) / gamma
    assert np.allclose(np.array(ppc[1:]) / ppc[:-1], 2.0**b, rtol=3e-3)
    assert exponent == pytest.approx(b, abs=2e-3)
    # every planned level has a 95 % band around its planned spread
    for row in rows:
        low, high = (float(v) for v in row[2].split(".."))
        assert low < float(row[1]) < high


def test_report_of_a_directory_without_campaign_is_bad_input(tmp_path, capsys):
    assert cli.main(["campaign", "report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "campaign.nc: missing" in err


def test_jobs_layout(tmp_path):
    campaign, case_dir = load_campaign(write(tmp_path))
    jobs = jobs_of(campaign, case_dir, tmp_path)
    labels = [j.label for j in jobs]
    assert labels[:2] == ["reference/reference/nx64/seed1", "reference/reference/nx64/seed2"]
    assert "runs/ppc/nx32/seed2" in labels and len(jobs) == RUNS
    job = next(j for j in jobs if j.label == "runs/b1/nx32/seed2")
    assert {"mesh.nx=32", "seed=2", 'parcels.rule="power"', "parcels.exponent=1.0"} <= set(
        job.overrides
    )


def test_a_rule_on_some_levels_only(tmp_path, capsys):
    text = edit(
        ("levels = [16, 32]", "levels = [16, 32, 64]"),
        ('name = "ppc"', 'name = "ppc"\nlevels = [16, 32]'),
    )
    out = tmp_path / "out"
    results = run(write(tmp_path, text), out)
    assert len(results) == 2 + 3 * 2 + 2 * 2 and all(r.status == "completed" for r in results)
    ds = _data(out / "campaign.nc")
    np.testing.assert_array_equal(ds["planned"], [[1, 1, 1], [1, 1, 0]])
    assert np.isnan(ds["Yv_L1"].sel(rule="ppc", nx=64)).all()
    assert np.isfinite(ds["Yv_L1"].sel(rule="ppc", nx=32)).all() and ds.attrs["n_failed_runs"] == 0
    assert cli.main(["campaign", "report", str(out), "--half-width", "0.1"]) == 0
    conv = _data(out / "convergence.nc")
    assert np.isfinite(conv["observed_order"]).all()  # two levels are enough for a slope


def test_nested_and_dotted_set_tables_are_the_same(tmp_path):
    nested = edit(
        (
            'set = { "time.end" = 1e-4, "output.interval" = 5e-5 }',
            "set = { time = { end = 1e-4 }, output.interval = 5e-5 }",
        )
    )
    a, case_a = load_campaign(write(tmp_path))
    b, case_b = load_campaign(write(tmp_path, nested))
    assert jobs_of(a, case_a, tmp_path) == jobs_of(b, case_b, tmp_path)


def test_campaign_reference_is_generated_from_the_schema_and_its_example_is_valid(tmp_path):
    from spraysolver.campaign import docs

    committed = (REPO / "docs" / docs.DOC_NAME).read_text(encoding="utf-8")
    stale = "run python -m spraysolver.campaign.docs --path docs/campaign-reference.md"
    assert committed == docs.generate(), stale
    example = committed.split("```toml\n")[1].split("```")[0]
    assert 'case = "../evaporating-cloud-1d"' in example
    campaign, _ = load_campaign(
        write(tmp_path, example.replace("../evaporating-cloud-1d", str(CASE)))
    )
    assert len(campaign.rule) == 4 and campaign.levels == [16, 32, 64, 128, 256]


def test_restriction_is_exact_cell_averaging():
    fine = np.arange(12.0) ** 2
    # block means of 0, 1, 4 | 9, 16, 25 | ...; exact up to the rounding of a 3-term mean
    expected = [5 / 3, 50 / 3, 149 / 3, 302 / 3]
    np.testing.assert_allclose(metrics.restrict(fine, 3), expected, rtol=1e-15)
    two_d = np.arange(24.0).reshape(4, 6)
    coarse = metrics.restrict(two_d, 2)
    assert coarse.shape == (2, 3) and coarse[0, 0] == (0 + 1 + 6 + 7) / 4
    # the mean (the conserved quantity) is unchanged by restriction
    assert math.isclose(coarse.mean(), two_d.mean(), rel_tol=1e-15)
    with pytest.raises(ValueError, match="integer ratio"):
        metrics.ratio(48, 32)


SHIPPED_CAMPAIGNS = sorted((CASE.parent / "campaigns").rglob("*.toml"))


@pytest.mark.parametrize(
    "path", SHIPPED_CAMPAIGNS, ids=[str(p.relative_to(CASE.parent)) for p in SHIPPED_CAMPAIGNS]
)
def test_shipped_campaign_loads_and_every_run_it_implies_is_valid(path, tmp_path):
    # load_campaign validates every case the campaign implies (each rule at each level and
    # the reference), so a shipped study cannot fail halfway on a refused case
    campaign, case_dir = load_campaign(path)
    assert jobs_of(campaign, case_dir, tmp_path)


ADAPTIVE = edit(
    ("levels = [16, 32]", "levels = [16, 32, 64]"),
    ("nx = 64\n", "nx = 128\n"),
    (
        'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 64\nnx_ref = 16',
        'name = "adapt"\nrule = "adaptive"\norder = 1.0\nmetric = "Yv_L1"\nn_ref = 64\nnx_ref = 16',
    ),
)
"""CAMPAIGN on three levels with its second rule adaptive, steering the spread of Yv_L1."""


def _spread_of(out: Path, nx: int, rule: str = "adapt") -> float:
    """The L1 norm of the per-cell std over the two seeds of a rule's level, read from the
    runs' files (an independent reading of what the adaptive rule measures)."""
    fields = []
    for seed in (1, 2):
        with xr.open_dataset(out / "runs" / rule / f"nx{nx}" / f"seed{seed}" / "fields.nc") as ds:
            fields.append(ds["Y_vapor"].isel(time=-1).values)
    return float(np.mean(np.std(fields, axis=0, ddof=1)))


def test_an_adaptive_rule_decides_each_level_from_the_spread_before(tmp_path, capsys):
    path, out = write(tmp_path, ADAPTIVE), tmp_path / "out"
    assert cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    ds = _data(out / "campaign.nc")
    n = ds["n_parcels_target"].sel(rule="adapt").values
    ppc = n / np.array([16, 32, 64])
    # the first level: n_ref at nx_ref; the second: alpha = 1 assumed, so b = 2p - 1 = 1 and
    # the parcels per cell double (exact but for the printing of n_ref to 17 digits)
    assert n[0] == pytest.approx(64, rel=1e-12) and ppc[1] == pytest.approx(2 * ppc[0], rel=1e-12)
    # the third: alpha fitted through the two measured levels, sigma^2 ppc = C dx^alpha, and
    # the spread aimed at the line sigma_1 (dx/dx_1) steered by the miss of level 2
    s16, s32 = _spread_of(out, 16), _spread_of(out, 32)
    alpha = np.log((s32**2 * ppc[1]) / (s16**2 * ppc[0])) / np.log(0.5)
    x = np.log([1 / 16, 1 / 32, 1 / 64])
    c = (x - x.mean()) / np.sum((x - x.mean()) ** 2)
    miss = np.log(s32 / (s16 / 2))
    target = s16 / 4 * np.exp(-c[1] * miss / c[2])
    expected = s32**2 * ppc[1] * 0.5**alpha / target**2
    # the spreads are read back from netCDF in double precision: the same numbers
    assert ppc[2] == pytest.approx(expected, rel=1e-9)
    assert printed.count("adaptive rule adapt:") == 3  # the plan and two decisions
    # the progress counts the adaptive levels from the start, though they are not decided yet
    assert printed.startswith("campaign: 14 runs\n") and "[14/14]" in printed
    assert f"alpha = {alpha:.3g} (fitted" in printed
    assert ds["expected_order"].sel(rule="adapt") == 1.0
    assert np.isnan(ds["expected_order"].sel(rule="b1"))
    # resumed: the same decisions from the same files, nothing run again
    assert cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"]) == 0
    assert "(0 run, 14 done before, 0 failed)" in capsys.readouterr().out
    # a lost level is run again with the same parcels, on a pool this time
    import shutil

    shutil.rmtree(out / "runs" / "adapt" / "nx64")
    assert cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "2"]) == 0
    assert "(2 run, 12 done before, 0 failed)" in capsys.readouterr().out
    again = _data(out / "campaign.nc")
    np.testing.assert_array_equal(again["n_parcels_target"], ds["n_parcels_target"])
    np.testing.assert_array_equal(again["Yv_L1"], ds["Yv_L1"])
    assert cli.main(["campaign", "report", str(out)]) == 0
    assert "theory from adaptive rule: its target order" in capsys.readouterr().out


def test_an_adaptive_rule_with_a_pilot_predicts_each_level_from_the_pilots_step(tmp_path, capsys):
    text = ADAPTIVE.replace('metric = "Yv_L1"\n', 'metric = "Yv_L1"\npilot = "b1"\n')
    path, out = write(tmp_path, text), tmp_path / "out"
    assert cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    ds = _data(out / "campaign.nc")
    ppc = ds["n_parcels_target"].sel(rule="adapt").values / np.array([16, 32, 64])
    pilot = ds["n_parcels_target"].sel(rule="b1").values / np.array([16, 32, 64])
    s = {nx: _spread_of(out, nx) for nx in (16, 32)}
    p = {nx: _spread_of(out, nx, "b1") for nx in (16, 32, 64)}

    def law(a: int, b: int) -> float:  # the pilot's step: sigma^2 ppc from nx = a to b
        i, j = [16, 32, 64].index(a), [16, 32, 64].index(b)
        return (p[b] / p[a]) ** 2 * pilot[j] / pilot[i]

    # the second level: the target s16/2 on the line of order 1 (nothing to steer yet), the
    # parcels that put the own spread there if it changes as the pilot's did
    assert ppc[1] == pytest.approx(ppc[0] * law(16, 32) * 4, rel=1e-9)
    # the third: the target steered by the second level's miss, from the second level
    x = np.log([1 / 16, 1 / 32, 1 / 64])
    c = (x - x.mean()) / np.sum((x - x.mean()) ** 2)
    target = s[16] / 4 * np.exp(-c[1] * np.log(s[32] / (s[16] / 2)) / c[2])
    assert ppc[2] == pytest.approx(ppc[1] * law(32, 64) * (s[32] / target) ** 2, rel=1e-9)
    alpha = np.log(law(32, 64)) / np.log(0.5)
    assert f"alpha = {alpha:.3g} (the pilot's step b1 at nx = 32 -> 64)" in printed
    # resumed: the same decisions from the same files
    assert cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "2"]) == 0
    assert "(0 run, 14 done before, 0 failed)" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (('metric = "Yv_L1"', 'metric = "Yv_L1"\npilot = "nope"'), "rule[1].pilot", '["b1"]'),
        (('metric = "Yv_L1"', 'metric = "Yv_L1"\npilot = "adapt"'), "rule[1].pilot", "non-"),
        (
            ('metric = "Yv_L1"', 'metric = "Yv_L1"\npilot = "b1"'),
            "rule[1].pilot",
            "which runs on [16, 32]",
        ),
        (('metric = "Yv_L1"', 'metric = "Yv_L1"'), "rule[0].pilot", "adaptive"),
        (('metric = "Yv_L1"', 'metric = "nope"'), "rule[1].metric", "one of the metrics"),
        (("order = 1.0\n", ""), "rule[1].order", "exactly one of order and error"),
        (("order = 1.0\n", "order = 1.0\nerror = 1e-3\n"), "rule[1].order", "exactly one"),
        (("order = 1.0\n", "order = 1.0\nexponent = 1.0\n"), "rule[1].exponent", "power"),
        (("seeds = 2\nset", "seeds = 1\nset"), "seeds", ">= 2"),
    ],
)
def test_bad_adaptive_rules_are_one_line(tmp_path, capsys, change, key, words):
    text = ADAPTIVE.replace(*change)
    if "which runs on" in words:  # the pilot leaves out the adaptive rule's finest level
        text = text.replace(
            "exponent = 1.0\nn_ref = 64", "exponent = 1.0\nlevels = [16, 32]\nn_ref = 64"
        )
    if key == "rule[0].pilot":  # a pilot key on a rule that is not adaptive
        text = text.replace(
            "exponent = 1.0\nn_ref = 64", 'exponent = 1.0\npilot = "b1"\nn_ref = 64'
        )
    path = write(tmp_path, text)
    assert cli.main(["campaign", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f": {key}: " in err and words in err, err
    assert not (tmp_path / "o").exists()


def test_an_adaptive_rule_stops_on_a_spread_the_seeds_do_not_change(tmp_path, capsys):
    # a monodisperse point nozzle with no cone samples nothing: every seed gives the same
    # fields to round-off, and a rule steering that spread would choose its parcels from
    # round-off (it once asked for 2357 parcels per cell); it must stop and say why
    case = (CASES / "comoving-spray-1d" / "case.toml").read_text(encoding="utf-8")
    start = case.index("size = {")
    case = (
        case[:start]
        + 'size = { type = "monodisperse", d = 8.0e-6 }'
        + case[case.index("\n", start) :]
    )
    (tmp_path / "case").mkdir()
    (tmp_path / "case" / "case.toml").write_text(case, encoding="utf-8")
    text = CAMPAIGN.replace(f'case = "{CASE}"', f'case = "{tmp_path / "case"}"')
    text = text.replace("levels = [16, 32]", "levels = [16, 32, 64]").replace(
        "nx = 64\n", "nx = 128\n"
    )
    text = text.replace(
        'name = "ppc"\nrule = "fixed-per-cell"\nn_ref = 64\nnx_ref = 16',
        'name = "adapt"\nrule = "adaptive"\norder = 1.0\nmetric = "Yv_L1"\nn_ref = 64\nnx_ref = 16',
    )
    path, out = write(tmp_path, text), tmp_path / "out"
    cli.main(["campaign", "run", str(path), "--out", str(out), "--workers", "1"])
    printed = capsys.readouterr().out
    assert "round-off against its mean" in printed and "nx = 16" in printed
    ds = _data(out / "campaign.nc")
    # the level after the stop was never decided nor run
    assert np.isnan(ds["n_parcels_target"].sel(rule="adapt", nx=32))
    assert not (out / "runs" / "adapt" / "nx32").exists()
