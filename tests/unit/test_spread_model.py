"""The spread model ``sigma^2 = C dx^alpha / ppc^gamma`` of ``campaign plan``: exact recovery,
what a pilot cannot determine, and prediction bands that cover."""

import numpy as np
import pytest

from spraysolver.campaign import spread

NX = np.array([16, 32, 64, 128])
DX = 0.05 / NX


def law(C, alpha, gamma, dx, ppc):
    return np.sqrt(C * dx**alpha / ppc**gamma)


def pilot(b_of_rules, n_ref=32.0, levels=NX):
    """The (dx, ppc) of rules whose parcels per cell grow like nx^b, from n_ref at 16 cells."""
    dx = np.concatenate([0.05 / levels for _ in b_of_rules])
    ppc = np.concatenate([n_ref * (levels / 16.0) ** b for b in b_of_rules])
    return dx, ppc


@pytest.mark.parametrize("alpha", [-0.3, 0.0, 0.5, 1.0])
@pytest.mark.parametrize("gamma", [0.8, 1.0, 1.7])
def test_two_rules_recover_alpha_gamma_and_c_exactly(alpha, gamma):
    dx, ppc = pilot([0.0, 1.0])  # fixed-per-cell and b = 1: they separate dx from ppc
    model = spread.fit(dx, ppc, law(2e-3, alpha, gamma, dx, ppc))
    # exact data: the log-linear least squares recovers all three to round-off
    assert model.alpha_fitted and model.gamma_fitted
    assert model.alpha == pytest.approx(alpha, abs=1e-10)
    assert model.gamma == pytest.approx(gamma, abs=1e-10)
    assert model.C == pytest.approx(2e-3, rel=1e-9)
    assert model.ppc(DX[2], model.sigma(DX[2], 50.0)) == pytest.approx(50.0, rel=1e-12)


def test_one_power_rule_sees_only_its_effective_alpha():
    # ppc ∝ dx^-b puts every level on one line, where sigma^2 ppc ∝ dx^(alpha - b (1 - gamma)):
    # gamma cannot be fitted, is assumed 1 and flagged, and alpha is the line's effective one
    alpha, gamma, b = 0.39, 1.19, 2.0
    dx, ppc = pilot([b])
    model = spread.fit(dx, ppc, law(2e-3, alpha, gamma, dx, ppc))
    assert not model.gamma_fitted and model.gamma == 1.0
    assert model.alpha == pytest.approx(alpha - b * (1 - gamma), abs=1e-10)
    # the effective law is exact along the rule's own line ...
    on_line = 32.0 * (256 / 16) ** b
    truth = law(2e-3, alpha, gamma, 0.05 / 256, on_line)
    assert model.sigma(0.05 / 256, on_line) == pytest.approx(truth, rel=1e-9)
    # ... and wrong off it: at a fixed mesh with 16x the parcels it is 16^((gamma - 1) / 2)
    # = 1.30x too high, which is why the plan warns
    off = model.sigma(0.05 / 256, 16 * on_line) / law(2e-3, alpha, gamma, 0.05 / 256, 16 * on_line)
    assert off == pytest.approx(16 ** ((gamma - 1) / 2), rel=1e-9)


def test_a_law_that_bends_is_fitted_on_the_finest_levels_only(monkeypatch):
    # alpha 0.1 from 16 to 64 cells, then 0.8 from 64 to 256 (the 1D injected spray's kind of
    # bend), two rules, exact data: the finest three cell sizes (64-256) hold one law, which
    # the fit recovers to round-off and extrapolates to 512 cells; a fit of all five levels
    # mixes the two slopes and predicts 512 cells too high
    nx = np.array([16, 32, 64, 128, 256])
    dx, ppc = pilot([0.0, 1.0], levels=nx)
    fine = dx <= 0.05 / 64
    sigma2 = np.where(fine, 3e-4 * dx**0.8, 3e-4 * (0.05 / 64) ** 0.7 * dx**0.1) / ppc
    model = spread.fit(dx, ppc, np.sqrt(sigma2))
    assert model.coarse_left_out == 2 and "2 coarser left out" in model.describe()
    assert model.alpha == pytest.approx(0.8, abs=1e-10)
    assert model.gamma == pytest.approx(1.0, abs=1e-10)
    truth = np.sqrt(3e-4 * (0.05 / 512) ** 0.8 / 64.0)
    assert model.sigma(0.05 / 512, 64.0) == pytest.approx(truth, rel=1e-9)
    monkeypatch.setattr(spread, "FINEST", 5)
    assert spread.fit(dx, ppc, np.sqrt(sigma2)).sigma(0.05 / 512, 64.0) > 1.2 * truth


