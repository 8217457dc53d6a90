"""One fused pass over the parcels: gas -> parcel interpolation, droplet step, deposition, move.

For each live parcel ``p`` (Crowe, Sharma & Stock 1977, the particle-source-in-cell method):

1. the gas state at the parcel's sampling position (its position ``x_n``, or with
   ``midpoint`` the predicted midpoint ``x_n + u_n dt/2`` of its path, wrapped across
   periodic sides), ``rho, u, v, p, Y`` interpolated from the primitive array
   ``W`` (ghosts filled) with the chosen ``INTERPOLATIONS`` stencil, and
   ``T = p / (rho R(Y))`` with the mixture gas constant of ``spraysolver.gas.thermo``;
2. ``spray.droplet.droplet_step`` over ``dt`` with that gas state held fixed;
3. the parcel's exchanges (droplet exchanges times ``count``: evaporated mass, momentum and
   total energy given to the gas) deposited at the sampling position with
   the chosen ``DEPOSITIONS`` kernel, as volumetric rates ``amount / (V dt)`` into the gas
   source array ``S`` (layout of ``Gas.source``: mass to ``rho`` and to ``rho Y``, momentum
   to ``rho u`` and ``rho v``, energy to ``rho E``);
4. the position advanced with the mean of the old and new velocities,
   ``x += (u_n + u_{n+1}) dt / 2`` (boundaries are applied afterwards by
   ``Parcels.apply_boundaries``).

Sampling and depositing at the midpoint makes the step second order in time along the
path (the sources sit where the parcel was on average during the step); at ``x_n`` it is
first order (the ``lie`` splitting of ``spraysolver.coupling.exchange``).

A droplet that evaporates completely hands over everything it carried and its parcel is
marked ``DEAD`` (``Parcels.compact`` removes it). Every deposition kernel conserves what it
is given, so the gas receives exactly what the parcels lose: summed over cells,
``S V dt`` equals the parcel exchanges to round-off.

One kernel serves every (interpolation, deposition) pair, the codes being arguments: the
compilation (the droplet models inlined make it long) is paid once, not once per pair.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from spraysolver.coupling.deposition import DEPOSITIONS, PERIODIC, deposit_parcel
from spraysolver.coupling.interpolation import INTERPOLATIONS, gather, stencil
from spraysolver.jit import kernel
from spraysolver.spray.droplet import droplet_step
from spraysolver.spray.parcels import ALIVE, DEAD


def parcel_step_kernel(interpolation: str, deposition: str):
    """The fused parcel step for one interpolation and one deposition kernel: ``parcel_step``
    with their codes bound (one compiled kernel serves every pair; the per-parcel branch on
    the codes is the same for every parcel, so it is predicted and costs nothing next to the
    droplet step)."""
    return partial(parcel_step, INTERPOLATIONS[interpolation], DEPOSITIONS[deposition])


@kernel
def parcel_step(
    method, kind, W, thermo, S, inv_volume_dt,
    x0, y0, inv_dx, inv_dy, gx, gy, nx, ny, bc, hx, hy,
    x, y, u, v, d, T, count, status,
    dt, fuel, carrier, codes, d2_rate, midpoint, lifetime_floor,
):  # fmt: skip
    """Advance every ``ALIVE`` parcel by ``dt`` (s) and add its exchanges to ``S``.

    ``method``, ``kind``: ``INTERPOLATIONS`` and ``DEPOSITIONS`` codes;
    ``W`` (5, rows, cols) gas primitives with ghosts; ``thermo`` the mixture constants
    ``[R_c, cv_c, R_v, cv_v]``; ``S`` (5, rows, cols) source rates (added to, not
    overwritten); ``inv_volume_dt = 1/(V dt)`` (m-3 s-1); grid arguments as
    ``coupling.interpolation.grid_arguments``; ``bc`` deposition boundary codes;
    ``hx, hy`` Epanechnikov half-widths (cells). Parcel arrays are updated in place.

    Returns the shortest remaining droplet lifetime (s) extrapolated with the d2-law
    from this step, ``dt d_new^2 / (d_n^2 - d_new^2)``, over the shrinking droplets whose
    lifetime is at least ``lifetime_floor`` (s; ``inf`` if there are none). Droplets
    about to vanish are left out so that a step limit built on it cannot shrink the
    step without bound as they vanish.
    """
    two_d = inv_dy != 0.0
    x_wrap = bc[0] == PERIODIC
    y_wrap = two_d and bc[2] == PERIODIC
    length_x = nx / inv_dx
    length_y = ny / inv_dy if two_d else 0.0
    lifetime = np.inf
    for p in range(x.shape[0]):
        if status[p] != ALIVE or not d[p] > 0.0:
            continue
        x_n, y_n = x[p], y[p]
        px, py = x_n, y_n
        if midpoint:
            px = wrap(x_n + 0.5 * dt * u[p], x0, length_x, x_wrap)
            if two_d:
                py = wrap(y_n + 0.5 * dt * v[p], y0, length_y, y_wrap)
        j0, j1, i0, i1, wy, wx = stencil(method, px, py, x0, y0, inv_dx, inv_dy, gx, gy,
                                         nx, ny)  # fmt: skip
        rho_g = gather(W[0], j0, j1, i0, i1, wy, wx)
        u_g = gather(W[1], j0, j1, i0, i1, wy, wx)
        v_g = gather(W[2], j0, j1, i0, i1, wy, wx)
        p_g = gather(W[3], j0, j1, i0, i1, wy, wx)
        Y_g = gather(W[4], j0, j1, i0, i1, wy, wx)
        T_g = p_g / (rho_g * ((1.0 - Y_g) * thermo[0] + Y_g * thermo[2]))
        u_n, v_n, d_n = u[p], v[p], d[p]
        res = droplet_step(u_n, v_n, d_n, T[p], rho_g, u_g, v_g, T_g, p_g, Y_g, dt,
                           fuel, carrier, codes, d2_rate)  # fmt: skip
        n = count[p]
        mass = n * res[4] * inv_volume_dt
        amounts = (mass, n * res[5] * inv_volume_dt, n * res[6] * inv_volume_dt,
                   n * res[7] * inv_volume_dt, mass)  # fmt: skip
        # components rho, rho u, rho v, rho E, rho Y; the weights are computed once
        deposit_parcel(kind, S, amounts, px, py, x0, y0, inv_dx, inv_dy, gx, gy, nx, ny,
                       bc, hx, hy)  # fmt: skip
        u[p], v[p], d[p], T[p] = res[0], res[1], res[2], res[3]
        x[p] = x_n + 0.5 * (u_n + res[0]) * dt
        if two_d:
            y[p] = y_n + 0.5 * (v_n + res[1]) * dt
        d_new = res[2]
        if not d_new > 0.0:
            status[p] = DEAD
        elif d_new < d_n:
            remaining = dt * d_new * d_new / ((d_n - d_new) * (d_n + d_new))
            if remaining >= lifetime_floor:
                lifetime = min(lifetime, remaining)
    return lifetime



@kernel(inline="always")
def wrap(s, origin, length, periodic):
    """Coordinate ``s`` (m) brought back into ``[origin, origin + length)`` across a periodic
    axis (a parcel moves less than one domain length per step); unchanged otherwise (the
    coupling kernels clamp positions outside a non-periodic domain to its edge)."""
    if periodic:
        if s < origin:
            s += length
        elif s >= origin + length:
            s -= length
    return s
