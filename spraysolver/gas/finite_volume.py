"""Finite-volume operator: MUSCL face states, numerical flux, flux differences.

Semi-discrete form for cell (j, i) of widths dx, dy (Toro 2009, ch. 16):

    dU/dt = S - (F_{i+1/2} - F_{i-1/2}) / dx - (G_{j+1/2} - G_{j-1/2}) / dy

with ``F``, ``G`` the Euler (convective) face fluxes, plus with laminar transport the
diffusive face fluxes of ``gas.transport``, computed in the same face loop.

One kernel serves both directions and both dimensions: the face loop takes the axis as an
argument, and a stage walks the grid row by row, computing the x faces of a row and a ring
of two y-face rows, then applying the Runge-Kutta update to that row in the same pass (no
separate right-hand-side array goes through memory). Each cell adds the *difference* of its
low and high face fluxes, so a state uniform along y contributes exactly zero (a 1D problem
run in 2D reproduces the 1D result bit for bit) and the sum over a periodic domain
telescopes.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from spraysolver.gas.models import FLUX, RECONSTRUCTION, TRANSPORT, TRANSPORT_INVISCID
from spraysolver.gas.reconstruction import limited_slope
from spraysolver.gas.riemann import numerical_flux
from spraysolver.gas.thermo import mixture_gamma, mixture_gamma_h
from spraysolver.gas.transport import diffusive_flux
from spraysolver.grid import Geometry
from spraysolver.jit import kernel
from spraysolver.materials.film import as_tuples


@kernel(inline="always")
def _face_values(wLL, wL, wR, wRR, limiter):
    """MUSCL values on the two sides of the face between cells L and R."""
    d = wR - wL
    return (
        wL + 0.5 * limited_slope(limiter, wL - wLL, d),
        wR - 0.5 * limited_slope(limiter, d, wRR - wR),
    )


@kernel(inline="always")
def _face_row(W, axis, j, i0, n_faces, thermo, out, limiter, flux, transport, lam):
    """Fluxes through ``n_faces`` consecutive faces normal to ``axis`` into ``out[5, :]``.

    Face ``f`` lies between cell L = ``(j - dj, i0 + f - di)`` and R = ``(j, i0 + f)``. The
    loop runs along x over unit-stride row views for both axes, so it vectorises once the
    model codes ``limiter``, ``flux`` and ``transport`` are compile-time constants. With
    laminar transport (``gas.transport``) the diffusive flux is added in the same loop;
    ``lam = (inv_dn, inv_dt, tangential, fuel, carrier)``: the inverse cell widths normal
    and tangential to the face, 1 where a tangential direction exists (2D) and 0 in 1D
    (the tangential rows are then the cells' own: zero tangential derivatives), and the
    property tuples of ``transport.diffusive_flux``.
    """
    di = 1 - axis
    dj = axis
    i_un = 1 + axis  # normal velocity component
    i_ut = 2 - axis  # tangential
    r0, r1, r2, r3 = _stencil_rows(W[0], j, dj, di, i0)
    n0, n1, n2, n3 = _stencil_rows(W[i_un], j, dj, di, i0)
    t0, t1, t2, t3 = _stencil_rows(W[i_ut], j, dj, di, i0)
    p0, p1, p2, p3 = _stencil_rows(W[3], j, dj, di, i0)
    y0, y1, y2, y3 = _stencil_rows(W[4], j, dj, di, i0)
    f_mass, f_un, f_ut, f_energy, f_vapour = out[0], out[i_un], out[i_ut], out[3], out[4]
    inv_dn, inv_dt, tangential, fuel, carrier = lam
    s = tangential  # offset of the tangential neighbours (0 in 1D)
    nLp, nLm, nRp, nRm = _tangent_rows(W[i_un], j, dj, di, i0, s)
    tLp, tLm, tRp, tRm = _tangent_rows(W[i_ut], j, dj, di, i0, s)
    quarter_inv_dt = 0.25 * inv_dt
    for f in range(n_faces):
        rL, rR = _face_values(r0[f], r1[f], r2[f], r3[f], limiter)
        unL, unR = _face_values(n0[f], n1[f], n2[f], n3[f], limiter)
        utL, utR = _face_values(t0[f], t1[f], t2[f], t3[f], limiter)
        pL, pR = _face_values(p0[f], p1[f], p2[f], p3[f], limiter)
        YL, YR = _face_values(y0[f], y1[f], y2[f], y3[f], limiter)
        gL, hL = mixture_gamma_h(YL, thermo)
        gR, hR = mixture_gamma_h(YR, thermo)
        F = numerical_flux(flux, (rL, unL, utL, pL, YL, gL, hL), (rR, unR, utR, pR, YR, gR, hR))
        f_mass[f] = F[0]
        if transport == TRANSPORT_INVISCID:
            f_un[f] = F[1]
            f_ut[f] = F[2]
            f_energy[f] = F[3]
            f_vapour[f] = F[4]
        else:
            dun_dt = ((nLp[f] - nLm[f]) + (nRp[f] - nRm[f])) * quarter_inv_dt
            dut_dt = ((tLp[f] - tLm[f]) + (tRp[f] - tRm[f])) * quarter_inv_dt
            cell_L = (r1[f], n1[f], t1[f], p1[f], y1[f])
            cell_R = (r2[f], n2[f], t2[f], p2[f], y2[f])
            D = diffusive_flux(cell_L, cell_R, dun_dt, dut_dt, inv_dn, thermo, fuel, carrier)
            f_un[f] = F[1] + D[0]
            f_ut[f] = F[2] + D[1]
            f_energy[f] = F[3] + D[2]
            f_vapour[f] = F[4] + D[3]


@cache
def stage_kernel(reconstruction: str, flux: str, transport: str = "inviscid"):
    """The compiled Runge-Kutta stage for one reconstruction, flux and gas transport
    (registries ``RECONSTRUCTION``, ``FLUX``, ``TRANSPORT`` of ``gas.models``: the inviscid
    kernel compiles no diffusive code).

    Each pair gets its own kernel, built on first use and cached on disk. The model codes
    are closure constants (plain integers, so the on-disk cache recognises the kernel in a
    new process), the model branches fold away at compile time and nothing is dispatched
    inside the face loop, which is what lets LLVM vectorise it (see ``spraysolver.jit``).
    """
    limiter = RECONSTRUCTION.code(reconstruction)
    flux_code = FLUX.code(flux)
    transport_code = TRANSPORT.code(transport)

    @kernel
    def advance_stage(W, U, U0, S, a, b, dt, wdt, xb, yb, g, thermo, fuel, carrier, first, end):
        """One SSP-RK stage on the interior cell rows ``first:end``:
        ``U <- a U0 + b (U + dt L(U))``, with
        ``L = S - (F_{i+1/2} - F_{i-1/2})/dx - (G_{j+1/2} - G_{j-1/2})/dy``.

        The fluxes this stage applies at the boundary faces are accumulated as
        ``xb[k, j, side] += wdt F_k`` (x faces of interior row ``j``, side 0 low, 1 high)
        and ``yb[k, side, i] += wdt G_k`` (y faces of interior column ``i``; untouched in
        1D), with ``wdt`` the stage's weight in the step times ``dt``
        (``Gas.stage_weights``): summed over a step's stages they are the time integral of
        the boundary flux that the step's update applied, per unit face area. Each band
        writes only its own rows, the first band the low y faces and the last the high.

        ``W`` holds the primitives of ``U`` with filled ghost cells (``U`` itself is only
        read at the cell being updated, so updating in place is safe). ``g`` is the grid
        bundle (``Grid.geometry``; ``inv_dy = 0`` means 1D: no y faces). ``fuel``,
        ``carrier``: the property arrays of the laminar fluxes (``Fuel.params``,
        ``Carrier.params``, of their full lengths also when unused, inviscid), read into
        tuples once per call (``materials.film.as_tuples``): passed as arrays to the property
        kernels in the face loop, their reference counting would keep the loop scalar.

        A band of rows has its own face buffers (the x faces of the current row and a ring
        of two y-face rows) and computes the y faces below its first row itself, so bands
        run on separate threads (``threads.run_pieces``). A face flux is a function of the
        primitives around it only: every cell gets the same numbers whatever the bands.
        """
        inv_dx, inv_dy, gx, gy, nx = g.inv_dx, g.inv_dy, g.gx, g.gy, g.nx
        two_d = inv_dy != 0.0
        dj = 1 if two_d else 0
        fuel_t, carrier_t = as_tuples(fuel, carrier)
        x_lam = (inv_dx, inv_dy, dj, fuel_t, carrier_t)
        y_lam = (inv_dy, inv_dx, 1, fuel_t, carrier_t)
        bufs = np.empty((3, 5, nx + 1))
        xf = bufs[0]
        for r in range(first, end + dj):
            if two_d:  # y faces between cell rows r - 1 and r
                _face_row(
                    W, 1, gy + r, gx, nx, thermo, bufs[1 + r % 2], limiter, flux_code,
                    transport_code, y_lam,
                )  # fmt: skip
                if r == 0 or r == g.ny:  # a boundary row of y faces
                    side = 0 if r == 0 else 1
                    for k in range(5):
                        for c in range(nx):
                            yb[k, side, c] += wdt * bufs[1 + r % 2, k, c]
            jc = r - dj  # the cell row whose faces are all known now
            if jc < first:
                continue
            j = gy + jc
            _face_row(W, 0, j, gx, nx + 1, thermo, xf, limiter, flux_code, transport_code, x_lam)
            for k in range(5):
                xb[k, jc, 0] += wdt * xf[k, 0]
                xb[k, jc, 1] += wdt * xf[k, nx]
            y_lo, y_hi = bufs[1 + (r - 1) % 2], bufs[1 + r % 2]
            for k in range(5):
                x_flux, y_low, y_high = xf[k], y_lo[k], y_hi[k]
                Uk, U0k, Sk = U[k, j, gx:], U0[k, j, gx:], S[k, j, gx:]
                for c in range(nx):
                    rate = Sk[c] + (x_flux[c] - x_flux[c + 1]) * inv_dx
                    if two_d:
                        rate += (y_low[c] - y_high[c]) * inv_dy
                    Uk[c] = a * U0k[c] + b * (Uk[c] + dt * rate)

    return advance_stage


@kernel(inline="always")
def _tangent_rows(A, j, dj, di, i0, s):
    """Row views of ``A`` at the tangential neighbours (offset ``s`` along the face) of the
    L and R cells of the first face of a row: ``(L+, L-, R+, R-)``; ``s = 0`` gives the
    cells' own rows."""
    return (
        A[j - dj + s * di, i0 - di + s * dj :],
        A[j - dj - s * di, i0 - di - s * dj :],
        A[j + s * di, i0 + s * dj :],
        A[j - s * di, i0 - s * dj :],
    )


@kernel(inline="always")
def _stencil_rows(A, j, dj, di, i0):
    """Row views of ``A`` starting at the LL, L, R and RR cells of the first face of a row."""
    return (
        A[j - 2 * dj, i0 - 2 * di :],
        A[j - dj, i0 - di :],
        A[j, i0:],
        A[j + dj, i0 + di :],
    )


@kernel
def copy_state(source: np.ndarray, target: np.ndarray, first: int, end: int) -> None:
    """``target[...] = source`` for the rows ``first:end`` of the ``nvar * rows`` rows of two
    ``(nvar, rows, cols)`` arrays (the Runge-Kutta ``U0 <- U`` of every step, by pieces)."""
    rows, cols = source.shape[1], source.shape[2]
    for n in range(first, end):
        k, j = n // rows, n % rows
        for i in range(cols):
            target[k, j, i] = source[k, j, i]


@kernel
def max_signal_rate(U: np.ndarray, thermo: np.ndarray, g: Geometry) -> float:
    """max over cells of ``(|u| + c)/dx + (|v| + c)/dy`` (s-1), from the conservative state
    ``U`` on the grid ``g`` (``inv_dy = 0`` in 1D). NaN if any cell is non-finite or has
    ``rho <= 0`` or ``p <= 0``.

    The explicit step of the unsplit scheme is stable for ``dt * rate <= CFL <= 1``.
    """
    inv_dx, inv_dy, gx, gy, nx, ny = g.inv_dx, g.inv_dy, g.gx, g.gy, g.nx, g.ny
    rate = 0.0
    for j in range(gy, gy + ny):
        for i in range(gx, gx + nx):
            rho = U[0, j, i]
            u = U[1, j, i] / rho
            v = U[2, j, i] / rho
            gamma = mixture_gamma(U[4, j, i] / rho, thermo)
            p = (gamma - 1.0) * (U[3, j, i] - 0.5 * rho * (u * u + v * v))
            c = math.sqrt(gamma * p / rho)
            r = (abs(u) + c) * inv_dx + (abs(v) + c) * inv_dy
            if not (rho > 0.0 and p > 0.0 and math.isfinite(r)):
                return math.nan  # a blown-up or unphysical cell; the caller reports it
            rate = max(rate, r)
    return rate