def test_one_level_assumes_the_transient_alpha():
    model = spread.fit(DX[:1], np.array([8.0]), np.array([0.01]))
    assert not model.alpha_fitted and model.alpha == 1.0 and not model.gamma_fitted
    assert np.isnan(model.band(DX[1], 16.0)).all()  # no residual degree of freedom, no band
    with pytest.raises(ValueError, match="no measured spread"):
        spread.fit(DX, DX, np.full(4, np.nan))


def test_the_rule_dependence_of_a_gamma_one_fit_is_removed_by_the_pooled_fit():
    # the cone spray's pattern: a gamma = 1 fit per rule gives alpha rising with b by
    # (gamma - 1) per unit of b; one pooled fit of all rules gives a single alpha and gamma
    alpha, gamma = 0.39, 1.19
    rules = [0.0, 1.0, 2.0, 3.0]
    per_rule = []
    for b in rules:
        dx, ppc = pilot([b], levels=NX[:3])
        per_rule.append(spread.fit(dx, ppc, law(1e-3, alpha, gamma, dx, ppc)).alpha)
    assert np.diff(per_rule) == pytest.approx([gamma - 1] * 3, abs=1e-10)
    dx, ppc = pilot(rules, levels=NX[:3])
    pooled = spread.fit(dx, ppc, law(1e-3, alpha, gamma, dx, ppc))
    assert (pooled.alpha, pooled.gamma) == pytest.approx((alpha, gamma), abs=1e-10)


@pytest.mark.parametrize("noise", [0.05, 0.2])
def test_prediction_bands_of_the_next_level_cover(noise):
    # a pilot of three rules on 16-64 cells predicts the 128-cell spread of each rule. The
    # measured spreads carry log-normal seed noise (relative sd `noise`). Over 400 pilots the
    # 95 % bands must cover 90-98 % of the next-level spreads: the binomial sd of a coverage
    # over 1200 predictions (correlated by threes) is below 0.011, so 0.90 and 0.98 are more
    # than 2.5 sd from 0.95. Measured when the test was written: 0.9525 at both noise levels;
    # without the leverage term 0.825, with a normal quantile instead of t(6) 0.900
    rng = np.random.default_rng(20261222)
    alpha, gamma, C = 0.2, 1.2, 1e-3
    rules = [0.0, 1.0, 2.0]
    dx, ppc = pilot(rules, levels=NX[:3])
    truth = law(C, alpha, gamma, dx, ppc)
    next_ppc = 32.0 * (128 / 16.0) ** np.array(rules)
    inside = []
    for _ in range(400):
        model = spread.fit(dx, ppc, truth * np.exp(noise * rng.standard_normal(truth.size)))
        for n in next_ppc:
            measured = law(C, alpha, gamma, DX[3], n) * np.exp(noise * rng.standard_normal())
            low, high = model.band(DX[3], n)
            inside.append(low <= measured <= high)
    assert 0.90 <= np.mean(inside) <= 0.98


def test_the_same_runs_under_two_rules_count_once():
    # an adaptive rule's first level is often a pilot rule's first level (same parcels, same
    # seeds, so the same spread): counted twice it would give the fit a residual degree of
    # freedom it has not, and a band of zero width
    dx, ppc = pilot([0.0, 1.0], levels=NX[:2])
    sigma = law(1e-3, 0.3, 1.0, dx, ppc) * np.array([1.0, 1.1, 1.0, 0.95])
    model = spread.fit(dx, ppc, sigma)
    assert model.points == 3 and model.dof == 0
    assert np.isnan(model.band(DX[2], 64.0)).all()


def seeds_spread(rng, sigma, seeds, cells):
    """What a campaign measures of one level: the seeds' L2 deviations from their mean
    (``M_deviation``) when each seed's field carries independent noise of sd ``sigma`` in
    ``cells`` independent cells; ``cell_std^2 = sum D_s^2 / (n - 1)``."""
    samples = sigma * rng.standard_normal((seeds, cells))
    return np.sqrt(np.mean((samples - samples.mean(axis=0)) ** 2, axis=1))


