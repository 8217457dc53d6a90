"""Plain-NumPy implementation of the spraysolver gas scheme, the baseline of ``bench gas``.

What it is
    A whole-array (vectorised) NumPy version of exactly the scheme of
    ``spraysolver.gas.solver.Gas``: no numba, no spraysolver kernels, no Python loop over
    cells. Every operation acts on slices of the ghosted arrays, branches are ``np.where``
    selections, and the arithmetic of each cell and face is written in the same order as the
    numba kernels, so both codes agree to round-off (``tests/unit/test_numpy_baseline.py``).

Why it exists
    ``spraysolver bench gas`` reports the speed-up of the numba solver over what a competent
    NumPy programmer would write for the same numerics (the ratio numba / numpy of cell
    updates per second). The baseline is meant to be honest: arrays are allocated once where
    that is natural, no work is done twice, and nothing is slowed down on purpose.

The scheme (all of it as in ``spraysolver.gas``)
    - State: conservative ``U = (rho, rho u, rho v, rho E, rho Y)`` of shape
      ``(5, ny + 2 g, nx + 2 g)`` with ``g = 2`` ghost layers (x is the last axis); in 1D one
      row and no ghost rows. Two calorically perfect species mixed by Dalton's law,
      ``thermo = [R_c, cv_c, R_v, cv_v]``, ``R(Y) = (1-Y) R_c + Y R_v``,
      ``cv(Y) = (1-Y) cv_c + Y cv_v``, ``gamma(Y) = 1 + R(Y)/cv(Y)``
      (Poinsot & Veynante, *Theoretical and Numerical Combustion*, ch. 1).
    - Ghost cells of the primitives ``W = (rho, u, v, p, Y)``: periodic, slip wall (mirror,
      normal velocity negated) or outflow (zero gradient); x sides first over the interior
      rows, then y sides over every column (Toro 2009, section 14.2).
    - MUSCL reconstruction of the primitives (van Leer 1979), ``w_{i -+ 1/2} = w_i -+ s_i/2``
      with the limited slope ``s_i = phi(w_i - w_{i-1}, w_{i+1} - w_i)``: monotonized central
      (van Leer 1977), minmod (Roe 1986), van Leer's harmonic limiter (1974), or first order.
    - Face flux: HLLC (Toro, Spruce & Speares 1994; Toro 2009, section 10.4) with the wave
      speed estimates of Davis (1988), or Rusanov (1961).
    - Unsplit semi-discretisation ``dU/dt = -(F_{i+1/2} - F_{i-1/2})/dx - (G_{j+1/2} -
      G_{j-1/2})/dy``, advanced by SSP Runge-Kutta in Shu-Osher form (Gottlieb & Shu 1998):
      SSP-RK2 (Heun) or SSP-RK3.

Run as a script for a quick throughput figure of this baseline alone::

    python benchmarks/numpy_gas.py 256 256 --steps 5
"""

from __future__ import annotations

import argparse
import time

import numpy as np

GHOST = 2
"""Ghost layers per side, as ``spraysolver.grid.GHOST_CELLS``."""

LIMITERS = ("first-order", "minmod", "van-leer", "mc")
FLUXES = ("hllc", "rusanov")
INTEGRATORS: dict[str, tuple[tuple[float, float], ...]] = {
    "ssp-rk2": ((0.0, 1.0), (0.5, 0.5)),
    "ssp-rk3": ((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0)),
}
"""Shu-Osher stage coefficients ``(a_s, b_s)``: ``U <- a_s U^n + b_s (U + dt L(U))``."""

BOUNDARY_KINDS = ("periodic", "wall", "outflow")
SIDES = ("x_low", "x_high", "y_low", "y_high")


def mixture_gamma(Y: np.ndarray, thermo: np.ndarray) -> np.ndarray:
    """gamma(Y) = 1 + R(Y)/cv(Y) for ``thermo = [R_c, cv_c, R_v, cv_v]``."""
    R = (1.0 - Y) * thermo[0] + Y * thermo[2]
    cv = (1.0 - Y) * thermo[1] + Y * thermo[3]
    return 1.0 + R / cv


# --- slope limiters: phi(a, b) elementwise ------------------------------------------------


