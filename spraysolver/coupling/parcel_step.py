"""The parcel step: gas -> parcel interpolation, droplet step, deposition, move.

For each live parcel ``p`` (Crowe, Sharma & Stock 1977, the particle-source-in-cell method):

1. the gas state at the parcel's sampling position (its position ``x_n``, or with
   ``midpoint`` the predicted midpoint ``x_n + u_n dt/2`` of its path, wrapped across
   periodic sides), ``rho, u, v, p, Y`` interpolated from the primitive array
   ``W`` (ghosts filled) with the chosen ``INTERPOLATION`` stencil, and
   ``T = p / (rho R(Y))`` with the mixture gas constant of ``spraysolver.gas.thermo``;
2. ``spray.droplet.droplet_step`` over ``dt`` with that gas state held fixed;
3. the parcel's exchanges (droplet exchanges times ``count``: evaporated mass, momentum and
   total energy given to the gas) deposited at the sampling position with
   the chosen ``DEPOSITION`` kernel, as volumetric rates ``amount / (V dt)`` into the gas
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

The pass runs over blocks of ``BLOCK`` parcels, in three loops per block, so that the
expensive middle one runs in SIMD registers:

* ``sample_gas`` (step 1): the stencils and the gathers, with their data-dependent
  addresses, into small block arrays (they stay in the L1 cache);
* ``spray.droplet.droplet_pass`` (step 2) over the block: the same operations for every
  parcel, 8 parcels per AVX-512 instruction;
* ``deposit_and_move`` (steps 3-4): the scatters, whose targets may collide, one parcel at a
  time.

The interpolation and deposition codes are run-time arguments (their per-parcel branch is
the same for every parcel: predicted, and negligible next to the droplet step); the model
codes are compile-time constants (see ``spray.droplet.droplet_pass``).
"""

from __future__ import annotations

from functools import cache, partial

import numpy as np

from spraysolver.coupling.deposition import deposit_parcel
from spraysolver.coupling.interpolation import gather, stencil
from spraysolver.coupling.models import DEPOSITION, INTERPOLATION
from spraysolver.gas.models import SIDE_PERIODIC
from spraysolver.jit import kernel
from spraysolver.spray.droplet import N_EXCHANGE, droplet_pass
from spraysolver.spray.parcels import ALIVE, DEAD

BLOCK = 256
"""Parcels per block: the block arrays (``N_GAS + N_SAVED + N_EXCHANGE`` rows, 34 KiB)
fit in a 48 KiB L1 data cache, and the block is long enough for the per-block overheads to
vanish next to 256 droplet steps."""
N_GAS = 6
"""Rows of the sampled gas: rho (kg m-3), u, v (m s-1), T (K), p (Pa), Y (1)."""
N_SAVED = 7
"""Rows kept for the scatter: sampling position px, py (m), the state at t_n (u, v, d,
T), and 1.0 for a parcel that is stepped (``ALIVE`` and d > 0), else 0.0."""


def parcel_step_kernel(interpolation: str, deposition: str, codes: tuple[int, int, int]):
    """The parcel step (``parcel_step`` of ``_parcel_step_for``, without its ``method,
    kind`` arguments) for one interpolation, one deposition kernel and the droplet model
    codes (``spray.droplet.resolve_models``)."""
    method, kind = INTERPOLATION.code(interpolation), DEPOSITION.code(deposition)
    return partial(_parcel_step_for(*(int(code) for code in codes)), method, kind)


@cache
def _parcel_step_for(drag: int, heat: int, evaporation: int):
    """``parcel_step`` compiled for one combination of droplet models: their codes are
    constants in it, passed on as literals to ``spray.droplet.droplet_pass`` (as in
    ``spray.droplet.droplet_kernel``); the interpolation and deposition codes are
    arguments."""

    @kernel
    def parcel_step(
        method, kind, W, thermo, S, inv_volume_dt, g, bc, h, parcels, dt, droplet, midpoint,
        lifetime_floor,
    ):
        """Advance every ``ALIVE`` parcel by ``dt`` (s) and add its exchanges to ``S``.

        ``method``, ``kind``: ``INTERPOLATION`` and ``DEPOSITION`` codes;
        ``W`` (5, rows, cols) gas primitives with ghosts; ``thermo`` the mixture constants
        ``[R_c, cv_c, R_v, cv_v]``; ``S`` (5, rows, cols) source rates (added to, not
        overwritten); ``inv_volume_dt = 1/(V dt)`` (m-3 s-1); ``g`` the grid bundle
        (``Grid.geometry``); ``bc`` deposition boundary codes; ``h = (hx, hy)`` Epanechnikov
        half-widths (cells); ``parcels = (x, y, u, v, d, T, count, status)`` the parcel
        arrays, updated in place; ``droplet = (fuel, carrier, model)`` the property and
        model-parameter arrays of ``spray.droplet``.

        Returns the shortest remaining droplet lifetime (s) extrapolated with the d2-law
        from this step, ``dt d_new^2 / (d_n^2 - d_new^2)``, over the shrinking droplets whose
        lifetime is at least ``lifetime_floor`` (s; ``inf`` if there are none). Droplets
        about to vanish are left out so that a step limit built on it cannot shrink the
        step without bound as they vanish.
        """
        _, _, u, v, d, T, count, _ = parcels
        fuel, carrier, model = droplet
        gas = np.empty((N_GAS, BLOCK))
        saved = np.empty((N_SAVED, BLOCK))
        exchange = np.empty((N_EXCHANGE, BLOCK))
        lifetime = np.inf
        for start in range(0, u.shape[0], BLOCK):
            stop = min(start + BLOCK, u.shape[0])
            block = slice(start, stop)
            sample_gas(method, W, thermo, g, bc, parcels, start, stop, dt, midpoint, gas, saved)
            state = (u[block], v[block], d[block], T[block])
            seen = (gas[0], gas[1], gas[2], gas[3], gas[4], gas[5])
            droplet_pass(
                state, count[block], seen, dt, fuel, carrier, model, drag, heat, evaporation,
                exchange,
            )
            shortest = deposit_and_move(
                kind, S, inv_volume_dt, g, bc, h, parcels, start, stop, dt, saved, exchange,
                lifetime_floor,
            )
            lifetime = min(lifetime, shortest)
        return lifetime

    return parcel_step


