"""Parcel -> gas deposition: exact conservation at every boundary, the kernels' moments, and the
error of the source estimate (Schmidt & Bedford 2018, DESIGN.md section 1; Garg et al. 2007).

Measured numbers (this file's parameters, printed with ``pytest -s``) are quoted in the
docstrings of the statistical tests.
"""

from __future__ import annotations

import collections
import itertools

import numpy as np
import pytest
from numba import njit
from scipy import integrate

from spraysolver.coupling.deposition import bandwidth_cells, boundary_codes, deposit
from spraysolver.coupling.interpolation import interpolate
from spraysolver.coupling.models import DEPOSITION, INTERPOLATION
from spraysolver.gas.models import SIDE_INFLOW, SIDE_PERIODIC, SIDE_WALL
from spraysolver.grid import Grid

KINDS = DEPOSITION.names
H_CELLS = 1.5  # Epanechnikov half-width used by default (cells)


# ---------------------------------------------------------------------------------------------
# helpers


def deposit_on(grid: Grid, amounts, px, py=None, kind="nearest", bc=(0, 0, 0, 0), h=H_CELLS):
    """Deposit into a fresh ghosted field; ``h`` is ``(hx, hy)`` or one value (cells)."""
    A = grid.field()
    py = np.full_like(px, 0.5 * (grid.y0 + grid.y1)) if py is None else py
    hx, hy = (h, h) if np.isscalar(h) else h
    bc = np.asarray(bc, dtype=np.int64)
    amounts = np.broadcast_to(np.asarray(amounts, dtype=float), px.shape).copy()
    deposit(A, amounts, px, py, grid.geometry, bc, DEPOSITION.code(kind), (hx, hy))
    return A


