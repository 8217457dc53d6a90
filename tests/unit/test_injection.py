"""Injection: size distributions and their moments, samplers, initial clouds, injectors,
random streams."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats
from scipy.integrate import quad

from spraysolver.spray.injectors import ConeInjector, InitialCloud, PointInjector, VolumeInjector
from spraysolver.spray.models import SAMPLING
from spraysolver.spray.profiles import FourierProfile, TabulatedProfile
from spraysolver.spray.sampling import (
    SPAWN_INJECTOR,
    UnitSampler,
    cloud_stream,
    injector_stream,
    spray_stream,
    stratum_rows,
)
from spraysolver.spray.sizes import (
    LogNormal,
    Monodisperse,
    RosinRammler,
    mass_mean,
    mass_median,
    number_mean,
    sauter_mean,
    size_distribution,
)

RHO_L = 684.0
DISTRIBUTIONS = {
    "rr-2": RosinRammler(x_char=40e-6, q=2.0, d_min=4e-6, d_max=160e-6),
    "rr-2.5": RosinRammler(x_char=40e-6, q=2.5, d_min=4e-6, d_max=160e-6),
    "rr-3": RosinRammler(x_char=40e-6, q=3.0, d_min=1e-6, d_max=60e-6),
    "ln": LogNormal(d_mmd=40e-6, sigma=0.5, d_min=5e-6, d_max=150e-6),
}


# ---------------------------------------------------------------------- distributions
@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_analytic_moments_match_quadrature(name):
    dist = DISTRIBUTIONS[name]
    for s in (-3, -2, -1, -0.5, 0, 1, 2, 3):
        num = quad(
            lambda d, s=s: d**s * dist.mass_pdf(d),
            dist.d_min,
            dist.d_max,
            epsabs=0,
            epsrel=1e-13,
            limit=200,
        )[0]
        assert dist.mass_moment(s) == pytest.approx(num, rel=1e-11)
    q0 = quad(lambda d: dist.mass_pdf(d) / d**3, dist.d_min, dist.d_max, epsrel=1e-13)[0]
    m1 = quad(lambda d: dist.mass_pdf(d) / d**2, dist.d_min, dist.d_max, epsrel=1e-13)[0]
    assert dist.number_mean() == pytest.approx(m1 / q0, rel=1e-10)
    assert dist.mass_cdf(dist.mass_median()) == pytest.approx(0.5, abs=1e-14)
    assert dist.mass_cdf(dist.d_min) == 0 and dist.mass_cdf(dist.d_max) == pytest.approx(1)
    assert dist.d_min < dist.number_mean() < dist.sauter_mean() < dist.mass_mean() < dist.d_max


def test_monodisperse_and_registry():
    mono = size_distribution("monodisperse", d=30e-6)
    assert isinstance(mono, Monodisperse)
    assert mono.number_mean() == mono.sauter_mean() == mono.mass_median() == 30e-6
    assert np.all(mono.sample(np.random.default_rng(0).random(10)) == 30e-6)
    rr = size_distribution("rosin-rammler", x_char=4e-5, q=2.5, d_min=4e-6, d_max=1.6e-4)
    assert rr == DISTRIBUTIONS["rr-2.5"]
    with pytest.raises(ValueError):
        size_distribution("gaussian", d=1.0)
    with pytest.raises(ValueError):
        RosinRammler(x_char=4e-5, q=2.5, d_min=0.0, d_max=1e-4)
    with pytest.raises(ValueError):
        LogNormal(d_mmd=4e-5, sigma=0.5, d_min=2e-4, d_max=1e-4)


def test_log_normal_from_number_median():
    """Hatch-Choate: with negligible truncation the count median and mean come back."""
    ln = LogNormal.from_number_median(20e-6, 0.4, d_min=1e-7, d_max=1e-2)
    assert ln.number_mean() == pytest.approx(20e-6 * math.exp(0.5 * 0.4**2), rel=1e-9)
    assert ln.mass_median() == pytest.approx(20e-6 * math.exp(3 * 0.4**2), rel=1e-9)


@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_truncation_respected(name):
    dist = DISTRIBUTIONS[name]
    u = np.concatenate([[0.0, 1e-300, 0.5, 1 - 1e-16, np.nextafter(1.0, 0)], np.linspace(0, 1, 99)])
    d = dist.sample(u)
    assert np.all((d >= dist.d_min) & (d <= dist.d_max))
    assert np.all(np.diff(dist.sample(np.linspace(0, 1, 1001))) >= 0)  # monotone inverse CDF
    for method in SAMPLING.names:
        pts = UnitSampler(method, 1, spray_stream(3, 0, 0), total=5000, centred_first=True)
        d = dist.sample(pts.draw(5000)[:, 0])
        assert np.all((d >= dist.d_min) & (d <= dist.d_max))


@pytest.mark.parametrize("name", DISTRIBUTIONS)
def test_random_sample_moments_within_four_standard_errors(name):
    """Equal-mass parcels from q3: D32 = 1/mean(1/d), D43 = mean(d), MMD = median(d).
    Standard errors from the analytic moments (delta method; median: 1 / (2 sqrt(N) q3))."""
    dist = DISTRIBUTIONS[name]
    n = 200_000
    d = dist.sample(spray_stream(11, 0, 0).random(n))
    count = 1.0 / droplet_volume(d)
    e1, e2 = dist.mass_moment(-1), dist.mass_moment(-2)
    se32 = dist.sauter_mean() ** 2 * math.sqrt((e2 - e1 * e1) / n)
    assert abs(sauter_mean(d, count) - dist.sauter_mean()) < 4 * se32
    se43 = math.sqrt((dist.mass_moment(2) - dist.mass_mean() ** 2) / n)
    assert abs(mass_mean(d, count) - dist.mass_mean()) < 4 * se43
    se_med = 0.5 / (math.sqrt(n) * float(dist.mass_pdf(dist.mass_median())))
    assert abs(mass_median(d, count) - dist.mass_median()) < 4 * se_med
    # number mean: a ratio of means of d^-2 and d^-3 (delta method)
    a, b = dist.mass_moment(-2), dist.mass_moment(-3)
    cov = np.cov(np.stack([d**-2.0, d**-3.0]))
    grad = np.array([1 / b, -a / b**2])
    se10 = math.sqrt(grad @ cov @ grad / n)
    assert abs(number_mean(d, count) - dist.number_mean()) < 4 * se10


def droplet_volume(d):
    return math.pi / 6 * d**3


def _d32_rms_error(method: str, n: int, seeds: int = 16) -> float:
    dist = DISTRIBUTIONS["rr-2.5"]
    errs = []
    for seed in range(seeds):
        u = UnitSampler(method, 1, spray_stream(seed, 0, 0), total=n, centred_first=True)
        d = dist.sample(u.draw(n)[:, 0])
        errs.append(sauter_mean(d, 1 / d**3) / dist.sauter_mean() - 1)
    return float(np.sqrt(np.mean(np.square(errs))))


def test_stratified_sobol_lattice_beat_random():
    """At N = 4096 (measured: random 9e-3, stratified 4e-5, sobol 2e-5, lattice 1.3e-6)."""
    n = 4096
    random = _d32_rms_error("random", n)
    stratified = _d32_rms_error("stratified", n)
    sobol = _d32_rms_error("sobol", n)
    lattice = _d32_rms_error("lattice", n, seeds=1)
    assert 3e-3 < random < 3e-2
    assert stratified < random / 30 and sobol < random / 30
    assert lattice < 1e-5


# ---------------------------------------------------------------------- samplers
@pytest.mark.parametrize("method", SAMPLING.names)
def test_samplers_are_chunk_independent_and_reproducible(method):
    def draw(seed, chunks):
        s = UnitSampler(method, 3, spray_stream(seed, 1, 0), total=sum(chunks), positions=2)
        return np.vstack([s.draw(c) for c in chunks])

    a = draw(7, [1000])
    assert np.array_equal(a, draw(7, [1, 0, 300, 13, 686]))
    assert a.shape == (1000, 3) and np.all((a >= 0) & (a < 1))
    if method != "lattice":
        assert not np.array_equal(a, draw(8, [1000]))
    if method == "latin-hypercube":  # one point per stratum in every dimension
        for j in range(3):
            assert np.array_equal(np.sort(np.floor(a[:, j] * 1000)), np.arange(1000))
    with pytest.raises(ValueError):
        UnitSampler(method, 1, spray_stream(1, 0, 0), total=4).draw(5)


def test_jittered_strata_hold_one_point_each():
    """``stratified`` with two positions: the strata of ``stratum_rows`` have probability
    exactly 1/N, each holds one point, visited in a random order; the size is a Latin
    hypercube."""
    n, aspect = 1003, 0.7
    rows = stratum_rows(n, aspect)
    widths = np.diff(rows)
    assert rows[0] == 0 and rows[-1] == n and widths.size == round(math.sqrt(n * aspect))
    assert widths.max() - widths.min() == 1  # 1003 strata in 26 rows of 38 or 39
    pts = UnitSampler(
        "stratified", 3, spray_stream(2, 1, 0), total=n, positions=2, aspect=aspect
    ).draw(n)
    row = np.searchsorted(rows / n, pts[:, 1], side="right") - 1  # c_r / N <= u_1 < c_r+1 / N
    stratum = rows[row] + np.floor(pts[:, 0] * widths[row]).astype(np.int64)
    assert np.array_equal(np.sort(stratum), np.arange(n))
    assert not np.all(np.diff(stratum) > 0)  # the sequence visits the strata in random order
    assert np.array_equal(np.sort(np.floor(pts[:, 2] * n)), np.arange(n))
    # the Latin hypercube leaves many of these strata empty
    lhs = UnitSampler("latin-hypercube", 3, spray_stream(2, 1, 0), total=n).draw(n)
    row = np.searchsorted(rows / n, lhs[:, 1], side="right") - 1
    lhs_stratum = rows[row] + np.floor(lhs[:, 0] * widths[row]).astype(np.int64)
    assert np.unique(lhs_stratum).size < 0.75 * n  # ~ (1 - 1/e) n for independent points


def test_stratified_is_the_latin_hypercube_in_1d_and_for_nozzles():
    """Without two position dimensions ``stratified`` draws the same numbers as before the
    joint stratification existed, i.e. as ``latin-hypercube``: bit for bit."""
    kwargs = dict(mass=1.0, size=DISTRIBUTIONS["rr-2"], rho_l=RHO_L, x_range=(0, 1))
    line = InitialCloud(**kwargs, profile_x=FourierProfile(1.0, cos=(0.5,)))
    a = line.sample(777, cloud_stream(5, 0), "stratified")
    b = line.sample(777, cloud_stream(5, 0), "latin-hypercube")
    assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("x", "d", "count"))
    for make in (lambda s: make_volume(s, dim=1), lambda s: make_injector(sampling=s)):
        a = run(make("stratified"), [2e-5] * 60)
        b = run(make("latin-hypercube"), [2e-5] * 60)
        for name in ("x", "u", "v", "d", "count"):
            assert np.array_equal(cat(a, name), cat(b, name))
    plane = InitialCloud(**kwargs, y_range=(0, 1), dim=2)
    a = plane.sample(777, cloud_stream(5, 0), "stratified")
    b = plane.sample(777, cloud_stream(5, 0), "latin-hypercube")
    assert not np.array_equal(a.x, b.x)  # in 2D they differ


def _cell_mass_error(sampling: str, ppc: int, nx: int, seeds: int) -> float:
    """RMS over cells and seeds of the relative error of the mass per cell of the
    evaporating-cloud-2d cloud at t = 0 (its profiles, nearest-cell deposition) against the
    exact cell mass from the profile CDFs, on an ``nx^2`` mesh."""
    px, py = FourierProfile(1.0, cos=(0.5,)), FourierProfile(1.0, sin=(0.5,))
    cloud = InitialCloud(
        mass=1.0,
        size=Monodisperse(40e-6),
        rho_l=RHO_L,
        x_range=(0, 1),
        y_range=(0, 1),
        dim=2,
        profile_x=px,
        profile_y=py,
    )
    edges = np.linspace(0.0, 1.0, nx + 1)
    exact = np.outer(np.diff(px.cdf(edges)), np.diff(py.cdf(edges)))
    n = ppc * nx * nx
    sq = []
    for seed in range(seeds):
        b = cloud.sample(n, cloud_stream(seed, 0), sampling)
        mass, _, _ = np.histogram2d(b.x, b.y, bins=(edges, edges), weights=np.full(n, 1.0 / n))
        sq.append(np.mean((mass / exact - 1.0) ** 2))
    return float(np.sqrt(np.mean(sq)))


def test_stratified_per_cell_mass_error_falls_faster_than_random_in_2d():
    """The defining gain of the joint strata: a cell's mass is noisy only through the strata
    its edges cut, ~ sqrt(ppc) of them, so the relative error falls like ppc^-3/4, not
    ppc^-1/2. Measured on 64^2 (6 seeds; ppc 4, 16, 64): random 0.58, 0.29, 0.145 (slope
    -0.50), latin-hypercube 0.57, 0.29, 0.142 (-0.50), stratified 0.33, 0.13, 0.045 (-0.71;
    -0.74 from 16 to 64), sobol 0.29, 0.088, 0.025 (-0.88), lattice -0.93. This test uses 32^2
    and 3 seeds (measured: random 0.147, stratified 0.045 at 64 ppc, slopes -0.50 and -0.685,
    latin-hypercube within 5 % of random): each RMS averages ~3000 cell errors, so it
    scatters by ~2 % and the slope by ~0.02."""
    ppcs = (4, 16, 64)
    errs = {
        m: [_cell_mass_error(m, p, 32, 3) for p in ppcs]
        for m in ("random", "latin-hypercube", "stratified")
    }
    slopes = {m: np.polyfit(np.log(ppcs), np.log(e), 1)[0] for m, e in errs.items()}
    assert -0.6 < slopes["random"] < -0.4
    assert slopes["stratified"] < -0.65
    # measured factor 3.3 at 64 ppc; 2.5 leaves room for the 2 % scatter and a slope 0.1 off
    assert errs["stratified"][-1] < errs["random"][-1] / 2.5
    # marginal stratification does nothing for the cells: within the scatter of random
    assert errs["latin-hypercube"] == pytest.approx(errs["random"], rel=0.1)


def test_lattice_centred_first_dimension():
    pts = UnitSampler("lattice", 2, spray_stream(0, 0, 0), total=8, centred_first=True).draw(8)
    assert np.array_equal(pts[:, 0], (np.arange(8) + 0.5) / 8)
    assert pts[0, 1] == 0.5


# ---------------------------------------------------------------------- streams
def test_spawn_key_scheme():
    seed = 20240611
    direct = injector_stream(seed, 2).random(4)
    via_spawn = np.random.SeedSequence(seed).spawn(2)[SPAWN_INJECTOR].spawn(3)[2]
    assert np.array_equal(direct, np.random.Generator(np.random.PCG64(via_spawn)).random(4))
    # adding injectors (spawning more children) does not change the existing streams
    more = np.random.SeedSequence(seed).spawn(2)[SPAWN_INJECTOR].spawn(10)[2]
    assert np.array_equal(direct, np.random.Generator(np.random.PCG64(more)).random(4))
    assert not np.array_equal(direct, injector_stream(seed, 1).random(4))
    assert not np.array_equal(direct, spray_stream(seed, 0, 2).random(4))
    assert not np.array_equal(direct, injector_stream(seed + 1, 2).random(4))


# ---------------------------------------------------------------------- initial cloud
def test_profiles_invert_exactly():
    u = np.linspace(0, 1, 2001)
    fourier = FourierProfile(1.0, cos=(0.5, -0.2), sin=(0.3,))
    assert np.allclose(fourier.cdf(fourier.ppf(u)), u, rtol=0, atol=2e-15)
    xi = np.linspace(0, 1, 4001)
    f = quad(lambda t: fourier.pdf(np.array(t)), 0, 0.37, epsrel=1e-13)[0]
    assert float(fourier.cdf(np.array(0.37))) == pytest.approx(f, rel=1e-12)
    tab = TabulatedProfile.from_function(lambda x: np.exp(-((x - 0.3) ** 2) / 0.01), 0, 1, 513)
    assert np.allclose(tab.cdf(tab.ppf(u)), u, rtol=0, atol=1e-14)
    assert np.all(np.diff(tab.ppf(u)) >= 0) and np.all(np.diff(fourier.ppf(u)) >= 0)
    with pytest.raises(ValueError):
        FourierProfile(1.0, cos=(1.5,))
    assert np.all(fourier.pdf(xi) > 0)


@pytest.mark.parametrize("sampling", SAMPLING.names)
def test_cloud_mass_region_and_profile(sampling):
    profile = FourierProfile(1.0, cos=(0.6,))
    cloud = InitialCloud(
        mass=3e-3,
        size=DISTRIBUTIONS["ln"],
        rho_l=RHO_L,
        x_range=(0.25, 0.75),
        y_range=(-0.1, 0.3),
        dim=2,
        profile_x=profile,
        profile_y=TabulatedProfile(np.array([1.0, 2.0, 0.5])),
        u=lambda x, y: 10 * x,
        v=-1.0,
        T=290.0,
    )
    n = 4000.4
    batch = cloud.sample(n, spray_stream(1, 0, 0), sampling)
    assert len(batch) == 4000
    assert batch.mass(RHO_L) == pytest.approx(3e-3, rel=1e-13)
    m_p = batch.count * droplet_volume(batch.d) * RHO_L
    assert np.allclose(m_p, 3e-3 / 4000, rtol=1e-14, atol=0)  # equal-mass parcels
    assert np.all((batch.x >= 0.25) & (batch.x <= 0.75) & (batch.y >= -0.1) & (batch.y <= 0.3))
    assert (
        np.array_equal(batch.u, 10 * batch.x) and np.all(batch.v == -1) and np.all(batch.T == 290)
    )
    xi = (batch.x - 0.25) / 0.5
    ks = stats.kstest(xi, profile.cdf).statistic
    if sampling == "lattice":
        assert ks <= 0.5 / 4000 + 1e-12  # centred points: the empirical CDF is exact at midpoints
    else:
        assert ks < 1.63 / math.sqrt(4000)  # 1 % KS level
    # the loading integrates to the mass
    x = np.linspace(0.25, 0.75, 2001)
    y = np.linspace(-0.1, 0.3, 2001)
    rho = cloud.loading(x[:, None], y[None, :])
    assert np.trapezoid(np.trapezoid(rho, y, axis=1), x) == pytest.approx(3e-3, rel=1e-6)


def test_cloud_reproducible_and_1d():
    cloud = InitialCloud(mass=1.0, size=DISTRIBUTIONS["rr-2"], rho_l=RHO_L, x_range=(0, 1))
    a = cloud.sample(100, spray_stream(3, 0, 0))
    b = cloud.sample(100, spray_stream(3, 0, 0))
    c = cloud.sample(100, spray_stream(4, 0, 0))
    assert all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("x", "d", "count"))
    assert not np.array_equal(a.x, c.x)
    assert np.all(a.y == 0.5)


# ---------------------------------------------------------------------- injectors
def make_injector(seed=1, sampling="random", dim=2, n_parcels=300.7, **kw):
    args = dict(
        position=(0.1, 0.2),
        direction=(1.0, 1.0),
        half_angle=math.radians(15),
        speed=80.0,
        mass_flow_rate=2.5e-2,
        start=1e-4,
        duration=2e-3,
        size=DISTRIBUTIONS["rr-2.5"],
        rho_l=RHO_L,
        T=310.0,
        n_parcels=n_parcels,
        rng=injector_stream(seed, 0),
        sampling=sampling,
        dim=dim,
    )
    args.update(kw)
    return ConeInjector(**args)


def run(inj, dts, t=0.0):
    batches = []
    for dt in dts:
        batch = inj.parcels_for_step(t, dt)
        if len(batch):
            assert np.all(batch.t_inject < t + dt)
            assert np.all(batch.t_inject >= t - 1e-15)
        batches.append((t, dt, batch))
        t = t + dt
    return batches


def cat(batches, name):
    return np.concatenate([getattr(b, name) for _, _, b in batches])


@settings(max_examples=60, deadline=None)
@given(
    dts=st.lists(st.floats(1e-6, 4e-4), min_size=1, max_size=60),
    n_parcels=st.floats(0.3, 2000.0),
    sampling=st.sampled_from(SAMPLING.names),
)
def test_injected_mass_exact_for_any_dt_sequence(dts, n_parcels, sampling):
    inj = make_injector(n_parcels=n_parcels, sampling=sampling)
    total = inj.mass_flow_rate * inj.duration
    dts = [*dts, max(inj.end - sum(dts), 0.0) + 1e-4]  # the run passes the end of injection
    batches = run(inj, dts)
    masses = []
    for t, dt, b in batches:
        masses.append(b.mass(RHO_L))
        if t + dt <= inj.start or t >= inj.end:
            assert len(b) == 0
        injected = math.fsum(masses)
        exact = inj.mass_flow_rate * min(max(t + dt - inj.start, 0.0), inj.duration)
        assert abs(injected - exact) <= 0.5 * inj.parcel_mass * (1 + 1e-12)
    assert math.fsum(masses) == pytest.approx(total, rel=1e-13)
    t_inj = cat(batches, "t_inject")
    assert t_inj.size == inj.n_int and np.all((t_inj >= inj.start) & (t_inj < inj.end))
    assert len(inj.parcels_for_step(1.0, 1e-3)) == 0  # nothing after the end


@pytest.mark.parametrize("sampling", SAMPLING.names)
def test_parcels_do_not_depend_on_the_step_sequence(sampling):
    a = run(make_injector(sampling=sampling), [1e-4] * 30)
    b = run(make_injector(sampling=sampling), list(np.random.default_rng(0).uniform(0, 3e-4, 40)))
    for name in ("x", "y", "u", "v", "d", "T", "count", "t_inject"):
        assert np.array_equal(cat(a, name), cat(b, name))


def test_cone_angles_and_speed():
    inj = make_injector(n_parcels=5000)
    batches = run(inj, [5e-4] * 6)
    u, v = cat(batches, "u"), cat(batches, "v")
    assert np.allclose(np.hypot(u, v), 80.0, rtol=1e-14)
    angle = np.arctan2(v, u) - math.pi / 4
    assert np.all(np.abs(angle) <= math.radians(15) + 1e-12)
    assert np.ptp(angle) > 0.95 * 2 * math.radians(15)  # the cone is filled
    assert np.all(cat(batches, "x") == 0.1) and np.all(cat(batches, "T") == 310.0)
    point = PointInjector(**{k: v for k, v in _kwargs().items() if k != "half_angle"})
    pb = run(point, [5e-4] * 6)
    assert np.allclose(cat(pb, "u"), 80 / math.sqrt(2), rtol=1e-14)
    assert np.allclose(cat(pb, "v"), 80 / math.sqrt(2), rtol=1e-14)


def _kwargs():
    return dict(
        position=(0.1, 0.2),
        direction=(1.0, 1.0),
        half_angle=0.0,
        speed=80.0,
        mass_flow_rate=2.5e-2,
        start=1e-4,
        duration=2e-3,
        size=DISTRIBUTIONS["rr-2.5"],
        rho_l=RHO_L,
        T=310.0,
        n_parcels=100,
        rng=injector_stream(1, 0),
    )


def test_1d_injector_uses_axial_speed():
    inj = make_injector(dim=1, direction=(-2.0, 0.0))
    batches = run(inj, [1e-3] * 4)
    u, v = cat(batches, "u"), cat(batches, "v")
    assert np.all(v == 0) and np.all(u < 0)
    assert np.all(-u >= 80 * math.cos(math.radians(15)) - 1e-12) and np.all(-u <= 80)


def test_same_seed_identical_different_seed_different():
    a = run(make_injector(seed=3), [2e-4] * 12)
    b = run(make_injector(seed=3), [2e-4] * 12)
    c = run(make_injector(seed=4), [2e-4] * 12)
    for name in ("u", "v", "d", "count"):
        assert np.array_equal(cat(a, name), cat(b, name))
        assert not np.array_equal(cat(a, name), cat(c, name))


def test_injector_validation():
    with pytest.raises(ValueError):
        make_injector(direction=(0.0, 0.0))
    with pytest.raises(ValueError):
        make_injector(duration=0.0)
    with pytest.raises(ValueError):
        make_injector(sampling="halton")


def test_sampling_error_orders():
    """RMS D32 error over 24 seeds, N = 256 ... 16384. Measured slopes: random -0.49,
    stratified -1.48, sobol -1.57, lattice -2.2 (error 4.8e-8 at N = 16384)."""
    ns = [256, 1024, 4096, 16384]
    slopes = {}
    for method in SAMPLING.names:
        seeds = 1 if method == "lattice" else 24
        errs = [_d32_rms_error(method, n, seeds) for n in ns]
        slopes[method] = np.polyfit(np.log(ns), np.log(errs), 1)[0]
    assert -0.65 < slopes["random"] < -0.35
    assert slopes["stratified"] < -1.2 and slopes["sobol"] < -1.2
    assert slopes["lattice"] < -1.8


# ---------------------------------------------------------------------- volume injector
def make_volume(sampling="random", dim=2, n_parcels=3000.4, seed=3):
    return VolumeInjector(
        x_range=(0.2, 0.6),
        y_range=(-0.1, 0.1),
        direction=(3.0, 4.0),
        speed=10.0,
        profile_x=FourierProfile(1.0, cos=(-0.9,)),
        profile_y=TabulatedProfile(np.array([0.5, 2.0, 1.0])),
        mass_flow_rate=0.4,
        start=1e-4,
        duration=1e-3,
        size=DISTRIBUTIONS["rr-3"],
        rho_l=RHO_L,
        T=305.0,
        n_parcels=n_parcels,
        rng=injector_stream(seed, 0),
        sampling=sampling,
        dim=dim,
    )


@pytest.mark.parametrize("sampling", SAMPLING.names)
def test_volume_injector_releases_its_profile_at_its_rate(sampling):
    inj = make_volume(sampling)
    dts = np.full(60, 2e-5)
    batches = run(inj, dts)
    x, y, d = cat(batches, "x"), cat(batches, "y"), cat(batches, "d")
    assert x.size == 3000 and inj.injected_mass == pytest.approx(0.4e-3, rel=1e-14)
    m_p = cat(batches, "count") * droplet_volume(d) * RHO_L
    assert np.allclose(m_p, 0.4e-3 / 3000, rtol=1e-14, atol=0)  # equal-mass parcels
    assert np.all((x >= 0.2) & (x <= 0.6) & (y >= -0.1) & (y <= 0.1))
    assert np.all(cat(batches, "u") == 6.0) and np.all(cat(batches, "v") == 8.0)  # 10 m/s, (3, 4)
    assert np.all(cat(batches, "T") == 305.0)
    # positions follow the profiles; lattice/Sobol'/stratified points are far closer than a
    # random sample, so the random sample's 1 % KS level bounds all of them
    for values, profile in (((x - 0.2) / 0.4, inj.profile_x), ((y + 0.1) / 0.2, inj.profile_y)):
        assert stats.kstest(values, profile.cdf).statistic < 1.63 / math.sqrt(3000)
    # mass released per step follows the rate: never more than half a parcel behind
    released = np.cumsum([len(b) for _, _, b in batches]) * inj.parcel_mass
    ends = np.cumsum(dts)
    owed = 0.4 * np.clip(ends - 1e-4, 0.0, 1e-3)
    assert np.all(np.abs(released - owed) <= 0.5 * inj.parcel_mass * (1 + 1e-9))


def test_volume_injector_rate_integrates_to_the_flow_rate_and_1d():
    inj = make_volume()
    x = np.linspace(0.2, 0.6, 2001)
    y = np.linspace(-0.1, 0.1, 2001)
    rate = inj.rate(x[:, None], y[None, :])
    # trapezoid rule on 2001^2 points of a smooth integrand: error ~1e-7 relative
    assert np.trapezoid(np.trapezoid(rate, y, axis=1), x) == pytest.approx(0.4, rel=1e-6)
    assert inj.rate(np.array([0.1, 0.7]), np.array([0.0, 0.0])).tolist() == [0.0, 0.0]
    line = make_volume(dim=1)
    batch = line.parcels_for_step(0.0, 2e-3)
    assert len(batch) == 3000 and np.all(batch.y == 0.0) and np.all(batch.v == 0.0)
    assert np.all(batch.u == 10.0)  # in 1D only the sign of direction[0] counts
    assert line.position is None  # no nozzle: no penetration diagnostic


def test_every_registered_profile_is_built_from_its_case_table():
    """``case.build.build_profile`` goes through the registry: each ``spray.models.PROFILE``
    entry is built from a table of its type, and the result has that table's density."""
    from spraysolver.case import schema
    from spraysolver.case.build import build_profile
    from spraysolver.spray.models import PROFILE

    tables = {
        "uniform": schema.UniformLoading(type="uniform"),
        "fourier": schema.FourierLoading(type="fourier", cos=[0.5], sin=[0.25]),
        "tabulated": schema.TabulatedLoading(type="tabulated", values=[1.0, 3.0]),
    }
    assert set(tables) == set(PROFILE.names)
    xi = np.array([0.0, 0.25, 1.0])
    expected = {
        "uniform": np.ones(3),
        "fourier": 1.0 + 0.5 * np.cos(2 * np.pi * xi) + 0.25 * np.sin(2 * np.pi * xi),
        "tabulated": (1.0 + 2.0 * xi) / 2.0,
    }
    for name, table in tables.items():
        built = build_profile(table)
        assert isinstance(built, PROFILE[name].load())
        np.testing.assert_allclose(built.pdf(xi), expected[name], rtol=1e-14)


