"""Parcel storage (structure of arrays), boundary handling, compaction and sorting by cell.

A parcel stands for ``count`` identical droplets (``count`` is a float: this is how a parcel
carries a fractional weight). Per parcel the arrays are (SI units)

=========  =========  ==========================================================
``x, y``   m          position (``y`` is carried but unused in 1D)
``u, v``   m s-1      velocity
``d``      m          droplet diameter
``T``      K          droplet temperature
``count``  1          droplets per parcel (float)
``cell``   int32      flat cell index ``iy * nx + ix`` of the last :meth:`Parcels.locate`
``status`` int8       ``ALIVE``, ``STUCK`` (on a wall, not moving), ``DEAD``, ``OUTFLOW``
=========  =========  ==========================================================

State per parcel: 7 float64 + 1 int32 + 1 int8 = 61 bytes (``Parcels.BYTES_PER_PARCEL``);
:meth:`Parcels.sort_by_cell` needs a transient 8 + 8 bytes per parcel more
(``SORT_BYTES_PER_PARCEL``).

Liquid mass of a parcel: ``m = count * rho_l * pi d^3 / 6`` (:func:`droplet_mass`); ``rho_l``
(kg m-3) is always an argument (a number, or one value per parcel), never looked up here.

Mass is never lost silently: parcels leave the arrays only through the compaction kernel,
which adds what it removes to a :class:`Tally` (parcels, droplets, mass, momentum, mass x
temperature). :attr:`Parcels.outflow` accumulates parcels that crossed an outflow boundary,
:attr:`Parcels.removed` parcels marked ``DEAD`` by a sub-model (e.g. fully evaporated), so
``mass() + outflow.mass + removed.mass`` stays the mass that entered, to round-off.

Boundaries (:meth:`Parcels.apply_boundaries`, after a move), per side of the box
``[x0, x1] x [y0, y1]``:

- ``periodic``: ``x <- x0 + (x - x0) mod L`` (both sides of a direction must be periodic);
- ``reflect``: specular wall, the position is mirrored (``x <- 2 x0 - x``) and the normal
  velocity points back inside (``u <- |u|`` at the low side, ``-|u|`` at the high side);
- ``stick``: the parcel stays on the wall (``x <- x0``) with zero velocity, status ``STUCK``;
- ``outflow``: the parcel is removed and tallied in :attr:`Parcels.outflow`.

A parcel exactly on ``x1`` is inside for walls and outflow and wraps to ``x0`` when periodic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from spraysolver.gas.models import (
    BOUNDARY,
    PARCEL_SIDES,
    SIDE_PERIODIC,
    SIDE_REFLECT,
    SIDE_STICK,
    SIDES,
)
from spraysolver.grid import Grid
from spraysolver.jit import kernel
from spraysolver.spray.models import BYTES_PER_PARCEL, WALL
from spraysolver.threads import LIGHT_PARCELS, run_pieces

SORT_BYTES_PER_PARCEL = 16
"""Transient memory of ``Parcels.sort_by_cell``: the int64 permutation and one float64 scratch."""

ALIVE = 0
"""Status of a moving parcel."""
STUCK = 1
"""Status of a parcel stuck on a wall: still in the domain (its mass counts), not moving."""
DEAD = 2
"""Status set by a sub-model for a parcel to be removed (tallied in ``Parcels.removed``)."""
OUTFLOW = 3
"""Status of a parcel that left through an outflow side (tallied in ``Parcels.outflow``)."""


FLOAT_FIELDS = ("x", "y", "u", "v", "d", "T", "count")
"""The float64 arrays of a parcel set, in storage order."""

_MAX_BOUNCES = 64
_PI_6 = math.pi / 6.0


def droplet_mass(d: np.ndarray | float, rho_l: np.ndarray | float) -> np.ndarray | float:
    """Mass of one droplet, ``rho_l * pi/6 * d^3`` (kg)."""
    return rho_l * _PI_6 * (d * d * d)


@dataclass
class Tally:
    """Accumulated totals of removed parcels: ``[parcels, droplets, mass (kg), momentum_x,
    momentum_y (kg m s-1), mass x temperature (kg K)]`` (per unit depth / area in 2D / 1D)."""

    values: np.ndarray = field(default_factory=lambda: np.zeros(6))

    @property
    def parcels(self) -> int:
        """Number of parcels removed."""
        return int(self.values[0])

    @property
    def droplets(self) -> float:
        """Droplets removed (sum of ``count``)."""
        return float(self.values[1])

    @property
    def mass(self) -> float:
        """Liquid mass removed (kg)."""
        return float(self.values[2])

    @property
    def momentum_x(self) -> float:
        """x momentum removed (kg m s-1)."""
        return float(self.values[3])

    @property
    def momentum_y(self) -> float:
        """y momentum removed (kg m s-1)."""
        return float(self.values[4])

    @property
    def mass_temperature(self) -> float:
        """``sum m T`` removed (kg K): sensible enthalpy removed is ``cp_l`` times this."""
        return float(self.values[5])

    def __iadd__(self, other: Tally) -> Tally:
        self.values += other.values
        return self


@dataclass
class ParcelBatch:
    """A batch of new parcels (what injectors and initial clouds return), SI units.

    ``t_inject`` (s) is the release time of each parcel for injectors (empty for a cloud):
    the step that creates a parcel advances it by ``t + dt - t_inject`` (``Spray.inject``).
    """

    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    d: np.ndarray
    T: np.ndarray
    count: np.ndarray
    t_inject: np.ndarray = field(default_factory=lambda: np.empty(0))

    def __len__(self) -> int:
        return int(self.x.size)

    def mass(self, rho_l: float) -> float:
        """Liquid mass of the batch (kg)."""
        return float(np.sum(self.count * droplet_mass(self.d, rho_l)))

    @staticmethod
    def empty() -> ParcelBatch:
        """A batch with no parcels."""
        z = np.empty(0)
        return ParcelBatch(z, z, z, z, z, z, z, z)


def _view(name: str, doc: str) -> property:
    """A read-only property giving the live view ``_buf[name][:n]``."""
    return property(lambda self: self._buf[name][: self.n], doc=doc)


class Parcels:
    """Growable structure-of-arrays parcel storage (see the module docstring for fields).

    The public arrays (``p.x``, ``p.count``...) are views of the first ``len(p)`` entries of
    buffers of size :attr:`capacity`; the buffers grow by amortised doubling, so a view taken
    before :meth:`add` may go stale. Kernels receive these views.
    """

    BYTES_PER_PARCEL = BYTES_PER_PARCEL

    def __init__(self, capacity: int = 1024) -> None:
        capacity = max(int(capacity), 1)
        self._buf = {name: np.zeros(capacity) for name in FLOAT_FIELDS}
        self._cell = np.zeros(capacity, dtype=np.int32)
        self._status = np.zeros(capacity, dtype=np.int8)
        self.n = 0
        self.outflow = Tally()
        self.removed = Tally()

    # ------------------------------------------------------------------ storage
    def __len__(self) -> int:
        return self.n

    @property
    def capacity(self) -> int:
        """Parcels the buffers hold before the next growth."""
        return int(self._cell.size)

    x = _view("x", "Position x (m).")
    y = _view("y", "Position y (m); carried but unused in 1D.")
    u = _view("u", "Velocity x (m s-1).")
    v = _view("v", "Velocity y (m s-1).")
    d = _view("d", "Droplet diameter (m).")
    T = _view("T", "Droplet temperature (K).")
    count = _view("count", "Droplets per parcel (float: fractional weights allowed).")

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """``(x, y, u, v, d, T, count, status)``, the views the parcel step takes."""
        return self.x, self.y, self.u, self.v, self.d, self.T, self.count, self.status

    @property
    def cell(self) -> np.ndarray:
        """Flat cell index ``iy * nx + ix`` (int32) of the last :meth:`locate`."""
        return self._cell[: self.n]

    @property
    def status(self) -> np.ndarray:
        """Parcel status (int8): ``ALIVE``, ``STUCK``, ``DEAD`` or ``OUTFLOW``."""
        return self._status[: self.n]

    def reserve(self, capacity: int) -> None:
        """Grow the buffers to hold at least ``capacity`` parcels (doubling), keeping data."""
        if capacity <= self.capacity:
            return
        new = max(capacity, 2 * self.capacity)
        for name, old in self._buf.items():
            grown = np.zeros(new)
            grown[: self.n] = old[: self.n]
            self._buf[name] = grown
        for attr, dtype in (("_cell", np.int32), ("_status", np.int8)):
            grown = np.zeros(new, dtype=dtype)
            grown[: self.n] = getattr(self, attr)[: self.n]
            setattr(self, attr, grown)

    def add(
        self,
        x: ArrayLike,
        y: ArrayLike,
        u: ArrayLike,
        v: ArrayLike,
        d: ArrayLike,
        T: ArrayLike,
        count: ArrayLike,
    ) -> slice:
        """Append a batch (arrays of one length, scalars broadcast); returns its index range.

        New parcels are ``ALIVE`` with cell index 0 until the next :meth:`locate`.
        """
        values = np.broadcast_arrays(
            *(np.asarray(a, dtype=np.float64) for a in (x, y, u, v, d)),
            np.asarray(T, dtype=np.float64),
            np.asarray(count, dtype=np.float64),
        )
        k = int(values[0].size) if values[0].ndim else 1
        start = self.n
        self.reserve(start + k)
        for name, val in zip(FLOAT_FIELDS, values, strict=True):
            self._buf[name][start : start + k] = np.ravel(val)
        self._cell[start : start + k] = 0
        self._status[start : start + k] = ALIVE
        self.n = start + k
        return slice(start, start + k)

    def add_batch(self, batch: ParcelBatch) -> slice:
        """Append a :class:`ParcelBatch`."""
        return self.add(batch.x, batch.y, batch.u, batch.v, batch.d, batch.T, batch.count)

    # ------------------------------------------------------------------ totals
    def masses(self, rho_l: np.ndarray | float) -> np.ndarray:
        """Liquid mass of every parcel, ``count * rho_l * pi d^3 / 6`` (kg)."""
        return self.count * droplet_mass(self.d, rho_l)

    def mass(self, rho_l: np.ndarray | float) -> float:
        """Liquid mass of all parcels in the arrays (kg; per unit depth / area in 2D / 1D)."""
        return float(np.sum(self.masses(rho_l)))

    def momentum(self, rho_l: np.ndarray | float) -> tuple[float, float]:
        """Liquid momentum ``(sum m u, sum m v)`` (kg m s-1)."""
        m = self.masses(rho_l)
        return float(np.sum(m * self.u)), float(np.sum(m * self.v))

    # ------------------------------------------------------------------ removal
    def compact(self, rho_l: np.ndarray | float) -> tuple[Tally, Tally]:
        """Remove every ``DEAD`` and ``OUTFLOW`` parcel, keeping the others in order.

        Returns the tallies ``(removed, outflow)`` of this call; both are also added to
        :attr:`removed` and :attr:`outflow`.
        """
        rho = self._rho(rho_l)
        removed, outflow = Tally(), Tally()
        fields = [self._buf[name] for name in FLOAT_FIELDS]
        self.n = _compact(
            *fields, self._cell, self._status, self.n, rho, removed.values, outflow.values
        )
        self.removed += removed
        self.outflow += outflow
        return removed, outflow

    def _rho(self, rho_l: np.ndarray | float) -> np.ndarray:
        rho = np.ascontiguousarray(rho_l, dtype=np.float64).ravel()
        if rho.size not in (1, self.n):
            raise ValueError(f"rho_l has {rho.size} values for {self.n} parcels")
        return rho

    # ------------------------------------------------------------------ boundaries
    def apply_boundaries(
        self, grid: Grid, sides: dict[str, str] | np.ndarray, rho_l: np.ndarray | float
    ) -> Tally:
        """Wrap, reflect, stick or remove parcels outside the box after a move.

        ``sides`` maps ``x_low, x_high`` (and ``y_low, y_high`` in 2D) to a kind of
        :data:`spraysolver.gas.models.PARCEL_SIDES`, or is the array of
        :func:`boundary_codes`. Returns the outflow tally of this call (also accumulated in
        :attr:`outflow`).
        """
        rho = self._rho(rho_l)
        self.apply_sides(grid, sides)
        return self.compact(rho)[1]

    def apply_sides(self, grid: Grid, sides: dict[str, str] | np.ndarray) -> None:
        """The side treatment of :meth:`apply_boundaries` without the compaction: parcels
        that left through an outflow side are only marked ``OUTFLOW``."""
        codes = sides if isinstance(sides, np.ndarray) else boundary_codes(sides, grid.dim)
        bounds = np.array([grid.x0, grid.x1, grid.y0, grid.y1])
        run_pieces(
            _boundaries,
            self.n,
            self.x,
            self.y,
            self.u,
            self.v,
            self.status,
            bounds,
            codes,
            grid.dim,
            grain=LIGHT_PARCELS,
        )

    # ------------------------------------------------------------------ cells
    def outside(self, grid: Grid) -> np.ndarray:
        """Indices of the parcels not strictly inside the box (those :meth:`apply_sides`
        may change; ``STUCK`` parcels on a wall among them)."""
        x, y = self.x, self.y
        out = (x <= grid.x0) | (x >= grid.x1)
        if grid.dim == 2:
            out |= (y <= grid.y0) | (y >= grid.y1)
        return np.flatnonzero(out)

    def locate(self, grid: Grid) -> np.ndarray:
        """Set and return ``cell = iy * nx + ix`` (indices clamped into the mesh)."""
        run_pieces(
            _locate,
            self.n,
            self.x,
            self.y,
            self.cell,
            grid.x0,
            grid.dx,
            grid.nx,
            grid.y0,
            grid.dy,
            grid.ny if grid.dim == 2 else 1,
            grain=LIGHT_PARCELS,
        )
        return self.cell

    def sort_by_cell(self, grid: Grid) -> np.ndarray:
        """Reorder the parcels by cell (stable counting sort); returns ``offsets`` of length
        ``ncells + 1``: the parcels of cell ``c`` are ``offsets[c]:offsets[c + 1]``."""
        self.locate(grid)
        ncells = grid.nx * (grid.ny if grid.dim == 2 else 1)
        offsets = np.zeros(ncells + 1, dtype=np.int64)
        perm = np.empty(self.n, dtype=np.int64)
        _counting_sort(self.cell, ncells, offsets, perm)
        scratch = np.empty(self.n)
        for name in FLOAT_FIELDS:
            _permute(getattr(self, name), perm, scratch)
        _permute(self.cell, perm, np.empty(self.n, dtype=np.int32))
        _permute(self.status, perm, np.empty(self.n, dtype=np.int8))
        return offsets


def _permute(a: np.ndarray, perm: np.ndarray, scratch: np.ndarray) -> None:
    """``a[:] = a[perm]`` through ``scratch`` (no allocation; the gather on the threads)."""
    run_pieces(_gather, perm.size, a, perm, scratch, grain=LIGHT_PARCELS)
    a[:] = scratch


def boundary_codes(sides: dict[str, str], dim: int) -> np.ndarray:
    """Kernel codes ``[x_low, x_high, y_low, y_high]`` for a side -> kind mapping.

    In 1D the y sides are ignored (and may be absent). Periodic sides must come in pairs.
    """
    codes = np.full(4, SIDE_PERIODIC, dtype=np.int64)
    for k, side in enumerate(SIDES[: 2 * dim]):
        kind = sides.get(side)
        if kind not in PARCEL_SIDES:
            allowed = ", ".join(PARCEL_SIDES)
            raise ValueError(f"parcel boundary {side} = {kind!r}: allowed are {allowed}")
        codes[k] = BOUNDARY.code(kind)
    for lo in range(0, 2 * dim, 2):
        if (codes[lo] == SIDE_PERIODIC) != (codes[lo + 1] == SIDE_PERIODIC):
            raise ValueError(f"{SIDES[lo]} and {SIDES[lo + 1]} must both be periodic or neither")
    return codes


def sides_from_gas(gas_kinds: dict[str, str], wall: str = "reflect") -> dict[str, str]:
    """Parcel sides for gas boundary kinds: ``wall`` -> ``wall`` (reflect or stick),
    ``outflow`` and ``inflow`` -> ``outflow``, ``periodic`` -> ``periodic``."""
    WALL.code(wall)  # ValueError naming the allowed values
    table = {"periodic": "periodic", "wall": wall, "outflow": "outflow", "inflow": "outflow"}
    return {side: table[kind] for side, kind in gas_kinds.items()}


# ---------------------------------------------------------------------- kernels
@kernel(inline="always")
def _side(pos, vel, lo, hi, code_lo, code_hi):
    """One direction of the boundary update: returns (pos, vel, changed, new status or -1)."""
    length = hi - lo
    if pos < lo:
        code = code_lo
    elif pos > hi or (pos == hi and code_hi == SIDE_PERIODIC):
        code = code_hi
    else:
        return pos, vel, False, -1
    if code == SIDE_PERIODIC:
        pos = pos - length * math.floor((pos - lo) / length)
        if pos >= hi or pos < lo:  # round-off of the wrap
            pos = lo
        return pos, vel, True, -1
    low = pos < lo
    if code == SIDE_REFLECT:
        if low:
            return 2.0 * lo - pos, abs(vel), True, -1
        return 2.0 * hi - pos, -abs(vel), True, -1
    if code == SIDE_STICK:
        return (lo if low else hi), 0.0, True, STUCK
    return pos, vel, True, OUTFLOW


@kernel
def _boundaries(x, y, u, v, status, bounds, codes, dim, first, end):
    """Apply the side codes to every ``ALIVE`` or ``STUCK`` parcel of ``first:end`` (see
    module docstring); each parcel on its own, so ranges run on separate threads."""
    for i in range(first, end):
        if status[i] >= DEAD:
            continue
        inside = bounds[0] < x[i] < bounds[1]
        if inside and (dim == 1 or bounds[2] < y[i] < bounds[3]):
            continue  # strictly inside: no side applies (most parcels, most steps)
        settled = False
        for _ in range(_MAX_BOUNCES):
            x[i], u[i], moved_x, sx = _side(x[i], u[i], bounds[0], bounds[1], codes[0], codes[1])
            if sx == OUTFLOW:
                status[i] = OUTFLOW
                break
            moved_y = False
            if dim == 2:
                y[i], v[i], moved_y, sy = _side(
                    y[i], v[i], bounds[2], bounds[3], codes[2], codes[3]
                )
                if sy == OUTFLOW:
                    status[i] = OUTFLOW
                    break
                if sy == STUCK:
                    status[i] = STUCK
                    u[i] = 0.0
            if sx == STUCK:
                status[i] = STUCK
                v[i] = 0.0
            if not (moved_x or moved_y):
                settled = True
                break
        if not settled and status[i] != OUTFLOW:  # pathological bounces: clamp into the box
            x[i] = min(max(x[i], bounds[0]), bounds[1])
            if dim == 2:
                y[i] = min(max(y[i], bounds[2]), bounds[3])


@kernel
def _compact(x, y, u, v, d, T, count, cell, status, n, rho, removed, outflow):
    """Stable in-place compaction of the first ``n`` parcels; returns the new length.

    Parcels with status ``DEAD`` are tallied in ``removed``, ``OUTFLOW`` in ``outflow``.
    """
    j = 0
    one_rho = rho.size == 1
    for i in range(n):
        s = status[i]
        if s < DEAD:
            if j != i:
                x[j] = x[i]
                y[j] = y[i]
                u[j] = u[i]
                v[j] = v[i]
                d[j] = d[i]
                T[j] = T[i]
                count[j] = count[i]
                cell[j] = cell[i]
                status[j] = s
            j += 1
        else:
            r = rho[0] if one_rho else rho[i]
            m = count[i] * (r * _PI_6 * (d[i] * d[i] * d[i]))
            tally = removed if s == DEAD else outflow
            tally[0] += 1.0
            tally[1] += count[i]
            tally[2] += m
            tally[3] += m * u[i]
            tally[4] += m * v[i]
            tally[5] += m * T[i]
    return j


@kernel
def _locate(x, y, cell, x0, dx, nx, y0, dy, ny, first, end):
    """Flat cell index of the parcels ``first:end``, clamped into ``[0, nx) x [0, ny)``."""
    for i in range(first, end):
        ix = int(math.floor((x[i] - x0) / dx))
        ix = min(max(ix, 0), nx - 1)
        iy = 0
        if ny > 1:
            iy = int(math.floor((y[i] - y0) / dy))
            iy = min(max(iy, 0), ny - 1)
        cell[i] = iy * nx + ix


@kernel
def _counting_sort(cell, ncells, offsets, perm):
    """Stable counting sort: ``perm[k]`` is the old index of the parcel that goes to ``k``."""
    for i in range(cell.size):
        offsets[cell[i] + 1] += 1
    for c in range(ncells):
        offsets[c + 1] += offsets[c]
    fill = offsets[:-1].copy()
    for i in range(cell.size):
        c = cell[i]
        perm[fill[c]] = i
        fill[c] += 1


@kernel
def _gather(a, perm, out, first, end):
    """``out[k] = a[perm[k]]`` for ``k`` in ``first:end``."""
    for k in range(first, end):
        out[k] = a[perm[k]]
