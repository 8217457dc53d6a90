"""The gas: conservative state on a grid, its right-hand side and its time step."""

from __future__ import annotations

import numpy as np

from spraysolver.gas.boundaries import BoundaryCondition, fill_ghosts
from spraysolver.gas.finite_volume import copy_state, max_signal_rate, stage_kernel
from spraysolver.gas.models import INTEGRATOR
from spraysolver.gas.thermo import NVAR, Mixture, conservative_to_primitive
from spraysolver.gas.transport import max_diffusive_rate
from spraysolver.grid import Grid
from spraysolver.threads import run_pieces, threads_for

MIN_CELLS_PER_THREAD = 2048
"""Cells a thread of the gas step gets at least (a 64 x 32 mesh per thread: about 0.1 ms
of work per stage, against the 10-40 us of starting the threads; smaller meshes run on one)."""

BANDS_PER_THREAD = 4
"""Bands of rows per thread in a stage (``threads.run_pieces``): a thread slowed down by
another process hands its remaining bands to the others. Each band computes one row of y
faces twice (8 bands on 512 rows: 0.7 % more faces)."""


class Gas:
    """Compressible two-species gas advanced by MUSCL + Riemann-solver finite volumes.

    ``U`` is the conservative state ``(rho, rho u, rho v, rho E, rho Y)`` (SI units, see
    ``thermo``) on the ghosted grid; ``source`` has the same layout and holds volumetric
    source rates (per m3 per s) that stay constant over one call of ``advance``: the spray
    coupling writes them, and they change the domain totals by exactly
    ``source * volume * dt`` per step.

    ``transport = "laminar"`` adds viscous, conductive and diffusive fluxes
    (``gas.transport``) with the mixture properties of the vapour ``fuel`` (``Fuel.params``)
    in the ``carrier`` (``Carrier.params``); both are required then and unused inviscid.
    """

    def __init__(
        self,
        grid: Grid,
        mixture: Mixture,
        boundaries: dict[str, BoundaryCondition],
        flux: str = "hllc",
        reconstruction: str = "mc",
        integrator: str = "ssp-rk2",
        transport: str = "inviscid",
        fuel: np.ndarray | None = None,
        carrier: np.ndarray | None = None,
    ) -> None:
        self.grid = grid
        self.mixture = mixture
        self.boundaries = boundaries
        self._stage = stage_kernel(reconstruction, flux, transport)
        self.transport = transport
        if transport != "inviscid" and (fuel is None or carrier is None):
            raise ValueError("laminar transport needs the vapour (fuel) and carrier properties")
        self._fuel = np.zeros(1) if fuel is None else np.asarray(fuel, dtype=float)
        self._carrier = np.zeros(1) if carrier is None else np.asarray(carrier, dtype=float)
        self.stages = INTEGRATOR[integrator].data
        self.thermo = mixture.params
        self.U = grid.field(NVAR)
        self.W = grid.field(NVAR)
        self.source = grid.field(NVAR)
        self._U0 = grid.field(NVAR)
        self._bounds = (grid.gx, grid.gy, grid.nx, grid.ny)
        self._geometry = grid.geometry
        self._pieces = grid.nx * grid.ny // MIN_CELLS_PER_THREAD

    def update_primitives(self) -> np.ndarray:
        """Recompute ``W = (rho, u, v, p, Y)`` from ``U``, ghosts included, and return it."""
        return self.primitives(self.U, self.W)

    def primitives(self, U: np.ndarray, W: np.ndarray) -> np.ndarray:
        """Primitives of any conservative state ``U`` into ``W`` (ghosts filled by this gas's
        boundary conditions); returns ``W``."""
        gx, gy, nx, ny = self._bounds
        with threads_for(self._pieces):
            run_pieces(conservative_to_primitive, ny, U, W, self.thermo, gx, gy, nx)
        fill_ghosts(W, self.grid, self.boundaries)
        return W

    def max_signal_rate(self) -> float:
        """max of ``(|u| + c)/dx + (|v| + c)/dy`` over cells (s-1); NaN if a cell is
        non-finite or non-physical (``rho <= 0`` or ``p <= 0``)."""
        return max_signal_rate(self.U, self.thermo, self._geometry)

    def max_diffusive_rate(self) -> float:
        """max of ``2 nu_max (1/dx^2 + 1/dy^2)`` over cells (s-1), 0 for an inviscid gas
        (``transport.max_diffusive_rate``); the explicit step needs
        ``dt (acoustic + diffusive rate) <= CFL``."""
        if self.transport == "inviscid":
            return 0.0
        W = self.update_primitives()
        return max_diffusive_rate(W, self.thermo, self._fuel, self._carrier, self._geometry)

    def advance(self, dt: float) -> None:
        """Advance ``U`` by ``dt`` seconds with the SSP Runge-Kutta scheme."""
        with threads_for(self._pieces):
            run_pieces(copy_state, self.U.shape[0] * self.U.shape[1], self.U, self._U0)
            for a, b in self.stages:
                self.run_stage(self.update_primitives(), a, b, dt)

    def run_stage(self, W: np.ndarray, a: float, b: float, dt: float) -> None:
        """One Runge-Kutta stage ``U <- a U0 + b (U + dt L(U))`` from the primitives ``W``
        of ``U``, the rows shared among the threads."""
        run_pieces(
            self._stage,
            self.grid.ny,
            W,
            self.U,
            self._U0,
            self.source,
            a,
            b,
            dt,
            self._geometry,
            self.thermo,
            self._fuel,
            self._carrier,
            tasks_per_thread=BANDS_PER_THREAD,
        )

    def interior(self, array: np.ndarray) -> np.ndarray:
        """View of the interior cells of a ghosted ``(nvar, rows, cols)`` array."""
        return array[(slice(None), *self.grid.interior)]

    def totals(self) -> np.ndarray:
        """Domain integrals of the five conservative variables (kg, kg m s-1, J, kg)."""
        return self.interior(self.U).sum(axis=(1, 2)) * self.grid.cell_volume
