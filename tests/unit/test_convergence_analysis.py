"""``postprocess/convergence.py`` on synthetic campaigns whose true orders are known.

The synthetic error of seed ``s`` at cell size ``dx`` is ``E = C dx^p (1 + 0.2 z_s)`` (or
the two-part model of DESIGN.md section 1), ``z_s`` standard normal: multiplicative noise
like the parcel noise of a real campaign, with no solver run, so these tests take about a
second and check the statistics themselves.
"""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from spraysolver.analysis import convergence as conv

ANALYSIS = {
    "spraysolver",
    "spraysolver.analysis",
    "spraysolver.analysis.cf",
    "spraysolver.analysis.convergence",
}

NX = np.array([16, 32, 64, 128, 256])
DX = 1.0 / NX


@pytest.mark.parametrize("order", [0.5, 1.0, 2.0])
def test_observed_order_and_bootstrap_coverage(order):
    rng = np.random.default_rng(7)
    trials, seeds, covered, orders = 200, 8, 0, []
    for _ in range(trials):
        errors = 0.3 * DX[:, None] ** order * (1 + 0.2 * rng.standard_normal((len(NX), seeds)))
        low, high = conv.bootstrap_order(DX, errors, 1000, rng)
        orders.append(conv.observed_order(DX, errors.mean(axis=1)))
        covered += low <= order <= high
    # the slope is unbiased: its spread per trial is ~0.027 (20 % noise / sqrt(8) seeds over
    # a factor 16 in dx), so the mean of 200 trials is within 0.002 (1 sd); 0.01 is 5 sd
    assert abs(np.mean(orders) - order) < 0.01
    # nominal 95 %; the percentile bootstrap under-covers slightly with 8 seeds
    # (spread shrunk by sqrt(7/8)); binomial sd of 200 trials is 1.5 %: 0.88 is > 3 sd below
    assert 0.88 <= covered / trials <= 1.0


def test_error_model_fit_recovers_both_parts_exactly():
    A, B, q, b = 3.0, 0.02, 2.0, 1.0
    mse = A * DX ** (2 * q) + B * DX ** (1 + b)
    a, bb = conv.fit_error_model(DX, mse, q, b)
    # exact data: the weighted least squares solution is exact up to round-off
    assert a == pytest.approx(A, rel=1e-9) and bb == pytest.approx(B, rel=1e-9)
    # a part that is absent comes out zero (non-negative least squares), not negative
    a0, b0 = conv.fit_error_model(DX, B * DX ** (1 + b), q, b)
    assert a0 == pytest.approx(0.0, abs=1e-12) and b0 == pytest.approx(B, rel=1e-9)


def test_richardson_and_gci_on_a_known_expansion():
    h = np.array([1 / 16, 1 / 32, 1 / 64])
    p, f_ext, gci, note = conv.richardson(h, 1.0 + 0.3 * h**2)
    assert note == "" and p == pytest.approx(2.0, abs=1e-9) and f_ext == pytest.approx(1.0, 1e-12)
    f1, f2 = 1.0 + 0.3 * h[2] ** 2, 1.0 + 0.3 * h[1] ** 2
    assert gci == pytest.approx(1.25 * abs((f1 - f2) / f1) / (2.0**2 - 1), rel=1e-9)
    assert np.isnan(conv.richardson(h, np.array([1.0, 1.1, 1.0]))[0])
    assert "monotone" in conv.richardson(h, np.array([1.0, 1.1, 1.0]))[3]
    assert "ratio" in conv.richardson(np.array([1 / 16, 1 / 32, 1 / 96]), h)[3]


def synthetic_campaign(seeds: int = 12, noise: float = 0.1, rng_seed: int = 3) -> xr.Dataset:
    """A campaign.nc of three rules b = 0, 1, 3 whose errors follow DESIGN.md section 1:
    ``E^2 = A dx^4 + B dx^(1+b)``, with multiplicative noise per seed."""
    rng = np.random.default_rng(rng_seed)
    rules, b = ["b0", "b1", "b3"], np.array([0.0, 1.0, 3.0])
    A, B = 1.0, 0.1
    exact = np.sqrt(A * DX[None, :] ** 4 + B * DX[None, :] ** (1 + b[:, None]))
    errors = exact[:, :, None] * (1 + noise * rng.standard_normal((3, len(NX), seeds)))
    dims = ("rule", "nx", "seed")
    attrs = {"units": "1", "norm": "L2"}
    return xr.Dataset(
        {
            "E": (dims, errors, attrs),
            "E_bias": (dims[:2], np.sqrt(A) * np.broadcast_to(DX**2, (3, len(NX))), attrs),
            "E_cell_std": (dims[:2], np.sqrt(B * DX[None, :] ** (1 + b[:, None])), attrs),
            "E_functional": (dims, 1.0 + errors, {"units": "1"}),
            "exponent_b": (("rule",), b),
        },
        coords={"rule": rules, "nx": NX, "seed": np.arange(1, seeds + 1), "dx": ("nx", DX)},
        attrs={"title": "synthetic"},
    )