@kernel
def sample_gas(method, W, thermo, g, bc, parcels, start, stop, dt, midpoint, gas, saved):
    """Step 1 for parcels ``start:stop``: the gas at each sampling position into ``gas``
    (``N_GAS`` rows; block index ``p - start``), the position and the state at t_n into
    ``saved``. A parcel that is not stepped gets the gas at the origin (its droplet step is
    computed with it and discarded). The loop has no branch that differs between parcels
    (LLVM vectorises it, the stencil reads becoming gathers)."""
    x, y, u, v, d, T, _, status = parcels
    x0, y0 = g.x0, g.y0
    two_d = g.inv_dy != 0.0
    x_wrap = bc[0] == SIDE_PERIODIC
    y_wrap = two_d and bc[2] == SIDE_PERIODIC
    length_x = g.nx / g.inv_dx
    length_y = g.ny / g.inv_dy if two_d else 0.0
    R_c, R_v = thermo[0], thermo[2]
    for p in range(start, stop):
        b = p - start
        live = (status[p] == ALIVE) & (d[p] > 0.0)
        px, py = x[p], y[p]
        if midpoint:
            px = wrap(px + 0.5 * dt * u[p], x0, length_x, x_wrap)
            if two_d:
                py = wrap(py + 0.5 * dt * v[p], y0, length_y, y_wrap)
        # a parcel not stepped samples at the origin (its position need not be finite)
        j0, j1, i0, i1, wy, wx = stencil(method, px if live else x0, py if live else y0, g)
        rho_g = gather(W[0], j0, j1, i0, i1, wy, wx)
        p_g = gather(W[3], j0, j1, i0, i1, wy, wx)
        Y_g = gather(W[4], j0, j1, i0, i1, wy, wx)
        gas[0, b] = rho_g
        gas[1, b] = gather(W[1], j0, j1, i0, i1, wy, wx)
        gas[2, b] = gather(W[2], j0, j1, i0, i1, wy, wx)
        gas[3, b] = p_g / (rho_g * ((1.0 - Y_g) * R_c + Y_g * R_v))
        gas[4, b] = p_g
        gas[5, b] = Y_g
        saved[0, b] = px
        saved[1, b] = py
        saved[2, b] = u[p]
        saved[3, b] = v[p]
        saved[4, b] = d[p]
        saved[5, b] = T[p]
        saved[6, b] = 1.0 if live else 0.0


@kernel
def deposit_and_move(
    kind, S, inv_volume_dt, g, bc, h, parcels, start, stop, dt, saved, exchange, lifetime_floor
):
    """Steps 3-4 for parcels ``start:stop`` after their droplet step: deposit each stepped
    parcel's exchanges (``exchange``, per parcel) at its sampling position, move it, mark
    it ``DEAD`` if it evaporated; put back the t_n state of the parcels not stepped.
    Returns the shortest remaining lifetime (``parcel_step``)."""
    x, y, u, v, d, T, _, status = parcels
    two_d = g.inv_dy != 0.0
    lifetime = np.inf
    for p in range(start, stop):
        b = p - start
        if saved[6, b] == 0.0:
            u[p], v[p], d[p], T[p] = saved[2, b], saved[3, b], saved[4, b], saved[5, b]
            continue
        mass = exchange[0, b] * inv_volume_dt
        amounts = (mass, exchange[1, b] * inv_volume_dt, exchange[2, b] * inv_volume_dt,
                   exchange[3, b] * inv_volume_dt, mass)  # fmt: skip
        # components rho, rho u, rho v, rho E, rho Y; the weights are computed once
        deposit_parcel(kind, S, amounts, saved[0, b], saved[1, b], g, bc, h)
        x[p] += 0.5 * (saved[2, b] + u[p]) * dt
        if two_d:
            y[p] += 0.5 * (saved[3, b] + v[p]) * dt
        d_n, d_new = saved[4, b], d[p]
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
