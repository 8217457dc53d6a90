"""The NumPy baseline ``spraysolver.baselines.numpy_gas`` computes what the numba ``Gas`` computes.

``spraysolver bench gas`` quotes the numba solver's speed as a ratio to this baseline, which
is only meaningful if both run the same scheme. Both codes evaluate the same formulas in the
same order per cell and per face, so after a few SSP-RK steps on a 32 x 24 grid of
non-square cells their states agree to round-off. A smooth periodic state (every variable
varying, gamma varying through Y) checks the smooth path; a four-quadrant Riemann state with
supersonic quadrants checks the limiter branches and all four HLLC branches (supersonic to
the left and to the right, star states on both sides of the contact), which the test
verifies are all taken.

The baseline ships in the package as ``spraysolver.baselines.numpy_gas``.
"""

from __future__ import annotations

import numpy as np
import pytest

from spraysolver.baselines import numpy_gas
from spraysolver.gas.boundaries import BoundaryCondition
from spraysolver.gas.solver import Gas
from spraysolver.gas.thermo import Mixture
from spraysolver.grid import Grid

# air and n-decane vapour (molar masses kg/mol, representative cp J/(kg K)): gamma runs from
# 1.40 (Y = 0) to about 1.04 (Y = 1)
MIXTURE = Mixture.from_species(0.028965, 1005.0, 0.14228, 1650.0)
NX, NY = 32, 24
X0, X1, Y0, Y1 = 0.0, 1.6, 0.0, 0.9  # dx = 0.05 m, dy = 0.0375 m
STEPS = 10
CFL = 0.4

# Tolerance: the two codes perform the same IEEE operations (numba compiles without
# fastmath, so no reassociation or FMA contraction); they can differ only where an
# operation order differs (e.g. a commuted sum), i.e. by ~1e-16 relative per operation and
# ~1e-13 per step after the few hundred operations of a step, or where such a difference
# flips a branch (limiter case, HLLC side), and every branch switch here is continuous
# (MC/minmod/van Leer are continuous in (a, b); the HLLC flux is continuous across S_L = 0,
# S* = 0 and S_R = 0), so a flip also costs only round-off. After 10 steps 1e-11 of each
# variable's scale leaves two orders of margin and still catches any real scheme difference,
# which shows up at 1e-3 or more. (On x86-64 with numpy 2.4 / numba 0.68 the difference is
# in fact exactly zero in every case below.)
RTOL = 1e-11

PERIODIC = dict.fromkeys(("x_low", "x_high", "y_low", "y_high"), "periodic")
MIXED = {"x_low": "wall", "x_high": "outflow", "y_low": "outflow", "y_high": "wall"}


def _smooth(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, ...]:
    """Periodic smooth primitives (rho, u, v, p, Y) on [X0, X1] x [Y0, Y1]."""
    kx, ky = 2 * np.pi * X / (X1 - X0), 2 * np.pi * Y / (Y1 - Y0)
    rho = 1.1 + 0.3 * np.sin(kx) * np.cos(ky)
    u = 80.0 + 60.0 * np.cos(kx + 2 * ky)
    v = -50.0 + 70.0 * np.sin(2 * kx - ky)
    p = 1e5 * (1.0 + 0.25 * np.cos(kx) * np.sin(2 * ky))
    Yv = 0.3 + 0.25 * np.sin(kx + ky)
    return rho, u, v, p, Yv


def _riemann(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, ...]:
    """Four constant quadrants, three of them supersonic (|u| or |v| > c), lightly perturbed."""
    quadrants = {  # (x high?, y high?): (rho, u, v, p, Y); sound speeds ~310-420 m/s
        (False, False): (1.2, 800.0, 0.0, 1e5, 0.1),
        (True, False): (0.4, 0.0, 700.0, 2e4, 0.5),
        (False, True): (2.0, -750.0, -100.0, 3e5, 0.3),
        (True, True): (1.0, 50.0, -600.0, 1e5, 0.0),
    }
    hi_x, hi_y = X > 0.5 * (X0 + X1) + 0.013, Y > 0.5 * (Y0 + Y1) - 0.007
    fields = [np.zeros_like(X) for _ in range(5)]
    for (qx, qy), state in quadrants.items():
        mask = (hi_x == qx) & (hi_y == qy)
        for field, value in zip(fields, state, strict=True):
            field[mask] = value
    bump = 1.0 + 0.05 * np.sin(2 * np.pi * X / (X1 - X0)) * np.sin(4 * np.pi * Y / (Y1 - Y0))
    fields[0] *= bump
    fields[3] *= bump
    return tuple(fields)


STATES = {"smooth": _smooth, "riemann": _riemann}


def _conservative(rho, u, v, p, Yv) -> np.ndarray:
    g = MIXTURE.gamma(Yv)
    return np.array([rho, rho * u, rho * v, p / (g - 1.0) + 0.5 * rho * (u * u + v * v), rho * Yv])