def streams(n: int, entropy: int = 20180) -> list[np.random.Generator]:
    """``n`` independent generators from one ``SeedSequence`` (the house rule for randomness)."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(entropy).spawn(n)]


@njit(cache=True)
def _invert_cosine_cdf(u, a, w, x):
    """Solve ``F(x) = x + a sin(w x)/w = u`` per sample: two contraction steps (factor <= a)
    then Newton steps; returns the largest residual."""
    worst = 0.0
    for p in range(u.shape[0]):
        t = u[p]
        for _ in range(2):
            t = u[p] - a * np.sin(w * t) / w
        for _ in range(4):
            t -= (t + a * np.sin(w * t) / w - u[p]) / (1.0 + a * np.cos(w * t))
        worst = max(worst, abs(t + a * np.sin(w * t) / w - u[p]))
        x[p] = t % 1.0
    return worst


def sample_cosine(rng: np.random.Generator, n: int, a: float, k: int) -> np.ndarray:
    """``n`` samples of ``f(x) = 1 + a cos(2 pi k x)`` on ``[0, 1)`` by inverse CDF."""
    x = np.empty(n)
    assert _invert_cosine_cdf(rng.random(n), a, 2.0 * np.pi * k, x) < 1e-13
    return x


def cloud_cdf(kind: str, u: np.ndarray, h: float = H_CELLS) -> np.ndarray:
    """Independent CDFs of the clouds (cell units) for the quadrature checks."""
    if kind == "linear":
        return np.clip(u + 0.5, 0.0, 1.0)
    if kind == "quadratic":
        return np.where(u < 0, 0.5 * np.clip(1 + u, 0, 1) ** 2, 1 - 0.5 * np.clip(1 - u, 0, 1) ** 2)
    z = np.clip(u / h, -1, 1)
    return 0.5 + 0.75 * z - 0.25 * z**3


def cloud_density(kind: str, u: float, h: float = H_CELLS) -> float:
    if kind == "linear":
        return float(abs(u) <= 0.5)
    if kind == "quadratic":
        return max(0.0, 1.0 - abs(u))
    return max(0.0, 0.75 / h * (1.0 - (u / h) ** 2))


def point_kernel_l2(kind: str, h: float = H_CELLS) -> float:
    """``int K^2`` of the point kernel ``K = cloud * box`` (quadrature, independent of the code)."""
    if kind == "nearest":
        return 1.0
    support = {"linear": 1.0, "quadratic": 1.5}.get(kind, h + 0.5)

    def K(y):
        return cloud_cdf(kind, np.array(y + 0.5), h) - cloud_cdf(kind, np.array(y - 0.5), h)

    return integrate.quad(lambda y: float(K(y)) ** 2, -support, support, limit=200)[0]


def cloud_transform(kind: str, t: np.ndarray, h: float = H_CELLS) -> np.ndarray:
    """Fourier transform ``S^(t)`` of the cloud at angular frequency ``t`` (per cell)."""
    if kind == "nearest":
        return np.ones_like(t)
    if kind == "linear":
        return np.sinc(t / (2 * np.pi))
    if kind == "quadratic":
        return np.sinc(t / (2 * np.pi)) ** 2
    th = t * h
    return 3.0 * (np.sin(th) - th * np.cos(th)) / th**3


# ---------------------------------------------------------------------------------------------
# conservation, partition of unity, locality


def test_boundary_codes_are_the_gas_side_codes():
    np.testing.assert_array_equal(
        boundary_codes({"x_low": "wall", "x_high": "inflow"}),
        [SIDE_WALL, SIDE_INFLOW, SIDE_PERIODIC, SIDE_PERIODIC],
    )


SIDE_PAIRS = [("periodic", "periodic"), ("wall", "wall"), ("outflow", "inflow"), ("inflow", "wall")]


def boundary_positions(grid: Grid, rng: np.random.Generator, reach: float, n: int = 400):
    """Random positions, positions within ``reach`` cells of every side and every corner, and
    positions exactly on every face and edge (``dx``, ``dy`` are powers of two)."""
    lx, ly = grid.x1 - grid.x0, grid.y1 - grid.y0
    rx, ry = min(reach * grid.dx, lx), min(reach * grid.dy, ly)
    xs = [
        rng.uniform(grid.x0, grid.x1, n),
        grid.x0 + rng.uniform(0, rx, n),
        grid.x1 - rng.uniform(0, rx, n),
    ]
    ys = [
        rng.uniform(grid.y0, grid.y1, n),
        grid.y0 + rng.uniform(0, ry, n),
        grid.y1 - rng.uniform(0, ry, n),
    ]
    px = [x[rng.permutation(n)] for x, _ in itertools.product(xs, ys)]
    py = [y for _, y in itertools.product(xs, ys)]
    FX, FY = np.meshgrid(grid.x_edges, grid.y_edges)
    px = np.concatenate([*px, FX.ravel(), np.full(grid.ny + 1, grid.x1)])
    py = np.concatenate([*py, FY.ravel(), grid.y_edges])
    if grid.dim == 1:
        py = np.full_like(px, 0.5)
    return px, py


CASES = [
    (dim, kind, h)
    for dim in (1, 2)
    for kind in KINDS
    for h in ((H_CELLS,) if kind != "epanechnikov" else (0.3, H_CELLS, (2.7, 1.2), 9.0))
]


@pytest.mark.parametrize(("dim", "kind", "h"), CASES)
def test_every_kernel_conserves_exactly_at_every_boundary(dim, kind, h):
    """Sum deposited == sum exchanged (relative 1e-13), weights >= 0 summing to 1 per parcel,
    nothing in ghost cells, for every pair of side kinds, near every side and corner, on faces,
    and for a bandwidth wider than the domain (h = 9 cells on 8 x 4 cells: multiple folds)."""
    grid = Grid(dim, 8, 4 if dim == 2 else 1, -0.5, 0.5, 0.25, 0.75)  # dx = dy = 1/8
    rng = np.random.default_rng(11)
    reach = max(np.atleast_1d(h)) + 1.0
    px, py = boundary_positions(grid, rng, reach)
    amounts = rng.uniform(0.1, 10.0, px.size)
    ghost = np.ones(grid.shape, dtype=bool)
    ghost[grid.interior] = False
    y_pairs = SIDE_PAIRS if dim == 2 else [("periodic", "periodic")]  # y unused in 1D
    for (xl, xh), (yl, yh) in itertools.product(SIDE_PAIRS, y_pairs):
        bc = boundary_codes({"x_low": xl, "x_high": xh, "y_low": yl, "y_high": yh})
        A = deposit_on(grid, amounts, px, py, kind, bc, h)
        assert not A[ghost].any(), (xl, xh, yl, yh)
        assert A.min() >= 0.0
        total = A[grid.interior].sum()
        assert abs(total - amounts.sum()) <= 1e-13 * amounts.sum(), (xl, xh, yl, yh)
        for p in range(0, px.size, 37):  # per parcel: the weights are a partition of unity
            w = deposit_on(grid, 1.0, px[p : p + 1], py[p : p + 1], kind, bc, h)
            assert abs(w.sum() - 1.0) <= 4e-16 and w.min() >= 0.0, (p, px[p], py[p])


@pytest.mark.parametrize("kind", KINDS[1:])
def test_weights_are_exact_cell_integrals_of_the_cloud(kind):
    grid = Grid(1, 16, 1, 0.0, 1.0)
    rng = np.random.default_rng(12)
    for x in rng.uniform(0.3, 0.7, 5):
        w = deposit_on(grid, 1.0, np.array([x]), kind=kind)[grid.interior][0]
        s = x / grid.dx
        kinks = [-1.5, -1, -0.5, 0, 0.5, 1, 1.5]
        exact = [
            integrate.quad(
                lambda u: cloud_density(kind, u), k - s, k + 1 - s, points=kinks, epsabs=1e-15
            )[0]
            for k in range(grid.nx)
        ]
        np.testing.assert_allclose(w, exact, rtol=0, atol=1e-13)


def test_wall_folds_the_outside_part_of_the_cloud_back_by_mirroring():
    grid = Grid(1, 8, 1, 0.0, 1.0)
    x = np.array([0.3 * grid.dx])  # CIC: 0.8 to cell 0, 0.2 to virtual cell -1 -> cell 0
    wall = boundary_codes({"x_low": "wall", "x_high": "wall"})
    periodic = boundary_codes({"x_low": "periodic", "x_high": "periodic"})
    np.testing.assert_allclose(deposit_on(grid, 1.0, x, None, "linear", wall)[0, 2:4], [1, 0])
    w = deposit_on(grid, 1.0, x, None, "linear", periodic)[grid.interior][0]
    np.testing.assert_allclose(w[[0, -1]], [0.8, 0.2], atol=1e-15)


def test_bandwidth_in_metres_is_fixed_under_refinement():
    assert bandwidth_cells(0.05, "m", 0.01, 0.025) == pytest.approx((5.0, 2.0))
    assert bandwidth_cells(2.0, "cells", 0.01) == (2.0, 2.0)
    with pytest.raises(ValueError):
        bandwidth_cells(1.0, "furlongs", 0.1)


def test_a_parcel_outside_the_domain_is_refused():
    grid = Grid(2, 4, 4, 0.0, 1.0, 0.0, 1.0)
    with pytest.raises(AssertionError):
        deposit_on(grid, 1.0, np.array([0.5]), np.array([1.01]))


# ---------------------------------------------------------------------------------------------
# moments


def epanechnikov_shift_bound(h: float) -> float:
    """Bound (cells) of the first-moment shift ``sum_m S^(2 pi m) sin(2 pi m s)/(pi m)``."""
    m = np.arange(1, 20000)
    return float(np.sum(np.abs(cloud_transform("epanechnikov", 2 * np.pi * m, h)) / (np.pi * m)))


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("kind", KINDS)
def test_first_moment_away_from_boundaries(dim, kind):
    """``linear`` and ``quadratic`` keep the centre of mass exactly; ``nearest`` moves it to the
    cell centre; ``epanechnikov`` by less than its aliasing bound (0.0108 cells at h = 1.5)."""
    grid = Grid(dim, 32, 32 if dim == 2 else 1, 0.0, 2.0, 0.0, 2.0)
    rng = np.random.default_rng(13)
    X, Y = np.meshgrid(grid.x_centres, grid.y_centres)
    bound = {
        "linear": 1e-12,
        "quadratic": 1e-12,
        "nearest": 0.5 + 1e-12,
        "epanechnikov": epanechnikov_shift_bound(H_CELLS),
    }[kind]
    worst = 0.0
    for x, y in rng.uniform(0.5, 1.5, (200, 2)):
        w = deposit_on(grid, 1.0, np.array([x]), np.array([y]), kind)[grid.interior]
        shift = [(w * X).sum() - x] + ([(w * Y).sum() - y] if dim == 2 else [])
        worst = max(worst, np.abs(shift).max() / grid.dx)
    assert worst <= bound, (worst, bound)
    if kind == "epanechnikov":
        assert worst > 0.3 * bound  # the bound is the actual size: no exact first moment


# ---------------------------------------------------------------------------------------------
# statistics of the estimate: uniform density


def test_nearest_on_a_uniform_density_converges_in_the_mean():
    """Unbiased (ensemble mean within 4 standard errors of 1 in every cell) and the L2 error of
    one estimate falls like N^-1/2."""
    grid = Grid(1, 32, 1, 0.0, 1.0)
    rngs = streams(32, entropy=7)
    sizes = (1000, 4000, 16000)
    l2 = []
    for n in sizes:
        est = np.array([deposit_on(grid, 1.0, r.random(n))[grid.interior][0] for r in rngs])
        est /= n * grid.dx
        l2.append(np.sqrt(((est - 1.0) ** 2).mean()))
        stderr = np.sqrt(1.0 / (n * grid.dx) / len(rngs))
        assert np.abs(est.mean(axis=0) - 1.0).max() < 4.0 * stderr
    slope = np.polyfit(np.log(sizes), np.log(l2), 1)[0]
    assert abs(slope + 0.5) < 0.06, (l2, slope)


# ---------------------------------------------------------------------------------------------
# the single-step analysis of Schmidt & Bedford (2018), DESIGN.md section 1

AMPLITUDE, WAVES, N_PARCELS, N_SEEDS = 0.5, 4, 100_000, 64
OMEGA = 2.0 * np.pi * WAVES  # f(x) = 1 + AMPLITUDE cos(OMEGA x) on the periodic [0, 1)


@pytest.fixture(scope="module")
def cosine_samples() -> list[np.ndarray]:
    """``N_SEEDS`` independent sets of ``N_PARCELS`` parcels from the known density."""
    return [sample_cosine(r, N_PARCELS, AMPLITUDE, WAVES) for r in streams(N_SEEDS)]


def estimates(samples, nx: int, kind: str) -> tuple[Grid, np.ndarray, np.ndarray]:
    """Per seed the density estimate ``f_n`` at the centres of ``nx`` cells, and the exact f."""
    grid = Grid(1, nx, 1, 0.0, 1.0)
    est = np.array([deposit_on(grid, 1.0, x, kind=kind)[grid.interior][0] for x in samples])
    est /= N_PARCELS * grid.dx
    return grid, est, 1.0 + AMPLITUDE * np.cos(OMEGA * grid.x_centres)


def test_single_step_nearest_node_error_has_an_optimum_mesh(cosine_samples):
    """Fixed n: the mean square error of the nearest-node estimate falls, then rises, with the
    optimum at ``nx* = (4 A n / B)^(1/5)`` (``dx* ~ n^(-1/5)`` in 1D), ``A = int (f''/24)^2``,
    ``B = int f = 1``; the variance across seeds scales like ``1/(n dx)``.

    Measured (n = 1e5, 64 seeds, nx = 14..224): theory nx* = 32.2, raw argmin 33, fitted model
    nx* = 31.8 (A = 81.8 vs 86.6, B = 0.999 vs 1); variance exponent -1.020 (expected
    -1/(1 - dx int f^2) = -1.00 to -1.08 over the range: the -f^2/n part of the variance)."""
    nxs = np.unique(np.round(np.geomspace(14, 224, 17)).astype(int))  # >= 3.5 cells per wave
    mse, var = [], []
    for nx in nxs:
        _, est, f = estimates(cosine_samples, nx, "nearest")
        mse.append(((est - f) ** 2).mean())  # mean over cells and seeds = MISE on [0, 1)
        var.append(est.var(axis=0, ddof=1).mean())
    mse, var, dx = np.array(mse), np.array(var), 1.0 / nxs
    A_theory = (AMPLITUDE * OMEGA**2 / 24.0) ** 2 / 2.0
    nx_theory = (4.0 * A_theory * N_PARCELS) ** 0.2
    model = np.stack([dx**4, 1.0 / (N_PARCELS * dx)], axis=1) / mse[:, None]  # relative LSQ
    A, B = np.linalg.lstsq(model, np.ones_like(mse), rcond=None)[0]
    nx_fit = (4.0 * A * N_PARCELS / B) ** 0.2
    nx_argmin = nxs[np.argmin(mse)]
    exponent = np.polyfit(np.log(dx), np.log(var), 1)[0]
    print(
        f"\nnx* theory {nx_theory:.1f}, argmin {nx_argmin}, fit {nx_fit:.1f} (A {A:.1f} vs "
        f"{A_theory:.1f}, B {B:.3f}); variance exponent {exponent:.3f}"
    )
    assert np.argmin(mse) not in (0, len(nxs) - 1)  # decrease, then rise
    assert 0.5 < nx_fit / nx_theory < 2.0 and 0.5 < nx_argmin / nx_theory < 2.0
    assert abs(A / A_theory - 1.0) < 0.2 and abs(B - 1.0) < 0.1
    assert abs(exponent + 1.0) < 0.1


def test_smoother_kernels_trade_bias_for_variance(cosine_samples):
    """Same parcels, every kernel: bias against f(x_i) is ``A (K^(omega dx) - 1) cos(omega x_i)``
    with ``K^ = S^ sinc``, and the variance ``(f int K^2 / dx - f^2)/n``. Bias grows with the
    kernel's width, variance falls; which wins depends on the mesh.

    Measured, nx = 32 (bias rms / variance): nearest 9.4e-3 / 3.0e-4, linear 1.81e-2 / 2.0e-4,
    quadratic 2.66e-2 / 1.7e-4, epanechnikov (h = 1.5) 5.5e-2 / 1.1e-4; MSE 3.9e-4, 5.3e-4,
    8.8e-4, 3.1e-3 (bias-dominated: nearest best). nx = 128: MSE 1.29e-3, 8.5e-4, 7.0e-4,
    4.8e-4 (variance-dominated: Epanechnikov best)."""
    mses = {}
    for nx in (32, 128):
        biases, variances, mses[nx] = [], [], []
        for kind in KINDS:
            grid, est, f = estimates(cosine_samples, nx, kind)
            mean, var = est.mean(axis=0), est.var(axis=0, ddof=1)
            bias = np.sqrt(
                max(((mean - f) ** 2).mean() - var.mean() / N_SEEDS, 0.0)
            )  # noise removed
            t = np.array([OMEGA * grid.dx])
            kernel_ft = cloud_transform(kind, t)[0] * np.sinc(t[0] / (2 * np.pi))
            bias_theory = AMPLITUDE * abs(kernel_ft - 1.0) / np.sqrt(2.0)
            var_theory = ((point_kernel_l2(kind) * f / grid.dx - f**2) / N_PARCELS).mean()
            print(
                f"\nnx {nx} {kind:13s} bias {bias:.3e} (theory {bias_theory:.3e}) variance "
                f"{var.mean():.3e} (theory {var_theory:.3e})",
                end="",
            )
            assert abs(var.mean() / var_theory - 1.0) < 0.08
            if nx == 32:  # at nx = 128 the nearest bias is below the noise of 64 seeds
                assert abs(bias / bias_theory - 1.0) < 0.1
            biases.append(bias_theory)
            variances.append(var.mean())
            mses[nx].append(((est - f) ** 2).mean())
        assert np.all(np.diff(biases) > 0) and np.all(np.diff(variances) < 0)
    assert np.all(np.diff(mses[32]) > 0) and np.all(np.diff(mses[128]) < 0)


# ---------------------------------------------------------------------------------------------
# a Garg et al. (2007)-style test: momentum exchange with a frozen gas, bias vs variance

U0, V_MEAN, V_SIGMA = 2.0, 0.5, 0.3  # m s-1: gas amplitude, parcel mean and spread
M_P, TAU_P, N_DROPLETS = 1.0e-9, 1.0e-3, 1.0e6  # kg, s, droplets in the 1 m domain
C_EXCHANGE = N_DROPLETS * M_P / TAU_P  # kg s-1: Stokes exchange coefficient of all droplets
W1 = 2.0 * np.pi  # u_f = U0 sin(W1 x), n(x) = 1 + cos(W1 x)/2 on the periodic [0, 1)
GARG_KINDS = ("nearest", "linear", "quadratic", "epanechnikov")
GARG_INTERPOLATIONS = INTERPOLATION.names
GARG_NX = (8, 16, 32)  # Monte Carlo meshes (the expectation is also computed on nx = 64)
GARG_SEEDS, GARG_N = 128, 50_000  # fast ensemble: 6.4e6 parcels per interpolation
CLOUD_MU2 = {"nearest": 0.0, "linear": 1 / 12, "quadratic": 1 / 6, "epanechnikov": H_CELLS**2 / 5}
_X = np.linspace(0.0, 1.0, 100_001)
GARG_SCALE = C_EXCHANGE * np.abs((1 + np.cos(W1 * _X) / 2) * (U0 * np.sin(W1 * _X) - V_MEAN)).max()
"""N m-3: max |source|, one scale for every mesh (so that ratios of scaled biases are orders)."""


def exact_momentum_source(grid: Grid) -> np.ndarray:
    """Exact cell averages (N m-3) of ``N_d (m_p/tau_p) n(x) (u_f(x) - V)``, with
    ``n = 1 + cos(2 pi x)/2`` and ``u_f = U0 sin(2 pi x)``: the product expands to
    ``U0 sin wx + U0/4 sin 2wx - V - V/2 cos wx``, integrated term by term."""
    w = W1

    def G(x):
        return (
            -U0 * np.cos(w * x) / w
            - U0 / 4 * np.cos(2 * w * x) / (2 * w)
            - V_MEAN * x
            - V_MEAN / 2 * np.sin(w * x) / w
        )

    e = grid.x_edges
    return C_EXCHANGE * (G(e[1:]) - G(e[:-1])) / grid.dx


def garg_exchange(grid: Grid, x, v, interpolation: str, weight) -> np.ndarray:
    """Momentum exchange (N) of parcels at ``x`` with velocity ``v`` standing for ``weight`` of
    the droplets each: ``weight N_d (m_p/tau_p) (u_f(x) - v)``, ``u_f`` interpolated by
    ``interpolation`` from its cell-centre values (ghosts = periodic copies)."""
    X, _ = np.meshgrid(grid.x0 + (np.arange(grid.shape[1]) - grid.gx + 0.5) * grid.dx, [0.0])
    u_gas = U0 * np.sin(W1 * X)
    u_at_parcel = np.empty(x.size)
    interpolate(u_gas, x, np.zeros(x.size), u_at_parcel, grid.geometry,
                INTERPOLATION.code(interpolation))  # fmt: skip
    return weight * C_EXCHANGE * (u_at_parcel - v)


def garg_deposits(grid: Grid, exchange: np.ndarray, x: np.ndarray) -> dict[str, np.ndarray]:
    """Per kind, the deposited momentum source density (N m-3) on the cells of ``grid``."""
    return {
        kind: deposit_on(grid, exchange, x, kind=kind)[grid.interior][0] / grid.dx
        for kind in GARG_KINDS
    }


def garg_ensemble(seeds: int, n: int, entropy: int = 2007) -> dict[tuple, np.ndarray]:
    """Per ``(interpolation, kind, nx)`` the sources ``(seeds, nx)`` of independent sets of ``n``
    parcels (positions from ``n(x)``, velocities ``V + sigma xi`` independent of position); key
    ``(interpolation, kind, "quarter")``: the first ``n/4`` parcels of each set (themselves a
    random sample) on the finest mesh. One set at a time: a large ensemble needs little memory."""
    out = collections.defaultdict(list)
    grids = [Grid(1, nx, 1, 0.0, 1.0) for nx in GARG_NX]
    q = n // 4
    for rng in streams(seeds, entropy):
        x = sample_cosine(rng, n, 0.5, 1)
        v = V_MEAN + V_SIGMA * rng.standard_normal(n)
        for interpolation in GARG_INTERPOLATIONS:
            for grid in grids:
                sources = garg_deposits(grid, garg_exchange(grid, x, v, interpolation, 1 / n), x)
                for kind, s in sources.items():
                    out[interpolation, kind, grid.nx].append(s)
            exchange = garg_exchange(grids[-1], x[:q], v[:q], interpolation, 1 / q)
            for kind, s in garg_deposits(grids[-1], exchange, x[:q]).items():
                out[interpolation, kind, "quarter"].append(s)
    return {key: np.array(s) for key, s in out.items()}


def garg_expected_source(grid: Grid, interpolation: str) -> dict[str, np.ndarray]:
    """Per kind, the expectation of the deposited source (N m-3), free of noise: velocities are
    independent of position with mean ``V``, so ``E S_i = C int w_i(x) n(x) (u_h(x) - V) dx / dx``
    (``u_h`` the interpolated gas velocity, ``C = N_d m_p/tau_p``), integrated by 8-point
    Gauss-Legendre on every half cell, where ``w_i``, ``u_h`` and ``n`` are smooth (round-off)."""
    t, wt = np.polynomial.legendre.leggauss(8)
    h = 0.5 * grid.dx
    x = (grid.x0 + h * np.arange(2 * grid.nx)[:, None] + 0.5 * h * (1.0 + t)).ravel()
    weight = np.tile(0.5 * h * wt, 2 * grid.nx) * (1.0 + 0.5 * np.cos(W1 * x))  # n(x) dx
    return garg_deposits(grid, garg_exchange(grid, x, V_MEAN, interpolation, weight), x)


def garg_bias_theory(grid: Grid, kind: str, interpolation: str) -> np.ndarray:
    """Leading ``O(dx^2)`` term of the mean source minus the exact cell average (N m-3) at the
    centres. The mean source is ``C int K(y) n (u_h - V)(x_i + y) dy`` with the even point
    kernel ``K = S * box`` (S the cloud); with ``g = n (u_f - V)``, ``s = (x - x_j)/dx`` the offset
    from the centre of the containing cell, ``S^(2 pi m)`` the cloud's transform at the cell
    harmonics (where ``box^ = sinc`` vanishes):

    - kernel smoothing: ``mu_2(S) g'' dx^2 / 2`` (``mu_2(K) = mu_2(S) + 1/12``, the cell's own);
    - ``linear``: ``u_h - u_f = -u'' dx^2 |s|(|s| - 1)/2``, a periodic even function of ``s`` whose
      mean is ``-1/12``; ``K`` averages it to exactly that mean: ``+ n u'' dx^2 / 12``;
    - ``cell``: ``u_h - u_f = u_f(x_j) - u_f(x) = -u' s dx + u'' s^2 dx^2 / 2 + ...``. The O(dx)
      term is odd about every centre while ``K`` is even: against ``K n`` only its product with
      the slope of ``n u'`` survives, ``-(n u')' dx^2 a_K``, ``a_K = int K(y) y s(y) dy`` (cell
      units) ``= sum_m S^(2 pi m) / (2 pi^2 m^2)`` = 1/12 (nearest), 0 (linear, quadratic:
      ``S^`` vanishes at the harmonics), 1.6e-3 (Epanechnikov h = 1.5); the ``s^2`` term gives
      ``+ n u'' dx^2 / 24``.

    No kernel is first order with ``cell``: its O(dx) pointwise error cancels by symmetry."""
    x, w, dx = grid.x_centres, W1, grid.dx
    n, n1, n2 = 1 + 0.5 * np.cos(w * x), -0.5 * w * np.sin(w * x), -0.5 * w**2 * np.cos(w * x)
    u, u1, u2 = U0 * np.sin(w * x), U0 * w * np.cos(w * x), -U0 * w**2 * np.sin(w * x)
    g2 = n2 * (u - V_MEAN) + 2 * n1 * u1 + n * u2
    if interpolation == "linear":
        interpolation_term = n * u2 / 12
    else:
        m = np.arange(1, 20_000)
        a_K = np.sum(cloud_transform(kind, 2 * np.pi * m) / (2 * np.pi**2 * m**2))
        interpolation_term = n * u2 / 24 - a_K * (n1 * u1 + n * u2)
    return C_EXCHANGE * dx**2 * (CLOUD_MU2[kind] * g2 / 2 + interpolation_term)


@pytest.fixture(scope="module")
def garg_fast_ensemble() -> dict[tuple, np.ndarray]:
    return garg_ensemble(GARG_SEEDS, GARG_N)


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def check_garg(ensemble, interpolation: str, raw_halvings: tuple[int, ...]) -> None:
    """The assertions shared by the fast and the slow ensembles (see the tests' docstrings);
    ``raw_halvings``: the coarse meshes from which the raw Monte Carlo order is asserted."""
    expected, observed, variance, alpha, deviation = {}, {}, {}, {}, {}
    for nx in (*GARG_NX, 64):
        grid = Grid(1, nx, 1, 0.0, 1.0)
        exact = exact_momentum_source(grid)
        scale = GARG_SCALE
        for kind, mean in garg_expected_source(grid, interpolation).items():
            beta = mean - exact
            expected[kind, nx] = rms(beta) / scale
            if nx == 64:  # the rest is O(dx^4): (w dx)^2 = 9.6e-3 relative, times 0.035..0.36
                theory = garg_bias_theory(grid, kind, interpolation)
                deviation[kind] = rms(beta - theory) / rms(theory)
                assert deviation[kind] < (W1 * grid.dx) ** 2, (kind, deviation[kind])
            if nx not in GARG_NX:
                continue
            s = ensemble[interpolation, kind, nx]
            seeds = s.shape[0]
            var = s.var(axis=0, ddof=1)
            b2 = ((s.mean(axis=0) - exact) ** 2).mean() - var.mean() / seeds  # noise removed
            observed[kind, nx] = np.sqrt(max(b2, 0.0)) / scale
            variance[kind, nx] = var.mean() / scale**2
            # amplitude of the expected bias shape in each seed's error: E = 1 exactly
            amplitude = (s - exact) @ beta / (beta @ beta)
            alpha[kind, nx] = (amplitude.mean(), amplitude.std(ddof=1) / np.sqrt(seeds))
    nx_q = GARG_NX[-1]
    for kind in GARG_KINDS:
        quarter = ensemble[interpolation, kind, "quarter"].var(axis=0, ddof=1).mean()
        ratio_n = quarter / ensemble[interpolation, kind, nx_q].var(axis=0, ddof=1).mean()
        p_expected = [np.log2(expected[kind, nx] / expected[kind, 2 * nx]) for nx in (8, 16, 32)]
        p_observed = [np.log2(observed[kind, nx] / observed[kind, 2 * nx]) for nx in (8, 16)]
        print(
            f"\n{interpolation:6s} {kind:13s} bias/scale expected nx 8..64 "
            + " ".join(f"{expected[kind, nx]:.2e}" for nx in (8, 16, 32, 64))
            + " (orders "
            + " ".join(f"{p:.3f}" for p in p_expected)
            + "); observed nx 8..32 "
            + " ".join(f"{observed[kind, nx]:.2e}" for nx in GARG_NX)
            + " (orders "
            + " ".join(f"{p:.2f}" for p in p_observed)
            + "); amplitude "
            + " ".join(f"{a:.3f}+-{e:.3f}" for a, e in (alpha[kind, nx] for nx in GARG_NX))
            + f"; theory deviation nx 64 {deviation[kind]:.1e}; variance nx {nx_q} "
            + f"{variance[kind, nx_q]:.2e}, x{ratio_n:.2f} for N/4",
            end="",
        )
        # The expectation (no noise) is second order. The relative O(dx^2) rest of the bias
        # moves the order by an amount that shrinks 4x per halving: measured 1.81..1.98 from
        # nx 8, 1.95..2.00 from 16, 1.987..1.999 from 32. A first-order part gives ~1 (checked
        # by shifting the interpolated or the deposited position by a fraction of a cell:
        # orders 0.87..1.6, and a theory deviation of 7 to 53 instead of < 4e-3).
        assert all(1.7 < p < 2.3 for p in p_expected), p_expected
        assert abs(p_expected[-1] - 2.0) < 0.02, p_expected
        for nx in GARG_NX:  # the ensemble's mean error is that expected bias: E amplitude = 1
            a, e = alpha[kind, nx]  # 4 standard errors (from the seeds' scatter): p = 6e-5
            assert abs(a - 1.0) < 4.0 * e, (nx, a, e)
        # raw ensemble order (noise removed from the bias): 2 within the pre-asymptotic
        # departure (to 1.81 from nx 8) plus the noise of the order, about se(amplitude)/ln 2:
        # 0.07 at most from nx 8 in the fast ensemble, 0.05 from 16 in the slow one
        for nx in raw_halvings:
            assert abs(p_observed[GARG_NX.index(nx)] - 2.0) < 0.3, p_observed
        # variance ~ 1/N: the ratio is exactly 4 in expectation; its scatter (12 ensembles of
        # 64 seeds on 16 cells: sd 0.21..0.32) is ~0.10..0.16 with 128 seeds on 32 cells, so
        # +-0.6 is >= 3.7 sd, and it resolves the exponent of N to 0.88..1.10
        assert 3.4 < ratio_n < 4.6, ratio_n
    for nx in GARG_NX:  # smoother: more bias, less noise
        b = [expected[kind, nx] for kind in GARG_KINDS]
        v = [variance[kind, nx] for kind in GARG_KINDS]
        assert np.all(np.diff(b) > 0) and np.all(np.diff(v) < 0), (nx, b, v)


@pytest.mark.parametrize("interpolation", GARG_INTERPOLATIONS)
def test_garg_momentum_source_bias_is_second_order_and_variance_falls_like_one_over_n(
    garg_fast_ensemble, interpolation
):
    """Frozen gas ``u_f = U0 sin(2 pi x)``, parcels from ``n(x)`` with velocities independent of
    position, Stokes exchange ``(m_p/tau_p)(u_f(x_p) - v_p)``, ``u_f`` interpolated by ``cell``
    (the containing cell's value) or ``linear``, deposited by every kernel. The error splits
    into a bias (mean source minus exact cell average) and a variance across seeds.

    Bias: second order for every kernel with both interpolations (``garg_bias_theory``). With
    ``cell`` the u_f a parcel sees is O(dx) wrong, but that error is odd about each cell centre
    and every point kernel is even about the centre it deposits to: in the mean it leaves only
    ``-(n u')' a_K + n u''/24`` times dx^2 (``a_K = 0`` for the linear and quadratic clouds:
    half the ``linear`` term ``n u''/12``), besides the kernel's own smoothing
    ``mu_2(S) g''/2``. The expectation is computed without noise (quadrature) and matches that
    leading term; the ensemble (128 seeds x 5e4 parcels) confirms it: the amplitude of the
    expected bias in its mean error is 1 within 4 standard errors on every mesh, and its raw
    order from nx 8 to 16 is 2 +- 0.3. From 16 to 32 the ``nearest``/``cell`` bias (1.0e-3 of
    max|source|) is near the noise of the ensemble mean (amplitude 0.83 +- 0.18, raw order
    2.48): the slow test asserts that order.

    Measured, bias / max|source| expected at nx 8, 16, 32 (observed at 32), expected orders
    from nx 8, 16, 32 (to 64); variance at nx 32 / max|source|^2, and its growth for N / 4:
    ``cell``: nearest 1.59e-2 4.04e-3 1.01e-3 (7.0e-4), 1.98 2.00 2.00, 1.80e-4 x3.81; linear
    2.73e-2 7.45e-3 1.90e-3 (2.02e-3), 1.88 1.97 1.99, 1.17e-4 x3.77; quadratic 4.33e-2 1.18e-2
    3.02e-3 (3.18e-3), 1.87 1.97 1.99, 9.4e-5 x3.80; epanechnikov (h = 1.5 cells) 9.30e-2 2.64e-2
    6.83e-3 (6.99e-3), 1.82 1.95 1.99, 6.0e-5 x3.82. ``linear``: nearest 2.47e-2 6.55e-3 1.66e-3
    (1.80e-3), 1.91 1.98 2.00, 1.79e-4 x3.79; linear 3.99e-2 1.06e-2 2.71e-3 (2.85e-3), 1.91 1.98
    1.99, 1.16e-4 x3.76; quadratic 5.50e-2 1.49e-2 3.80e-3 (3.97e-3), 1.88 1.97 1.99, 9.4e-5
    x3.78; epanechnikov 1.03e-1 2.93e-2 7.60e-3 (7.77e-3), 1.81 1.95 1.99, 6.0e-5 x3.81.
    Asymptotically the ``cell`` bias is 0.61, 0.70, 0.80, 0.90 times the ``linear`` one.
    """
    check_garg(garg_fast_ensemble, interpolation, raw_halvings=(8,))


@pytest.mark.slow
def test_garg_large_ensemble_shows_second_order_directly_for_both_interpolations():
    """The fast test's checks on 32 times the parcels (4096 seeds x 5e4, an independent
    ensemble), where the raw ensemble order from nx 16 to 32 is resolved too (noise of that
    order ~ se(amplitude)/ln 2 = 0.05 for ``nearest``/``cell``, the noisiest).

    Measured (observed bias / max|source| at nx 8, 16, 32; raw orders; variance growth for
    N / 4): ``cell``: nearest 1.59e-2 4.05e-3 1.05e-3 (1.97, 1.95), x3.97; linear 2.73e-2
    7.41e-3 1.86e-3 (1.88, 1.99), x3.99; quadratic 4.33e-2 1.18e-2 2.98e-3 (1.88, 1.98), x3.99;
    epanechnikov 9.30e-2 2.64e-2 6.79e-3 (1.82, 1.96), x3.98. ``linear``: nearest 2.46e-2
    6.52e-3 1.63e-3 (1.92, 2.00), x3.97; linear 3.98e-2 1.06e-2 2.66e-3 (1.91, 1.99), x3.99;
    quadratic 5.49e-2 1.49e-2 3.76e-3 (1.89, 1.98), x3.99; epanechnikov 1.03e-1 2.93e-2 7.56e-3
    (1.81, 1.96), x3.98. Amplitudes at nx 32: 0.978..1.037 (standard errors 0.004..0.032).
    264 s."""
    ensemble = garg_ensemble(32 * GARG_SEEDS, GARG_N, entropy=2008)
    for interpolation in GARG_INTERPOLATIONS:
        check_garg(ensemble, interpolation, raw_halvings=(8, 16))


def test_single_step_in_2d_optimum_mesh_and_variance_like_one_over_n_dx_squared():
    """2D, reduced size: the product density ``g(x) g(y)``, ``g = 1 + cos(4 pi x)/2`` (each
    coordinate by inverse CDF), n = 100 000, 16 seeds, nx = ny = 6..48, nearest node. MISE
    ``A dx^4 + B/(n dx^2)`` with ``A = int (lap f / 24)^2``, ``B = 1``: optimum
    ``nx* = (2 A n / B)^(1/6)`` (``dx* ~ n^(-1/(4+d))``, d = 2).

    Measured: theory nx* = 11.8, raw argmin 12, fitted 11.5 (A 11.8 vs 13.5, B 1.003); variance
    exponent -1.995."""
    n, seeds, k = 100_000, 16, 2
    parcels = [(sample_cosine(r, n, 0.5, k), sample_cosine(r, n, 0.5, k)) for r in streams(seeds)]
    nxs = np.array([6, 7, 8, 10, 12, 14, 17, 20, 24, 29, 34, 40, 48])
    w = 2.0 * np.pi * k
    var, mse = [], []
    for nx in nxs:
        grid = Grid(2, nx, nx, 0.0, 1.0, 0.0, 1.0)
        X, Y = np.meshgrid(grid.x_centres, grid.y_centres)
        f = (1.0 + 0.5 * np.cos(w * X)) * (1.0 + 0.5 * np.cos(w * Y))
        est = np.array([deposit_on(grid, 1.0, x, y)[grid.interior] for x, y in parcels])
        est /= n * grid.cell_volume
        var.append(est.var(axis=0, ddof=1).mean())
        mse.append(((est - f) ** 2).mean())
    var, mse, dx = np.array(var), np.array(mse), 1.0 / nxs
    # A from the exact Laplacian on a fine periodic grid (the mean is the integral)
    Xf, Yf = np.meshgrid(*(2 * [(np.arange(256) + 0.5) / 256]))
    gx_, gy_ = 1.0 + 0.5 * np.cos(w * Xf), 1.0 + 0.5 * np.cos(w * Yf)
    lap = -0.5 * w**2 * (np.cos(w * Xf) * gy_ + np.cos(w * Yf) * gx_)
    A_theory = ((lap / 24.0) ** 2).mean()
    nx_theory = (2.0 * A_theory * n) ** (1.0 / 6.0)
    model = np.stack([dx**4, 1.0 / (n * dx**2)], axis=1) / mse[:, None]
    A, B = np.linalg.lstsq(model, np.ones_like(mse), rcond=None)[0]
    nx_fit = (2.0 * A * n / B) ** (1.0 / 6.0)
    nx_argmin = nxs[np.argmin(mse)]
    exponent = np.polyfit(np.log(dx), np.log(var), 1)[0]
    print(
        f"\n2D: nx* theory {nx_theory:.1f}, argmin {nx_argmin}, fit {nx_fit:.1f} (A {A:.2f} vs"
        f" {A_theory:.2f}, B {B:.3f}); variance exponent {exponent:.3f}"
    )
    assert np.argmin(mse) not in (0, len(nxs) - 1)
    assert 0.5 < nx_fit / nx_theory < 2.0 and 0.5 < nx_argmin / nx_theory < 2.0
    assert abs(exponent + 2.0) < 0.15
