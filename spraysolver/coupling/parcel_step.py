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

A parcel released during the step (``delay``: its release time minus the step's start)
takes these four steps over the rest of the step only, ``dt_p = dt - delay`` (s): its path,
its droplet ODEs and where it samples and deposits are those of a parcel that exists from
its release time on, so an injected spray is second order in time too. What it exchanges is
deposited as the rate ``amount / (V dt)`` over the whole step, like every other parcel's:
the gas receives it exactly.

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

**Threads, bit for bit.** The parcels are cut into chunks of ``CHUNK`` consecutive parcels (a
fixed size: the cut does not depend on the number of threads), and the chunks are shared
among the threads. Each chunk deposits into its own *window*: the rows of the mesh its
parcels can reach (``chunk_windows``: the rows of their sampling positions, widened by the
kernel's ``deposition.row_reach``), zeroed before use. ``add_windows`` then adds the windows
into ``S``, each cell summing them in chunk order. Every number is therefore computed by the
same operations in the same order whatever the thread count, 1 included. The windows are
small when the parcels are ordered by cell (``Parcels.sort_by_cell``, which the coupled step
calls before this one): a chunk then covers a few rows, and the windows of all the chunks
together hold about ``ny + n_chunks (2 reach + 2)`` rows, against ``n_chunks ny`` for
parcels in random order (correct too, only larger).

The arguments other than the parcels are one bundle, ``StepInputs``. The interpolation and
deposition codes are run-time arguments (their per-parcel branch is
the same for every parcel: predicted, and negligible next to the droplet step); the model
codes are compile-time constants (see ``spray.droplet.droplet_pass``).
"""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

import numpy as np

from spraysolver.coupling.deposition import deposit_parcel, row_reach
from spraysolver.coupling.interpolation import cell_coordinate, containing_cell, gather, stencil
from spraysolver.coupling.models import DEPOSITION, INTERPOLATION
from spraysolver.gas.models import SIDE_PERIODIC
from spraysolver.grid import Geometry, Grid
from spraysolver.jit import kernel
from spraysolver.spray.droplet import N_EXCHANGE, droplet_pass
from spraysolver.spray.parcels import ALIVE, DEAD, Parcels
from spraysolver.threads import light_rows, run_pieces, threads_for

BLOCK = 256
"""Parcels per block: the block arrays (``N_GAS + N_SAVED + N_EXCHANGE`` rows, 38 KiB)
fit in a 48 KiB L1 data cache, and the block is long enough for the per-block overheads to
vanish next to 256 droplet steps."""
N_GAS = 6
"""Rows of the sampled gas: rho (kg m-3), u, v (m s-1), T (K), p (Pa), Y (1)."""
N_SAVED = 8
"""Rows kept for the scatter: sampling position px, py (m), the state at t_n (u, v, d,
T), 1.0 for a parcel that is stepped (``ALIVE`` and d > 0) else 0.0, and the parcel's own
step ``dt_p`` (s)."""
CHUNK = 32 * BLOCK
"""Parcels per chunk, the unit of work of a thread (8192 parcels, a few milliseconds of
work): large enough for the window of a chunk of cell-ordered parcels to be a few rows of
the mesh (the windows then add about 10 bytes per parcel at 1e6 parcels on 256 x 256
cells), small enough for 1e6 parcels to give 122 chunks to share among the threads."""
WINDOW_SLACK = 2
"""``ParcelStep.advance``: sort the parcels again once their deposition windows hold
twice the rows they would in cell order (a sort costs about an eighth of a parcel
step; parcels that move less than a cell per step stay near that order for many
steps)."""
TASKS_PER_THREAD = 4
"""Ranges of chunks per thread in a step (``threads.run_pieces``): a thread that is done
early takes the next range (the chunks' costs differ with their parcels' state)."""
N_SOURCES = 5
"""Components of the source array ``S``: rho, rho u, rho v, rho E, rho Y."""
NO_DELAY = np.empty(0)
"""``delay`` of parcels that all exist from the step's start: each steps the whole ``dt``."""


class StepInputs(NamedTuple):
    """Everything one parcel step takes besides the parcels (``ParcelStep``).

    ``W`` (5, rows, cols) gas primitives with ghosts; ``thermo`` the mixture constants
    ``[R_c, cv_c, R_v, cv_v]``; ``S`` (5, rows, cols) source rates (added to, not
    overwritten); ``inv_volume_dt = 1/(V dt)`` (m-3 s-1); ``g`` the grid bundle
    (``Grid.geometry``); ``bc`` deposition boundary codes; ``h = (hx, hy)`` Epanechnikov
    half-widths (cells); ``dt`` the step (s); ``droplet = (fuel, carrier, model)`` the
    property and model-parameter arrays of ``spray.droplet``; ``midpoint``: sample and
    deposit at the midpoint of the path; ``lifetime_floor`` (s, see ``ParcelStep``).
    """

    W: np.ndarray
    thermo: np.ndarray
    S: np.ndarray
    inv_volume_dt: float
    g: Geometry
    bc: np.ndarray
    h: tuple[float, float]
    dt: float
    droplet: tuple[np.ndarray, np.ndarray, np.ndarray]
    midpoint: bool
    lifetime_floor: float


def parcel_step_kernel(
    interpolation: str, deposition: str, codes: tuple[int, int, int]
) -> ParcelStep:
    """The parcel step for one interpolation, one deposition kernel and the droplet model
    codes (``spray.droplet.resolve_models``)."""
    return ParcelStep(interpolation, deposition, codes)


class ParcelStep:
    """The parcel step as a callable: ``step(inputs, parcels, delay=NO_DELAY) -> lifetime``.

    Advance every ``ALIVE`` parcel of ``parcels = (x, y, u, v, d, T, count, status)`` (the
    parcel arrays, updated in place) by its step ``dt - delay[p]`` (``inputs.dt`` for every
    parcel when ``delay`` is empty; ``0 <= delay[p] <= dt``, s) and add its exchanges to
    ``inputs.S`` (``StepInputs``).

    Returns the shortest remaining droplet lifetime (s) extrapolated with the d2-law from
    this step, ``dt_p d_new^2 / (d_n^2 - d_new^2)``, over the shrinking droplets whose
    lifetime is at least ``inputs.lifetime_floor`` (s; ``inf`` if there are none). Droplets
    about to vanish are left out so that a step limit built on it cannot shrink the step
    without bound as they vanish.
    """

    def __init__(self, interpolation: str, deposition: str, codes: tuple[int, int, int]):
        self.method = INTERPOLATION.code(interpolation)
        self.kind = DEPOSITION.code(deposition)
        self._chunks = _chunk_step_for(*(int(code) for code in codes))
        self.window_rows = 0
        """Rows of the deposition windows of the last call (their memory is ``5 x rows x
        cols x 8`` bytes)."""

    def windows(
        self, inputs: StepInputs, parcels: tuple, delay: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(first, offsets)``: the first row of each chunk's deposition window, and the
        offsets of the windows' rows in the window array (``chunk_windows``)."""
        n_chunks = -(-parcels[0].shape[0] // CHUNK)
        first = np.empty(n_chunks, dtype=np.int64)
        offsets = np.zeros(n_chunks + 1, dtype=np.int64)
        reach = row_reach(self.kind, inputs.h)
        run_pieces(
            chunk_windows,
            n_chunks,
            parcels,
            inputs.g,
            inputs.bc,
            inputs.dt,
            delay,
            inputs.midpoint,
            reach,
            first,
            offsets[1:],
        )
        np.cumsum(offsets, out=offsets)
        return first, offsets

    def advance(self, store: Parcels, grid: Grid, inputs: StepInputs) -> float:
        """The step on every parcel of a ``Parcels`` store on ``grid`` (no delay); the
        result as for a call. The parcels are sorted by cell first when their deposition
        windows hold more than ``WINDOW_SLACK`` times the rows of cell-ordered parcels,
        ``ny + n_chunks (2 reach + 2)``: a function of the parcel state alone, so a resumed
        run sorts when the uninterrupted one did."""
        g = inputs.g
        with threads_for(-(-store.n // CHUNK)):
            first, offsets = self.windows(inputs, store.arrays, NO_DELAY)
            ordered = g.ny + first.size * (2 * row_reach(self.kind, inputs.h) + 2)
            if offsets[-1] > WINDOW_SLACK * ordered:
                store.sort_by_cell(grid)
                first, offsets = self.windows(inputs, store.arrays, NO_DELAY)
            return self._step(inputs, store.arrays, NO_DELAY, first, offsets)

    def __call__(self, inputs: StepInputs, parcels: tuple, delay: np.ndarray = NO_DELAY) -> float:
        with threads_for(-(-parcels[0].shape[0] // CHUNK)):
            first, offsets = self.windows(inputs, parcels, delay)
            return self._step(inputs, parcels, delay, first, offsets)

    def _step(self, inputs: StepInputs, parcels, delay, first, offsets) -> float:
        self.window_rows = int(offsets[-1])
        W, thermo, S, inv_volume_dt, g, bc, h, dt, droplet, midpoint, floor = inputs
        windows = np.empty((N_SOURCES, self.window_rows, S.shape[2]))
        lifetimes = np.empty(first.size)
        run_pieces(
            self._chunks,
            first.size,
            self.method,
            self.kind,
            W,
            thermo,
            windows,
            first,
            offsets,
            inv_volume_dt,
            g,
            bc,
            h,
            parcels,
            dt,
            delay,
            droplet,
            midpoint,
            floor,
            lifetimes,
            tasks_per_thread=TASKS_PER_THREAD,
        )
        run_pieces(add_windows, g.ny, S, windows, first, offsets, g, grain=light_rows(g.nx))
        return float(lifetimes.min()) if first.size else np.inf


@cache
def _chunk_step_for(drag: int, heat: int, evaporation: int):
    """The chunk loop of the parcel step compiled for one combination of droplet models:
    their codes are constants in it, passed on as literals to
    ``spray.droplet.droplet_pass`` (as in ``spray.droplet.droplet_kernel``); the
    interpolation and deposition codes are arguments."""

    @kernel
    def step_chunks(
        method, kind, W, thermo, windows, first, offsets, inv_volume_dt, g, bc, h, parcels,
        dt, delay, droplet, midpoint, lifetime_floor, lifetimes, chunk_first, chunk_end,
    ):  # fmt: skip
        """``ParcelStep`` for the chunks ``c`` in ``chunk_first:chunk_end``: deposits go to
        the window ``windows[:, offsets[c]:offsets[c + 1]]`` of first row ``first[c]``, the
        shortest lifetime to ``lifetimes[c]``."""
        _, _, u, v, d, T, count, _ = parcels
        fuel, carrier, model = droplet
        n = u.shape[0]
        for c in range(chunk_first, chunk_end):
            for k in range(N_SOURCES):
                for r in range(offsets[c], offsets[c + 1]):
                    for i in range(windows.shape[2]):
                        windows[k, r, i] = 0.0
            win = (first[c], g.ny, offsets[c])
            gas = np.empty((N_GAS, BLOCK))
            saved = np.empty((N_SAVED, BLOCK))
            exchange = np.empty((N_EXCHANGE, BLOCK))
            lifetime = np.inf
            for start in range(c * CHUNK, min((c + 1) * CHUNK, n), BLOCK):
                stop = min(start + BLOCK, n)
                block = slice(start, stop)
                sample_gas(
                    method,
                    W,
                    thermo,
                    g,
                    bc,
                    parcels,
                    start,
                    stop,
                    dt,
                    delay,
                    midpoint,
                    gas,
                    saved,
                )
                state = (u[block], v[block], d[block], T[block])
                seen = (gas[0], gas[1], gas[2], gas[3], gas[4], gas[5])
                droplet_pass(
                    state, count[block], seen, saved[7], fuel, carrier, model, drag, heat,
                    evaporation, exchange,
                )  # fmt: skip
                shortest = deposit_and_move(
                    kind, windows, win, inv_volume_dt, g, bc, h, parcels, start, stop, saved,
                    exchange, lifetime_floor,
                )  # fmt: skip
                lifetime = min(lifetime, shortest)
            lifetimes[c] = lifetime

    return step_chunks


@kernel
def chunk_windows(parcels, g, bc, dt, delay, midpoint, reach, first, rows, chunk_first, chunk_end):
    """The deposition window of the chunks ``chunk_first:chunk_end`` of ``CHUNK`` parcels:
    its first row
    ``first[c]`` and its number of rows ``rows[c]``, the interior rows within ``reach``
    of the rows holding the sampling positions of its stepped parcels (none for a chunk
    without one; taken cyclically across periodic y sides; every row when they would cover
    the mesh; the one row in 1D)."""
    x, y, u, v, d, _, _, status = parcels
    ny = g.ny
    n = x.shape[0]
    periodic = bc[2] == SIDE_PERIODIC
    for c in range(chunk_first, chunk_end):
        low, high = ny, -1
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n)):
            if (status[p] == ALIVE) & (d[p] > 0.0):
                dt_p = parcel_dt(dt, delay, p)
                _, py = sampling_position(x[p], y[p], u[p], v[p], dt_p, midpoint, g, bc)
                j = 0
                if g.inv_dy != 0.0:
                    j = containing_cell(cell_coordinate(py, g.y0, g.inv_dy, ny), ny)
                low, high = min(low, j), max(high, j)
        if high < 0:
            first[c], rows[c] = 0, 0
            continue
        low, high = low - reach, high + reach
        if high - low + 1 >= ny:
            first[c], rows[c] = 0, ny
        elif periodic:
            first[c], rows[c] = low % ny, high - low + 1
        else:
            first[c] = max(low, 0)
            rows[c] = min(high, ny - 1) - first[c] + 1


@kernel
def add_windows(S, windows, first, offsets, g, row_first, row_end):
    """``S += `` the chunks' windows (``chunk_windows``) on the interior rows
    ``row_first:row_end``, each row summing the windows that hold it in chunk order."""
    gx, gy, nx, ny = g.gx, g.gy, g.nx, g.ny
    for j in range(row_first, row_end):
        for c in range(first.shape[0]):
            r = j - first[c]
            if r < 0:
                r += ny
            if r < offsets[c + 1] - offsets[c]:
                for k in range(N_SOURCES):
                    target = S[k, gy + j, gx : gx + nx]
                    source = windows[k, offsets[c] + r, gx : gx + nx]
                    for i in range(nx):
                        target[i] += source[i]


@kernel(inline="always")
def parcel_dt(dt, delay, p):
    """The step of parcel ``p`` (s): ``dt - delay[p]``, or ``dt`` when ``delay`` is empty
    (``NO_DELAY``: ``dt`` itself, not ``dt - 0.0``, so a run without injection computes what
    it did before delays existed)."""
    if delay.size == 0:
        return dt
    return dt - delay[p]


@kernel(inline="always")
def sampling_position(x, y, u, v, dt, midpoint, g, bc):
    """Where a parcel at ``(x, y)`` with velocity ``(u, v)`` samples the gas and deposits:
    its position, or with ``midpoint`` the predicted midpoint ``x + u dt/2`` of its path
    (wrapped across periodic sides)."""
    if not midpoint:
        return x, y
    two_d = g.inv_dy != 0.0
    px = wrap(x + 0.5 * dt * u, g.x0, g.nx / g.inv_dx, bc[0] == SIDE_PERIODIC)
    py = y
    if two_d:
        py = wrap(y + 0.5 * dt * v, g.y0, g.ny / g.inv_dy, bc[2] == SIDE_PERIODIC)
    return px, py


@kernel
def sample_gas(method, W, thermo, g, bc, parcels, start, stop, dt, delay, midpoint, gas, saved):
    """Step 1 for parcels ``start:stop``: the gas at each sampling position into ``gas``
    (``N_GAS`` rows; block index ``p - start``), the position, the state at t_n and the
    parcel's step ``parcel_dt`` into ``saved``. A parcel that is not stepped gets the gas at
    the origin (its droplet step is computed with it and discarded). The loop has no branch
    that differs between parcels (LLVM vectorises it, the stencil reads becoming gathers)."""
    x, y, u, v, d, T, _, status = parcels
    x0, y0 = g.x0, g.y0
    R_c, R_v = thermo[0], thermo[2]
    for p in range(start, stop):
        b = p - start
        live = (status[p] == ALIVE) & (d[p] > 0.0)
        dt_p = parcel_dt(dt, delay, p)
        px, py = sampling_position(x[p], y[p], u[p], v[p], dt_p, midpoint, g, bc)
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
        saved[7, b] = dt_p


@kernel
def deposit_and_move(
    kind, S, win, inv_volume_dt, g, bc, h, parcels, start, stop, saved, exchange,
    lifetime_floor,
):  # fmt: skip
    """Steps 3-4 for parcels ``start:stop`` after their droplet step: deposit each stepped
    parcel's exchanges (``exchange``, per parcel) at its sampling position into the window
    ``S`` of rows ``win`` (``coupling.deposition``), move it over its step (``saved[7]``), mark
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
        amounts = (
            mass,
            exchange[1, b] * inv_volume_dt,
            exchange[2, b] * inv_volume_dt,
            exchange[3, b] * inv_volume_dt,
            mass,
        )
        # components rho, rho u, rho v, rho E, rho Y; the weights are computed once
        deposit_parcel(kind, S, win, amounts, saved[0, b], saved[1, b], g, bc, h)
        dt_p = saved[7, b]
        x[p] += 0.5 * (saved[2, b] + u[p]) * dt_p
        if two_d:
            y[p] += 0.5 * (saved[3, b] + v[p]) * dt_p
        d_n, d_new = saved[4, b], d[p]
        if not d_new > 0.0:
            status[p] = DEAD
        elif d_new < d_n:
            remaining = dt_p * d_new * d_new / ((d_n - d_new) * (d_n + d_new))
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