@pytest.mark.parametrize("levels", [2, 3])
def test_bands_floored_by_the_seeds_variance_cover(levels):
    # one fixed-per-cell rule measured on `levels` meshes (8 seeds, noise in 6 independent
    # cells: the few degrees of freedom of a spatially correlated spread) predicts the next
    # mesh. With 2 levels the fit (C, alpha; gamma assumed) has no residual degree of freedom
    # and the band rests on the jackknife variance alone: it is then a true prediction interval
    # (the measurement variance is the same on every level), so its coverage is 0.95 up to the
    # jackknife's own bias; with 3 levels the floor only widens the residuals' band, so the
    # coverage must be at least that. 2000 pilots: binomial sd 0.005, so 0.92 is 6 sd below
    # 0.95. A floor of the variance of log sigma instead of log sigma^2 (a factor 4) would
    # halve the first band's width and cover about 0.7. Measured when written: 0.952 (2
    # levels; 0.715 with the factor-4 slip) and 0.966 (3 levels); without the floor the
    # 2-level fit has no band and the 3-level bands cover 0.951.
    from spraysolver.analysis.convergence import level_estimate

    rng = np.random.default_rng(20261222)
    alpha, C, ppc, seeds, cells = 0.4, 1e-3, 16.0, 8, 6
    dx = DX[: levels + 1]
    truth = law(C, alpha, 1.0, dx, ppc)
    inside = []
    for _ in range(2000):
        sigma, variance, dof = [], [], []
        for k in range(levels):
            y, v, n = level_estimate(seeds_spread(rng, truth[k], seeds, cells), "spread")
            sigma.append(np.exp(y))
            variance.append(4 * v)
            dof.append(n)
        model = spread.fit(
            dx[:levels],
            np.full(levels, ppc),
            np.array(sigma),
            gamma=1.0,
            variance=np.array(variance),
            variance_dof=np.array(dof),
        )
        y, _, _ = level_estimate(seeds_spread(rng, truth[levels], seeds, cells), "spread")
        low, high = model.band(dx[levels], ppc)
        inside.append(low <= np.exp(y) <= high)
    coverage = np.mean(inside)
    assert 0.92 <= coverage <= (0.98 if levels == 2 else 0.995)


def test_plan_reads_each_spreads_variance_from_the_seeds_of_campaign_nc():
    # a campaign.nc of one L2 metric, two rules on two levels, 5 seeds: plan.measured must
    # give, per (rule, level), the variance of log sigma^2 that a brute-force jackknife over
    # the seeds' fields gives (cell_std recomputed from the fields without each seed), and a
    # two-level fit, which has no residual degree of freedom, a band from it
    import xarray as xr

    from spraysolver.campaign import plan

    rng = np.random.default_rng(7)
    seeds, cells = 5, 12
    fields = rng.standard_normal((2, 2, seeds, cells)) * np.array([1.0, 0.6])[None, :, None, None]

    def cell_std(f):  # the L2 norm (rms over cells) of the per-cell std over seeds
        return np.sqrt(np.mean(np.var(f, axis=0, ddof=1)))

    deviation = np.sqrt(np.mean((fields - fields.mean(axis=2, keepdims=True)) ** 2, axis=3))
    ds = xr.Dataset(
        {
            "M": (("rule", "nx", "seed"), deviation, {"norm": "L2"}),
            "M_deviation": (("rule", "nx", "seed"), deviation),
            "M_cell_std": (("rule", "nx"), np.vectorize(cell_std, signature="(s,c)->()")(fields)),
            "n_parcels_target": (("rule", "nx"), [[256.0, 512.0], [256.0, 2048.0]]),
            "n_cells": ("nx", [16.0, 32.0]),
            "dx": ("nx", [0.05 / 16, 0.05 / 32]),
        },
        coords={"rule": ["b0", "b2"], "nx": [16, 32]},
    )
    points = plan.measured(ds, "M")
    for r in range(2):
        for k in range(2):
            f = fields[r, k]
            left_out = np.array([np.log(cell_std(np.delete(f, i, axis=0))) for i in range(seeds)])
            # jackknife of log sigma, made unbiased for a sample variance ((n - 2) / (n - 1),
            # convergence.STATISTICS), times 4 for log sigma^2
            jack = (seeds - 1) / seeds * np.sum((left_out - left_out.mean()) ** 2)
            expected = 4 * (seeds - 2) / (seeds - 1) * jack
            assert points["sigma"][r, k] == pytest.approx(cell_std(f), rel=1e-12)
            assert points["variance"][r, k] == pytest.approx(expected, rel=1e-9)
            assert points["variance_dof"][r, k] == seeds - 1
    model = plan.fit_model(ds, "M", ["b0"])
    assert model.dof == 0 and np.isfinite(model.band(0.05 / 64, 16.0)).all()