def _pair(state, limiter, flux, integrator="ssp-rk2", boundaries=PERIODIC, dim=2):
    """The numba ``Gas`` and the ``NumpyGas`` of the same grid, scheme and initial state."""
    ny = NY if dim == 2 else 1
    grid = Grid(dim, NX, ny, X0, X1, Y0, Y1)
    bcs = {side: BoundaryCondition(kind) for side, kind in boundaries.items()}
    gas = Gas(grid, MIXTURE, bcs, flux=flux, reconstruction=limiter, integrator=integrator)
    base = numpy_gas.NumpyGas(
        NX,
        ny,
        grid.dx,
        grid.dy,
        MIXTURE.params,
        limiter=limiter,
        flux=flux,
        integrator=integrator,
        boundaries=boundaries,
        dim=dim,
    )
    X, Y = np.meshgrid(grid.x_centres, grid.y_centres)
    U = _conservative(*STATES[state](X, Y))
    gas.interior(gas.U)[...] = U
    base.interior(base.U)[...] = U
    return gas, base


def _run_and_compare(gas, base) -> None:
    initial = gas.interior(gas.U).copy()
    rate = gas.max_signal_rate()
    assert base.max_signal_rate() == pytest.approx(rate, rel=1e-14)
    dt = CFL / rate
    for _ in range(STEPS):
        gas.advance(dt)
        base.advance(dt)
    ref = gas.interior(gas.U)
    got = base.interior(base.U)
    assert np.all(np.isfinite(ref)) and np.all(ref[0] > 0.0)
    W = gas.interior(gas.update_primitives())
    assert np.all(W[3] > 0.0), "the test state must stay physical for the comparison to mean much"
    scale = np.abs(ref).max(axis=(1, 2))
    error = np.abs(got - ref).max(axis=(1, 2)) / scale
    assert np.all(error <= RTOL), f"relative max-norm differences per variable: {error}"
    change = np.abs(ref - initial).max(axis=(1, 2)) / scale
    assert np.all(change[[0, 3]] > 1e-4), "the flow must evolve for agreement to mean much"


FAST_PAIRS = {("first-order", "rusanov"), ("minmod", "hllc"), ("van-leer", "rusanov"),
              ("mc", "hllc")}  # fmt: skip
"""The (limiter, flux) pairs of the fast set: every limiter and every flux at least once.
Each pair is its own compiled stage kernel (about 15 s to compile), so the other four pairs
are in the slow set."""
SCHEMES = [
    pytest.param(limiter, flux, marks=() if (limiter, flux) in FAST_PAIRS else pytest.mark.slow)
    for limiter in numpy_gas.LIMITERS
    for flux in numpy_gas.FLUXES
]


@pytest.mark.parametrize("state", list(STATES))
@pytest.mark.parametrize(("limiter", "flux"), SCHEMES)
def test_agrees_with_numba_periodic(state: str, flux: str, limiter: str) -> None:
    _run_and_compare(*_pair(state, limiter, flux))


@pytest.mark.parametrize("state", list(STATES))
def test_agrees_with_numba_ssp_rk3(state: str) -> None:
    _run_and_compare(*_pair(state, "mc", "hllc", integrator="ssp-rk3"))


@pytest.mark.parametrize("state", list(STATES))
@pytest.mark.parametrize("flux", numpy_gas.FLUXES)
def test_agrees_with_numba_wall_and_outflow(state: str, flux: str) -> None:
    _run_and_compare(*_pair(state, "mc", flux, boundaries=MIXED))


@pytest.mark.parametrize("state", list(STATES))
def test_agrees_with_numba_1d(state: str) -> None:
    _run_and_compare(*_pair(state, "mc", "hllc", boundaries=PERIODIC, dim=1))


def test_riemann_state_takes_every_branch() -> None:
    """All four HLLC cases and all four MC cases occur on both face directions."""
    _, base = _pair("riemann", "mc", "hllc")
    W = base.update_primitives()
    for axis in (0, 1):
        n = 1 + axis
        wL, wR = base.face_states(axis)
        gL = numpy_gas.mixture_gamma(wL[4], base.thermo)
        gR = numpy_gas.mixture_gamma(wR[4], base.thermo)
        SL, SR, S_star, _, _ = numpy_gas.davis_speeds(wL, wR, gL, gR, n)
        subsonic = (SL < 0.0) & (SR > 0.0)
        cases = {
            "supersonic right-going (F_L)": SL >= 0.0,
            "supersonic left-going (F_R)": SR <= 0.0,
            "star left (F*_L)": subsonic & (S_star >= 0.0),
            "star right (F*_R)": subsonic & (S_star < 0.0),
        }
        for name, mask in cases.items():
            assert mask.sum() > 0, f"axis {axis}: no face in case {name}"

        Wd = W[:, base._rows, :] if axis == 0 else W.swapaxes(1, 2)[:, base._cols, :]
        d = np.diff(Wd, axis=-1)
        a, b = d[..., :-1], d[..., 1:]
        c = 0.5 * (a + b)
        same_sign = a * b > 0.0
        pick = np.argmin(np.stack([2 * np.abs(a), 2 * np.abs(b), np.abs(c)]), axis=0)
        assert (~same_sign).sum() > 0
        for k in range(3):
            assert (same_sign & (pick == k)).sum() > 0, f"axis {axis}: MC case {k} unused"