def _volume_cell_error(
    sampling: str, ppc: int, nx: int = 64, steps: int = 1, seed: int = 3
) -> float:
    """Relative RMS error of the mass a 2D volume injector releases into each cell of an
    ``nx`` x ``nx`` mesh, against its profiles (those of ``cases/injected-spray-2d``), over
    its whole duration drawn in ``steps`` equal steps as a run draws it."""
    fx, fy = FourierProfile(1.0, cos=(0.5,)), FourierProfile(1.0, sin=(0.5,))
    n = ppc * nx * nx
    inj = VolumeInjector(
        x_range=(0.0, 1.0),
        y_range=(0.0, 1.0),
        direction=(1.0, 1.0),
        speed=0.0,
        profile_x=fx,
        profile_y=fy,
        mass_flow_rate=1.0,
        start=0.0,
        duration=1.0,
        size=DISTRIBUTIONS["rr-3"],
        rho_l=RHO_L,
        T=300.0,
        n_parcels=n,
        rng=injector_stream(seed, 0),
        sampling=sampling,
        dim=2,
    )
    batches = [inj.parcels_for_step(k / steps, 1.0 / steps) for k in range(steps)]
    x, y = (np.concatenate([getattr(b, axis) for b in batches]) for axis in ("x", "y"))
    assert x.size == n  # every parcel released once, none lost
    edges = np.linspace(0.0, 1.0, nx + 1)
    released, _, _ = np.histogram2d(y, x, bins=(edges, edges))
    exact = n * np.outer(np.diff(fy.cdf(edges)), np.diff(fx.cdf(edges)))
    return float(np.sqrt(np.mean((released / exact - 1.0) ** 2)))


