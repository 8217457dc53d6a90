"""The liquid phase of a run: parcels, the injectors that feed them, the fuel and the models.

``Spray`` owns plain arrays and objects and calls kernels; it knows nothing of case files
(``spraysolver.case.build`` builds it from one). Liquid totals use the same definitions as
the droplet exchanges of ``spraysolver.spray.droplet`` (so gas + liquid totals are conserved
to round-off): per droplet the mass ``m = rho_l(T) pi d^3 / 6`` and the specific total
energy ``e = h_l(T) + (u^2 + v^2)/2`` with ``h_l = cp_v T - L(T)`` (``fuels.liquid_enthalpy``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from spraysolver.grid import Grid
from spraysolver.jit import kernel
from spraysolver.materials.air import Carrier
from spraysolver.materials.fuels import Fuel, liquid_density, liquid_enthalpy
from spraysolver.spray.injectors import Injector
from spraysolver.spray.models import droplet_parameters
from spraysolver.spray.parcels import (
    FLOAT_FIELDS,
    OUTFLOW,
    ParcelBatch,
    Parcels,
    Tally,
    droplet_mass,
)
from spraysolver.threads import LIGHT_PARCELS, run_pieces

_PI6 = math.pi / 6.0


@kernel
def liquid_totals(d, T, u, v, count, fuel):
    """``(mass kg, x momentum, y momentum kg m s-1, total energy J)`` of the parcels:
    sums of ``count m``, ``count m u``, ``count m v`` and ``count m e`` (module docstring)."""
    mass = mom_x = mom_y = energy = 0.0
    for p in range(d.size):
        t = T[p]
        m = count[p] * liquid_density(t, fuel) * _PI6 * d[p] * d[p] * d[p]
        mass += m
        mom_x += m * u[p]
        mom_y += m * v[p]
        energy += m * (liquid_enthalpy(t, fuel) + 0.5 * (u[p] * u[p] + v[p] * v[p]))
    return mass, mom_x, mom_y, energy


CHECK_PIECE = 65536
"""Parcels per piece of ``first_bad_parcel`` (pieces are checked on separate threads)."""


@kernel
def first_bad_in_pieces(x, y, u, v, d, T, count, found, first, end):
    """For the pieces ``first:end`` of ``CHECK_PIECE`` parcels: ``found[piece]`` the index
    of the first parcel of the piece with a non-finite value, ``d < 0``, ``T <= 0`` or
    ``count < 0``, and the number (0..6) of that field in ``x, y, u, v, d, T, count``
    (left as it is if the piece is sound)."""
    for piece in range(first, end):
        for p in range(piece * CHECK_PIECE, min((piece + 1) * CHECK_PIECE, x.size)):
            values = (x[p], y[p], u[p], v[p], d[p], T[p], count[p])
            k = -1
            for field in range(7):
                if k < 0 and not math.isfinite(values[field]):
                    k = field
            if k < 0 and not d[p] >= 0.0:
                k = 4
            if k < 0 and not T[p] > 0.0:
                k = 5
            if k < 0 and not count[p] >= 0.0:
                k = 6
            if k >= 0:
                found[piece, 0], found[piece, 1] = p, k
                break


def first_bad_parcel(*arrays: np.ndarray) -> tuple[int, int]:
    """``(index, field number)`` of the first unsound parcel of ``x, y, u, v, d, T, count``
    (``first_bad_in_pieces``), ``(-1, -1)`` if every parcel is sound."""
    pieces = -(-arrays[0].size // CHECK_PIECE)
    found = np.full((pieces, 2), -1, dtype=np.int64)
    run_pieces(first_bad_in_pieces, pieces, *arrays, found)
    bad = np.flatnonzero(found[:, 0] >= 0)
    return (int(found[bad[0], 0]), int(found[bad[0], 1])) if bad.size else (-1, -1)


@kernel
def parcel_densities(T, fuel, out, first, end):
    """``out[p] = rho_l(T[p])`` (kg m-3) for the parcels ``first:end``."""
    for p in range(first, end):
        out[p] = liquid_density(T[p], fuel)


class Spray:
    """Parcels plus the fuel (``fuel``), film carrier (``carrier``), model codes
    (``spray.droplet.resolve_models``), the models' parameters ``model_params``
    (``Param.key -> value``, e.g. ``{"d2_rate": 1e-7}``, see ``spray.models.DROPLET_PARAMS``),
    parcel boundary codes (``spray.parcels.boundary_codes``) and injectors."""

    def __init__(
        self,
        fuel: Fuel,
        carrier: Carrier,
        codes: tuple[int, int, int],
        model_params: Mapping[str, float],
        sides: np.ndarray,
        injectors: list[Injector],
    ) -> None:
        self.fuel = fuel
        self.fuel_params = fuel.params
        self.carrier_params = carrier.params
        self.codes = tuple(int(code) for code in codes)
        self.model_params = droplet_parameters(model_params)
        self.sides = sides
        self.injectors = injectors
        self.parcels = Parcels()
        self.injected = Tally()
        """Parcels, droplets, mass and momentum released by the injectors so far."""
        self.injected_energy = 0.0
        """Total energy ``sum count m e`` of the parcels released so far, as released (J)."""
        self.outflow_energy = 0.0
        """Total energy of the parcels carried out through outflow sides so far (J)."""
        self.wall_change = np.zeros(3)
        """Change of the liquid's x and y momentum (kg m s-1) and total energy (J) by the
        reflect and stick sides so far (the impulse the walls gave the liquid)."""

    def add(self, batch: ParcelBatch) -> None:
        """Append a batch of parcels (an initial cloud, or injected parcels)."""
        self.parcels.add_batch(batch)

    def inject(self, t: float, dt: float) -> tuple[slice, np.ndarray]:
        """Append the parcels every injector owes for ``[t, t + dt)`` (s) to the store, as
        they are at release, and tally them in ``injected``. Returns where they are in the
        store and each one's delay ``t_k - t`` (s) from the step's start to its release
        time ``t_k`` (``Injector.parcels_for_step``; within ``[0, dt]``): the step that
        creates a parcel advances it by ``dt - delay`` only (``coupling.parcel_step``), so
        it enters when it is due, not at the start of the step."""
        start = self.parcels.n
        delays = []
        for injector in self.injectors:
            batch = injector.parcels_for_step(t, dt)
            n = batch.x.size
            if n:
                self.add(batch)
                rho = np.empty(n)
                run_pieces(parcel_densities, n, batch.T, self.fuel_params, rho, grain=LIGHT_PARCELS)
                m = batch.count * droplet_mass(batch.d, rho)
                sums = (np.sum(batch.count), np.sum(m), m @ batch.u, m @ batch.v, m @ batch.T)
                self.injected.values += (n, *sums)
                self.injected_energy += liquid_totals(
                    batch.d, batch.T, batch.u, batch.v, batch.count, self.fuel_params
                )[3]
                delays.append(np.clip(batch.t_inject - t, 0.0, dt))
        delay = np.concatenate(delays) if delays else np.empty(0)
        return slice(start, self.parcels.n), delay

    def first_bad(self) -> tuple[int, str]:
        """``(index, field name)`` of the first non-finite or non-physical parcel, or
        ``(-1, "")`` (see ``first_bad_parcel``)."""
        p = self.parcels
        k, field = first_bad_parcel(p.x, p.y, p.u, p.v, p.d, p.T, p.count)
        return int(k), FLOAT_FIELDS[field] if k >= 0 else ""

    def densities(self) -> np.ndarray:
        """Liquid density of every parcel at its temperature (kg m-3)."""
        out = np.empty(self.parcels.n)
        n, fuel = self.parcels.n, self.fuel_params
        run_pieces(parcel_densities, n, self.parcels.T, fuel, out, grain=LIGHT_PARCELS)
        return out

    def totals(self) -> tuple[float, float, float, float]:
        """Liquid mass (kg), momentum (kg m s-1) and total energy (J) in the domain (per m2
        of cross-section in 1D, per m of depth in 2D)."""
        p = self.parcels
        return liquid_totals(p.d, p.T, p.u, p.v, p.count, self.fuel_params)

    def apply_boundaries(self, grid: Grid) -> None:
        """Wrap, reflect, stick or remove parcels that left the box, tallying the outflow,
        and drop fully evaporated parcels (their mass is already in the gas): one
        compaction pass (``Parcels.compact``) removes both.

        Only parcels not strictly inside the box can change (``Parcels.outside``); their
        liquid totals (``liquid_totals``) before and after the side treatment give
        ``wall_change`` (an outflow parcel keeps its velocity: it adds nothing there) and
        those marked ``OUTFLOW`` give ``outflow_energy``."""
        p = self.parcels
        rho = self.densities()
        near = p.outside(grid)
        before = self._totals_of(near)
        p.apply_sides(grid, self.sides)
        self.wall_change += (self._totals_of(near) - before)[1:]
        self.outflow_energy += self._totals_of(near[p.status[near] == OUTFLOW])[3]
        p.compact(rho)

    def _totals_of(self, index: np.ndarray) -> np.ndarray:
        """``liquid_totals`` of the parcels ``index``, as an array."""
        p = self.parcels
        return np.array(
            liquid_totals(
                p.d[index], p.T[index], p.u[index], p.v[index], p.count[index], self.fuel_params
            )
        )

    def masses(self) -> np.ndarray:
        """Liquid mass of every parcel (kg, per unit depth / area)."""
        return self.parcels.masses(self.densities())

    def on_mesh(self, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """``(liquid mass density kg m-3, parcels per cell)`` on the interior cells, shape
        ``(ny, nx)``: each parcel counted in the cell that contains it."""
        cells = grid.nx * grid.ny
        cell = self.parcels.locate(grid)
        mass = np.bincount(cell, weights=self.masses(), minlength=cells)
        number = np.bincount(cell, minlength=cells).astype(np.float64)
        shape = (grid.ny, grid.nx)
        return mass.reshape(shape) / grid.cell_volume, number.reshape(shape)

    def sauter_mean_diameter(self) -> float:
        """``D32 = sum count d^3 / sum count d^2`` over the parcels (m); 0 when there is no
        liquid (no parcels, or only droplets of zero size, as before an injection starts),
        like ``penetration``, so that a time series of it is defined at every output."""
        p = self.parcels
        d2 = p.count * p.d * p.d
        total = float(np.sum(d2))
        return float(np.sum(d2 * p.d)) / total if total > 0.0 else 0.0

    def penetration(self, origin: tuple[float, float], fraction: float = 0.95) -> float:
        """Liquid penetration (m): the distance from ``origin`` within which ``fraction`` of
        the liquid mass lies (0 without liquid)."""
        p = self.parcels
        if p.n == 0:
            return 0.0
        r = np.hypot(p.x - origin[0], p.y - origin[1])
        order = np.argsort(r, kind="stable")
        cumulative = np.cumsum(self.masses()[order])
        k = int(np.searchsorted(cumulative, fraction * cumulative[-1]))
        return float(r[order][min(k, p.n - 1)])