def test_analysis_recovers_the_design_orders():
    data = synthetic_campaign()
    out = conv.analyse(data, q=2.0, resamples=2000).sel(metric="E")
    np.testing.assert_allclose(out["theoretical_order"], [0.5, 1.0, 2.0])
    for rule, design in (("b0", 0.5), ("b1", 1.0)):
        r = out.sel(rule=rule)
        b = float(rule[1])
        # the known order of the synthetic data: the slope of its noise-free error; the
        # A dx^4 part lifts it above the design order by at most 0.05 (b = 1, coarse end)
        truth = conv.observed_order(DX, np.sqrt(DX**4 + 0.1 * DX ** (1 + b)))
        assert design <= truth < design + 0.05
        assert r["order_ci_low"] <= truth <= r["order_ci_high"], rule
        # 10 % noise over 12 seeds: slope sd ~ 0.1 / sqrt(12) / 1.4 ~ 0.02; 0.06 is 3 sd
        assert abs(r["observed_order"] - truth) < 0.06, rule
        # the fit finds the statistical part to within the noise (10 % / sqrt(12) ~ 3 % per
        # level, 10 % allowed)
        np.testing.assert_allclose(r["statistical_part"], np.sqrt(0.1 * DX ** (1 + b)), rtol=0.1)
    b3 = out.sel(rule="b3")
    # b = 3: both parts are order 2; the slope is 2 and the fit's parts add to E^2 = 1.1 dx^4
    assert abs(b3["observed_order"] - 2.0) < 0.06
    total = b3["deterministic_part"] ** 2 + b3["statistical_part"] ** 2
    np.testing.assert_allclose(total, 1.1 * DX**4, rtol=0.1)
    assert (out["n_seeds"] == 12).all()
    # L2: the ensemble-mean noise (cell_std^2 / 12 seeds) comes off the squared bias exactly
    np.testing.assert_allclose(b3["bias_debiased"], np.sqrt(1.0 - 0.1 / 12) * DX**2, rtol=1e-12)


def test_report_writes_table_netcdf_csv_and_plots(tmp_path, capsys):
    synthetic_campaign().to_netcdf(tmp_path / "campaign.nc")
    assert conv.main([str(tmp_path), "--bootstrap", "200"]) == 0
    printed = capsys.readouterr().out
    assert "order" in printed and "b3" in printed
    with open(tmp_path / "convergence.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * len(NX)
    assert {r["rule"] for r in rows} == {"b0", "b1", "b3"} and float(rows[0]["dx_m"]) == 1 / 16
    assert (tmp_path / "convergence_E.png").stat().st_size > 0
    with xr.open_dataset(tmp_path / "convergence.nc") as ds:
        assert ds["observed_order"].dims == ("metric", "rule")


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert conv.main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "campaign.nc: missing" in err
    (tmp_path / "campaign.nc").write_text("not netcdf")
    assert conv.main([str(tmp_path)]) == 2
    assert "cannot be read" in capsys.readouterr().err


def test_analysis_does_not_import_the_solver():
    code = (
        "import sys, spraysolver.analysis.convergence\n"
        "loaded = {k for k in sys.modules if k.startswith('spraysolver')}\n"
        f"assert loaded == {ANALYSIS!r} and 'numba' not in sys.modules, loaded\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_spread_order_and_its_bootstrap_interval_cover_the_truth():
    # per-seed deviations of a known spread sigma(dx) = 0.2 dx^0.75: for L2 metrics
    # cell_std^2 = sum_s D_s^2 / (n - 1); D_s^2 ~ sigma^2 chi^2-like scatter per seed
    rng = np.random.default_rng(11)
    data = synthetic_campaign(seeds=8)
    trials, covered, orders = 100, 0, []
    for _ in range(trials):
        sigma = 0.2 * DX**0.75
        # D_s = sigma * |z| sqrt(K / chi2 scaling): each seed's deviation norm averages K = 6
        # independent cells, so D_s^2 / sigma^2 ~ chi2(6) / 6 * (n - 1) / n
        d = sigma[None, :, None] * np.sqrt(rng.chisquare(6, (3, len(NX), 8)) / 6 * 7 / 8)
        data["E_deviation"] = (("rule", "nx", "seed"), d)
        data["E_cell_std"] = (("rule", "nx"), np.sqrt(np.sum(d**2, axis=2) / 7), {"norm": "L2"})
        out = conv.analyse(data, resamples=400, seed=int(rng.integers(1 << 30))).sel(metric="E")
        r = out.sel(rule="b1")
        orders.append(float(r["spread_order"]))
        covered += float(r["spread_ci_low"]) <= 0.75 <= float(r["spread_ci_high"])
    # chi2(6)/6 over 8 seeds: sigma^2 scatters by sqrt(2/48) = 20 %, sigma by 10 % per level,
    # so the slope over a factor 16 in dx has sd ~0.05; the mean of 100 trials is within 0.005
    # (1 sd), 0.02 is 4 sd
    assert abs(np.mean(orders) - 0.75) < 0.02
    # nominal 95 %; the percentile bootstrap under-covers somewhat with 8 seeds; binomial sd of
    # 100 trials is 2.2 %: 0.85 is more than 3 sd below the nominal level
    assert covered / trials >= 0.85
