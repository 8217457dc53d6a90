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


COVERAGE_BAND = (0.90, 0.98)
"""The band the 95 % intervals must cover in: 1000 replicates have a binomial sd of 0.7 %,
so a true coverage of 0.95 lies 7 sd inside either end; the band is the one a campaign's
users are promised (0.93-0.97 measured on these replicates)."""


@pytest.mark.parametrize("seeds", [4, 8, 16])
@pytest.mark.parametrize("order", [0.5, 2.0])
def test_order_interval_covers_the_true_order(order, seeds):
    # E = C dx^p (1 + 0.3 z): 30 % multiplicative noise per seed, like a coarse level's
    rng = np.random.default_rng(7 + seeds)
    trials, covered, level_covered, orders = 1000, 0, 0, []
    exact = 0.3 * DX**order
    for _ in range(trials):
        errors = exact[:, None] * (1 + 0.3 * rng.standard_normal((len(NX), seeds)))
        interval = conv.order_interval(DX, errors)
        low, high = interval.bounds()
        orders.append(interval.order)
        covered += low <= order <= high
        low, high = conv.level_interval(errors[2])
        level_covered += low <= exact[2] <= high
    # log(mean) is nearly unbiased: the slope's sd per trial is <= 0.1 (4 seeds), so the
    # mean of 1000 trials is within 0.003 (1 sd); 0.015 is 5 sd
    assert abs(np.mean(orders) - order) < 0.015
    assert COVERAGE_BAND[0] <= covered / trials <= COVERAGE_BAND[1]
    assert COVERAGE_BAND[0] <= level_covered / trials <= COVERAGE_BAND[1]


def correlated_deviations(
    rng: np.random.Generator, sigma: np.ndarray, seeds: int, modes: int
) -> np.ndarray:
    """The L2 deviations from the ensemble mean of ``seeds`` fields per level whose noise
    sits in ``modes`` smooth random waves (plus a tenth of white noise) on 64 cells: few
    independent degrees of freedom per field, as in a 2D spread where most of the variance
    lies at scales of several cells. Per-cell std ``sigma`` per level."""
    x = np.arange(64) / 64
    out = np.empty((len(sigma), seeds))
    for k, s in enumerate(sigma):
        phases = rng.uniform(0, 2 * np.pi, modes)
        waves = np.cos(2 * np.pi * np.arange(1, modes + 1)[:, None] * x + phases[:, None])
        fields = rng.standard_normal((seeds, modes)) @ waves * np.sqrt(2 / modes) * 0.95
        fields = s * (fields + 0.3 * rng.standard_normal((seeds, 64)))
        d = fields - fields.mean(axis=0)
        out[k] = np.sqrt(np.mean(d**2, axis=1))
    return out


@pytest.mark.parametrize("seeds", [4, 8, 16])
@pytest.mark.parametrize("modes", [2, 6])
def test_spread_order_interval_covers_with_spatially_correlated_noise(modes, seeds):
    rng = np.random.default_rng(100 * modes + seeds)
    trials, covered = 600, 0  # binomial sd 0.9 %: the band's ends are 3.3 and 5.5 sd away
    sigma = 0.2 * DX**0.75
    for _ in range(trials):
        d = correlated_deviations(rng, sigma, seeds, modes)
        low, high = conv.order_interval(DX, d, "spread").bounds()
        covered += low <= 0.75 <= high
    assert COVERAGE_BAND[0] <= covered / trials <= COVERAGE_BAND[1]


def test_the_seeds_a_half_width_needs_give_that_half_width():
    rng = np.random.default_rng(5)

    def intervals(seeds: int, count: int) -> list:
        noise = 1 + 0.3 * rng.standard_normal((count, len(NX), seeds))
        return [conv.order_interval(DX, 0.3 * DX[:, None] * n) for n in noise]

    # the pilot: 8 seeds, with the standard error of its slope taken exact (the sd of 2000
    # replicated slopes) so that the test checks the scaling, not one pilot's luck
    pilot = intervals(8, 2000)
    exact = conv.OrderInterval(
        1.0, np.std([i.order for i in pilot]), np.median([i.dof for i in pilot])
    )
    target = exact.bounds()[1] - 1.0
    target /= 2  # half the pilot's half-width: about four times the seeds
    n = exact.seeds_for(target, 8)
    # se ~ 1/sqrt(n), and the t quantile falls with the degrees of freedom: 4x the seeds
    # halves se, a smaller t makes a few less than 32 enough
    assert 24 <= n <= 32
    # replicated with n seeds, the intervals' mean half-width meets the target: 300
    # replicates give it to ~1 %; 8 % allows the dof to differ from the scaled estimate
    widths = [(i.bounds()[1] - i.bounds()[0]) / 2 for i in intervals(n, 300)]
    assert np.mean(widths) == pytest.approx(target, rel=0.08)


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
    out = conv.analyse(data, q=2.0).sel(metric="E")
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
    assert conv.main([str(tmp_path), "--half-width", "0.05"]) == 0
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


def test_the_analysis_gives_the_spread_order_and_its_interval_from_the_deviations():
    # campaign.nc's M_deviation and M_cell_std of a known spread sigma(dx) = 0.2 dx^0.75
    rng = np.random.default_rng(11)
    data = synthetic_campaign(seeds=8)
    trials, covered, orders = 100, 0, []
    for _ in range(trials):
        d = np.stack([correlated_deviations(rng, 0.2 * DX**0.75, 8, 4) for _ in range(3)])
        data["E_deviation"] = (("rule", "nx", "seed"), d)
        data["E_cell_std"] = (("rule", "nx"), np.sqrt(np.sum(d**2, axis=2) / 7), {"norm": "L2"})
        r = conv.analyse(data).sel(metric="E", rule="b1")
        orders.append(float(r["spread_order"]))
        covered += float(r["spread_ci_low"]) <= 0.75 <= float(r["spread_ci_high"])
    # 4 waves over 8 seeds: sigma scatters by about 13 % per level, the slope over a factor
    # 16 in dx by about 0.07; the mean of 100 trials is within 0.007 (1 sd), 0.03 is 4 sd
    assert abs(np.mean(orders) - 0.75) < 0.03
    # binomial sd of 100 trials at 0.95 is 2.2 %: 0.88 is 3 sd below
    assert covered / trials >= 0.88


@pytest.mark.parametrize("seeds", [4, 8, 16])
def test_the_jackknife_variance_of_a_sample_variance_is_biased_by_the_corrected_factor(seeds):
    # the factor (n - 2) / (n - 1) of conv.STATISTICS["spread"]: normal samples, 20000
    # replicates; the jackknife variance of s^2 averages (n - 1) / (n - 2) x 2 sigma^4 / (n - 1)
    rng = np.random.default_rng(seeds)
    x = rng.standard_normal((20000, seeds))
    d = x - x.mean(axis=1, keepdims=True)
    squares = np.sum(d**2, axis=1, keepdims=True)
    left_out = (squares - seeds / (seeds - 1) * d**2) / (seeds - 2)
    jack = (seeds - 1) / seeds * np.sum((left_out - left_out.mean(axis=1, keepdims=True)) ** 2, 1)
    _, _, unbiased = conv.STATISTICS["spread"]
    # the jackknife variance of a variance scatters by ~150 % per replicate at 4 seeds:
    # 20000 replicates give its mean to ~1 %; 4 % is 4 sd
    assert np.mean(jack) * unbiased(seeds) == pytest.approx(2 / (seeds - 1), rel=0.04)
