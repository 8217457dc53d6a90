"""The gas: conservative state on a grid, its right-hand side and its time step."""

from __future__ import annotations

import numpy as np

from spraysolver.gas.boundaries import BoundaryCondition, fill_ghosts
from spraysolver.gas.finite_volume import copy_state, max_signal_rate, stage_kernel
from spraysolver.gas.models import INTEGRATOR, SIDE_PERIODIC
from spraysolver.gas.thermo import NVAR, Mixture, conservative_to_primitive
from spraysolver.gas.transport import max_diffusive_rate
from spraysolver.grid import Grid
from spraysolver.materials.air import N_CARRIER_PARAMS
from spraysolver.materials.fuels import N_FUEL_PARAMS
from spraysolver.threads import light_rows, run_pieces, threads_for

MIN_CELLS_PER_THREAD = 2048
"""Cells a thread of the gas step gets at least (a 64 x 32 mesh per thread: about 0.1 ms
of work per stage, against the 10-40 us of starting the threads; smaller meshes run on one)."""

BANDS_PER_THREAD = 4
"""Bands of rows per thread in a stage (``threads.run_pieces``): a thread slowed down by
another process hands its remaining bands to the others. Each band computes one row of y
faces twice (8 bands on 512 rows: 0.7 % more faces)."""


def stage_weights(stages: tuple[tuple[float, float], ...]) -> tuple[float, ...]:
    """The weight of each stage's right-hand side in a step of the Shu-Osher stages
    ``U_s = a_s U_0 + b_s (U_{s-1} + dt L_{s-1})`` (``a_s + b_s = 1``):
    ``U_end - U_0 = dt sum_s w_s L_s`` with ``w_s = prod_{q >= s} b_q`` ((1/2, 1/2) for
    SSP-RK2, (1/6, 1/6, 2/3) for SSP-RK3)."""
    weights, product = [], 1.0
    for _, b in reversed(stages):
        product *= b
        weights.append(product)
    return tuple(reversed(weights))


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
        # full-length arrays also when unused: the stage reads them into tuples
        self._fuel = np.zeros(N_FUEL_PARAMS) if fuel is None else np.asarray(fuel, dtype=float)
        self._carrier = (
            np.zeros(N_CARRIER_PARAMS) if carrier is None else np.asarray(carrier, dtype=float)
        )
        self.stages = INTEGRATOR[integrator].data
        self.stage_weights = stage_weights(self.stages)
        self.x_faces = np.zeros((NVAR, grid.ny, 2))
        """Time integrals (s m-2 in the flux's units: kg m-2, kg m-1 s-1, J m-2) of the flux
        the update applied through each boundary x face, ``[variable, row, low/high]``
        (``finite_volume.stage_kernel``)."""
        self.y_faces = np.zeros((NVAR, 2, grid.nx))
        """The same for the boundary y faces, ``[variable, low/high, column]`` (zero in 1D)."""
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
            grain = light_rows(nx)
            run_pieces(conservative_to_primitive, ny, U, W, self.thermo, gx, gy, nx, grain=grain)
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
            rows = self.U.shape[0] * self.U.shape[1]
            run_pieces(copy_state, rows, self.U, self._U0, grain=light_rows(self.U.shape[2]))
            for (a, b), weight in zip(self.stages, self.stage_weights, strict=True):
                self.run_stage(self.update_primitives(), a, b, dt, weight)

    def run_stage(self, W: np.ndarray, a: float, b: float, dt: float, weight: float) -> None:
        """One Runge-Kutta stage ``U <- a U0 + b (U + dt L(U))`` from the primitives ``W``
        of ``U``, the rows shared among the threads; the boundary fluxes it applies are
        added, times ``weight dt``, to ``x_faces`` and ``y_faces``."""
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
            weight * dt,
            self.x_faces,
            self.y_faces,
            self._geometry,
            self.thermo,
            self._fuel,
            self._carrier,
            tasks_per_thread=BANDS_PER_THREAD,
        )

    def interior(self, array: np.ndarray) -> np.ndarray:
        """View of the interior cells of a ghosted ``(nvar, rows, cols)`` array."""
        return array[(slice(None), *self.grid.interior)]

    def boundary_inflow(self) -> np.ndarray:
        """Net inflow of the five conservative variables through the non-periodic sides
        since the start (kg, kg m s-1, J, kg; per m2 / per m of depth like ``totals``):

            B_k = sum over boundary faces of  A_f n_f int F_k dt

        with ``A_f`` the face area (``V / dx`` for x faces, ``V / dy`` for y faces), ``n_f``
        = +1 at a low side and -1 at a high side, and ``int F_k dt`` the accumulated
        ``x_faces``/``y_faces``. This is the flux the finite-volume update applied, so
        ``totals() - totals at t = 0 = B + int source V dt`` to round-off. Wall faces count
        too: the mirrored ghosts make their mass, vapour and energy fluxes vanish (to
        round-off), and their momentum flux is the wall pressure (with laminar transport
        plus the normal viscous stress). Periodic sides are left out (what leaves one enters
        the opposite one)."""
        g = self.grid
        out = np.zeros(NVAR)
        sides = (("x_low", self.x_faces[:, :, 0], 1.0), ("x_high", self.x_faces[:, :, 1], -1.0))
        if g.dim == 2:
            sides += (("y_low", self.y_faces[:, 0], 1.0), ("y_high", self.y_faces[:, 1], -1.0))
        for side, integral, sign in sides:
            if self.boundaries[side].code != SIDE_PERIODIC:
                area = g.cell_volume / (g.dx if side[0] == "x" else g.dy)
                out += sign * area * integral.sum(axis=1)
        return out

    def totals(self) -> np.ndarray:
        """Domain integrals of the five conservative variables (kg, kg m s-1, J, kg)."""
        return self.interior(self.U).sum(axis=(1, 2)) * self.grid.cell_volume