def test_lattice_volume_injector_fills_the_cells_of_a_2d_mesh():
    """A 2D volume injector's ``lattice`` gives its two positions Roberts' R_2 and the size
    another generator (``kronecker_alphas``). Relative RMS error of the mass per cell on
    64^2 at 4, 16, 64 parcels per cell, measured: 0.28, 0.094, 0.032 (a slope near -1, as a
    low-discrepancy set should have); with the first two coordinates of R_3, as before,
    1.00, 0.71, 0.19: worse than random points (0.56, 0.29, 0.145), which made the error of
    the 2D lattice campaigns a parcel error."""
    lattice = [_volume_cell_error("lattice", ppc) for ppc in (4, 16, 64)]
    # a lattice has no seed: these are exact figures, not samples. 0.15 and 6 sit between
    # R_2's (0.094, ratio 8.8) and R_3's (0.71, 5.3) or random points' (0.29, 3.9)
    assert lattice[1] < 0.15, lattice
    assert lattice[0] / lattice[2] > 6.0, lattice


def test_volume_injector_released_step_by_step_has_independent_parcels_in_2d():
    """The per-cell mass a random 2D volume injector releases over a run, drawn step by step
    as a run draws it, has a relative error falling like ppc^-1/2: the parcels of one step are
    not correlated with each other, so they cannot make a spread fall more slowly than that.
    Measured on 64^2 over 3400 steps (8 seeds; ppc 4, 16, 64): 0.580, 0.290, 0.145, slopes
    -0.500 and -0.500. Here 32^2, 400 steps, 4 seeds: each RMS averages ~4000 cell errors, so
    it scatters by ~1.5 % and each slope by ~0.02; the band +-0.05 is 2.5 of those."""
    errors = [
        math.sqrt(
            np.mean([_volume_cell_error("random", ppc, 32, 400, seed) ** 2 for seed in range(4)])
        )
        for ppc in (4, 16, 64)
    ]
    slopes = np.diff(np.log(errors)) / np.log(4.0)
    assert np.all(np.abs(slopes + 0.5) < 0.05), slopes