def minmod(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smaller magnitude when signs agree, else 0."""
    return np.where(a * b <= 0.0, 0.0, np.where(np.abs(a) < np.abs(b), a, b))


def van_leer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2ab/(a+b) when ab > 0, else 0."""
    ab = a * b
    return np.where(ab <= 0.0, 0.0, 2.0 * ab / (a + b))


def monotonized_central(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """minmod(2a, 2b, (a+b)/2)."""
    c = 0.5 * (a + b)
    m = np.minimum(np.minimum(2.0 * np.abs(a), 2.0 * np.abs(b)), np.abs(c))
    return np.where(a * b <= 0.0, 0.0, np.where(c > 0.0, m, -m))


SLOPES = {"minmod": minmod, "van-leer": van_leer, "mc": monotonized_central}


# --- fluxes on stacked face states ----------------------------------------------------------
#
# A face state is an array ``w`` of shape (5, ...) in the variable order of ``W``
# (rho, u, v, p, Y); ``n`` and ``t`` are the indices of the normal and tangential velocity
# (1, 2 for x faces; 2, 1 for y faces). Fluxes come back in the variable order of ``U``.


def physical_flux(w: np.ndarray, g: np.ndarray, n: int, t: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact Euler flux normal to the face and the total energy ``rho E`` of one side."""
    r, un, ut, p, Y = w[0], w[n], w[t], w[3], w[4]
    E = p / (g - 1.0) + 0.5 * r * (un * un + ut * ut)
    m = r * un
    F = np.empty_like(w)
    F[0] = m
    F[n] = m * un + p
    F[t] = m * ut
    F[3] = un * (E + p)
    F[4] = m * Y
    return F, E


def davis_speeds(
    wL: np.ndarray, wR: np.ndarray, gL: np.ndarray, gR: np.ndarray, n: int
) -> tuple[np.ndarray, ...]:
    """HLLC wave speeds ``S_L, S_R, S*`` and ``a_K = rho_K (S_K - u_K)`` (Toro eq. 10.37)."""
    rL, unL, pL = wL[0], wL[n], wL[3]
    rR, unR, pR = wR[0], wR[n], wR[3]
    cL = np.sqrt(gL * pL / rL)
    cR = np.sqrt(gR * pR / rR)
    SL = np.minimum(unL - cL, unR - cR)
    SR = np.maximum(unL + cL, unR + cR)
    aL = rL * (SL - unL)
    aR = rR * (SR - unR)
    S_star = (pR - pL + unL * aL - unR * aR) / (aL - aR)
    return SL, SR, S_star, aL, aR


def hllc_flux(wL: np.ndarray, wR: np.ndarray, gL: np.ndarray, gR: np.ndarray, n: int, t: int):
    """HLLC flux: F_L if S_L >= 0, F_R if S_R <= 0, else F*_K with K = L if S* >= 0 else R.

    The star flux ``F*_K = F_K + S_K (U*_K - U_K)`` (Toro eq. 10.38-10.39) is evaluated once,
    on the side K picked per face, instead of on both sides.
    """
    FL, EL = physical_flux(wL, gL, n, t)
    FR, ER = physical_flux(wR, gR, n, t)
    SL, SR, S_star, aL, aR = davis_speeds(wL, wR, gL, gR, n)
    left = S_star >= 0.0
    w = np.where(left, wL, wR)
    F = np.where(left, FL, FR)
    E = np.where(left, EL, ER)
    S = np.where(left, SL, SR)
    a = np.where(left, aL, aR)
    r, un, ut, p, Y = w[0], w[n], w[t], w[3], w[4]
    factor = a / (S - S_star)
    e_star = E / r + (S_star - un) * (S_star + p / a)
    F_star = np.empty_like(F)
    F_star[0] = F[0] + S * (factor - r)
    F_star[n] = F[n] + S * (factor * S_star - r * un)
    F_star[t] = F[t] + S * (factor * ut - r * ut)
    F_star[3] = F[3] + S * (factor * e_star - E)
    F_star[4] = F[4] + S * (factor * Y - r * Y)
    return np.where(SL >= 0.0, FL, np.where(SR <= 0.0, FR, F_star))


def rusanov_flux(wL: np.ndarray, wR: np.ndarray, gL: np.ndarray, gR: np.ndarray, n: int, t: int):
    """Local Lax-Friedrichs flux (F_L + F_R)/2 - s_max (U_R - U_L)/2."""
    FL, EL = physical_flux(wL, gL, n, t)
    FR, ER = physical_flux(wR, gR, n, t)
    cL = np.sqrt(gL * wL[3] / wL[0])
    cR = np.sqrt(gR * wR[3] / wR[0])
    s = np.maximum(np.abs(wL[n]) + cL, np.abs(wR[n]) + cR)
    # conservative jump U_R - U_L: (rho, rho u, rho v, rho E, rho Y)
    dU = np.empty_like(wL)
    dU[0] = wR[0] - wL[0]
    dU[1] = wR[0] * wR[1] - wL[0] * wL[1]
    dU[2] = wR[0] * wR[2] - wL[0] * wL[2]
    dU[3] = ER - EL
    dU[4] = wR[0] * wR[4] - wL[0] * wL[4]
    return 0.5 * (FL + FR) - 0.5 * s * dU


FLUX_FUNCTIONS = {"hllc": hllc_flux, "rusanov": rusanov_flux}


# --- ghost cells ------------------------------------------------------------------------------


def _fill_side(A: np.ndarray, rows: slice, n: int, kind: str, high: bool, normal: int) -> None:
    """Fill the ghost columns of ``A[:, rows, :]`` on one side; ``A`` has that axis last."""
    g = GHOST
    ghost = slice(g + n, None) if high else slice(0, g)
    if kind == "periodic":
        src = slice(g, 2 * g) if high else slice(n, n + g)
    elif kind == "wall":
        hi = g + n
        src = slice(hi - 1, hi - g - 1, -1) if high else slice(2 * g - 1, g - 1, -1)
    else:  # outflow
        src = slice(g + n - 1, g + n) if high else slice(g, g + 1)
    A[:, rows, ghost] = A[:, rows, src]
    if kind == "wall":
        A[normal, rows, ghost] *= -1.0


class NumpyGas:
    """Two-species gas on a uniform ``nx`` by ``ny`` grid, advanced with NumPy array code.

    ``U`` has the layout of ``spraysolver.gas.solver.Gas.U``; fill its interior and call
    ``advance(dt)``. ``boundaries`` is one kind for every side or a dict ``side -> kind``
    over ``x_low, x_high, y_low, y_high`` with kinds ``periodic``, ``wall``, ``outflow``.
    ``dim=1`` gives the 1D layout (``ny = 1``, no ghost rows, no y fluxes).
    """

    def __init__(
        self,
        nx: int,
        ny: int,
        dx: float,
        dy: float,
        thermo: np.ndarray,
        limiter: str = "mc",
        flux: str = "hllc",
        integrator: str = "ssp-rk2",
        boundaries: str | dict[str, str] = "periodic",
        dim: int = 2,
    ) -> None:
        if limiter not in LIMITERS or flux not in FLUXES or integrator not in INTEGRATORS:
            raise ValueError(f"unknown scheme {limiter!r}, {flux!r}, {integrator!r}")
        if dim == 1 and ny != 1:
            raise ValueError("a 1D grid has ny = 1")
        if isinstance(boundaries, str):
            boundaries = dict.fromkeys(SIDES, boundaries)
        if any(boundaries[s] not in BOUNDARY_KINDS for s in SIDES[: 2 * dim]):
            raise ValueError(f"boundary kinds must be in {BOUNDARY_KINDS}")
        self.nx, self.ny, self.dx, self.dy, self.dim = nx, ny, dx, dy, dim
        self.thermo = np.asarray(thermo, dtype=float)
        self.slope = SLOPES.get(limiter)  # None: first order
        self.flux = FLUX_FUNCTIONS[flux]
        self.stages = INTEGRATORS[integrator]
        self.boundaries = boundaries
        self.gx, self.gy = GHOST, GHOST if dim == 2 else 0
        shape = (5, ny + 2 * self.gy, nx + 2 * self.gx)
        self.U = np.zeros(shape)
        self.W = np.zeros(shape)
        self._U0 = np.zeros(shape)
        self._dU = np.zeros((5, ny, nx))
        self._rows = slice(self.gy, self.gy + ny)
        self._cols = slice(self.gx, self.gx + nx)

    def interior(self, A: np.ndarray) -> np.ndarray:
        """View of the interior cells of a ghosted ``(5, rows, cols)`` array."""
        return A[:, self._rows, self._cols]

    def update_primitives(self) -> np.ndarray:
        """``W = (rho, u, v, p, Y)`` from ``U`` in the interior, then the ghost cells."""
        U = self.interior(self.U)
        W = self.interior(self.W)
        rho = U[0]
        inv_rho = 1.0 / rho
        np.multiply(U[1], inv_rho, out=W[1])
        np.multiply(U[2], inv_rho, out=W[2])
        np.multiply(U[4], inv_rho, out=W[4])
        u, v, Y = W[1], W[2], W[4]
        W[0] = rho
        W[3] = (mixture_gamma(Y, self.thermo) - 1.0) * (U[3] - 0.5 * rho * (u * u + v * v))
        self._fill_ghosts()
        return self.W

    def _fill_ghosts(self) -> None:
        bc = self.boundaries
        _fill_side(self.W, self._rows, self.nx, bc["x_low"], False, 1)
        _fill_side(self.W, self._rows, self.nx, bc["x_high"], True, 1)
        if self.dim == 2:
            Wy = self.W.swapaxes(1, 2)
            every = slice(None)
            _fill_side(Wy, every, self.ny, bc["y_low"], False, 2)
            _fill_side(Wy, every, self.ny, bc["y_high"], True, 2)

    def face_states(self, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """MUSCL states ``(w_L, w_R)`` on the faces normal to ``axis`` (0 = x, 1 = y).

        Shapes ``(5, ny, nx + 1)`` for x faces, ``(5, nx, ny + 1)`` for y faces (the face
        index last). Uses the current ``W`` (ghosts filled).
        """
        if axis == 0:
            Wd = self.W[:, self._rows, :]
        else:
            Wd = self.W.swapaxes(1, 2)[:, self._cols, :]
        wL = Wd[..., 1:-2]  # cells left of faces 0..n
        wR = Wd[..., 2:-1]
        if self.slope is None:
            return wL, wR
        d = Wd[..., 1:] - Wd[..., :-1]  # d[k] = w[k+1] - w[k]
        s = self.slope(d[..., :-1], d[..., 1:])  # slopes of cells 1 .. n + 2
        s *= 0.5
        return wL + s[..., :-1], wR - s[..., 1:]

    def rhs(self) -> np.ndarray:
        """dU/dt = -div F in the interior cells, shape ``(5, ny, nx)`` (a reused array)."""
        self.update_primitives()
        dU = self._dU
        with np.errstate(divide="ignore", invalid="ignore"):  # in branches np.where discards
            for axis, inv_h in ((0, 1.0 / self.dx), (1, 1.0 / self.dy))[: self.dim]:
                n, t = 1 + axis, 2 - axis
                wL, wR = self.face_states(axis)
                gL = mixture_gamma(wL[4], self.thermo)
                gR = mixture_gamma(wR[4], self.thermo)
                F = self.flux(wL, wR, gL, gR, n, t)
                diff = F[..., :-1] - F[..., 1:]
                diff *= inv_h
                if axis == 0:
                    dU[...] = diff
                else:
                    dU += diff.swapaxes(1, 2)
        return dU

    def max_signal_rate(self) -> float:
        """max over cells of ``(|u| + c)/dx + (|v| + c)/dy`` (s-1; no y term in 1D)."""
        W = self.interior(self.update_primitives())
        c = np.sqrt(mixture_gamma(W[4], self.thermo) * W[3] / W[0])
        rate = (np.abs(W[1]) + c) * (1.0 / self.dx)
        if self.dim == 2:
            rate += (np.abs(W[2]) + c) * (1.0 / self.dy)
        return float(rate.max())

    def advance(self, dt: float) -> None:
        """One SSP Runge-Kutta step of ``dt`` seconds: ``U <- a U^n + b (U + dt L(U))``."""
        U = self.interior(self.U)
        U0 = self.interior(self._U0)
        np.copyto(U0, U)
        for a, b in self.stages:
            dU = self.rhs()
            dU *= dt
            U += dU
            if b != 1.0:
                U *= b
            if a != 0.0:
                U += a * U0


def _main() -> None:
    parser = argparse.ArgumentParser(description="throughput of the NumPy gas baseline")
    parser.add_argument("nx", type=int, nargs="?", default=256)
    parser.add_argument("ny", type=int, nargs="?", default=256)
    parser.add_argument("--steps", type=int, default=5)
    args = parser.parse_args()
    nx, ny = args.nx, args.ny
    thermo = np.array([287.0, 718.0, 58.6, 1590.0])
    gas = NumpyGas(nx, ny, 1.0 / nx, 1.0 / ny, thermo)
    x = (np.arange(nx) + 0.5) / nx
    y = (np.arange(ny) + 0.5) / ny
    X, Y = np.meshgrid(x, y)
    rho = 1.0 + 0.2 * np.sin(2 * np.pi * X) * np.cos(2 * np.pi * Y)
    u, v, p, Yv = 30.0 + 0 * X, -20.0 + 0 * X, 1e5 + 0 * X, 0.1 + 0.05 * np.sin(2 * np.pi * Y)
    g = mixture_gamma(Yv, thermo)
    U = gas.interior(gas.U)
    U[:] = rho, rho * u, rho * v, p / (g - 1.0) + 0.5 * rho * (u * u + v * v), rho * Yv
    dt = 0.4 / gas.max_signal_rate()
    gas.advance(dt)  # warm-up
    start = time.perf_counter()
    for _ in range(args.steps):
        gas.advance(dt)
    seconds = time.perf_counter() - start
    print(f"NumpyGas {nx}x{ny}: {nx * ny * args.steps / seconds:.3e} cell updates per second")


if __name__ == "__main__":
    _main()
