"""The coupled step: gas transport and the parcel exchange, composed by operator splitting.

Two operators (Crowe, Sharma & Stock 1977, particle-source-in-cell):

* ``G(h)``: gas transport, ``Gas.advance(h)`` (finite volumes, no source);
* ``P(h)``: the parcels over ``h`` (``coupling.parcel_step``: interpolation, droplet ODEs,
  deposition, motion) and, with two-way coupling, the gas change ``U += S h`` by the
  deposited source rates ``S`` (the gas receives exactly what the parcels lose).

Splittings (``coupling.models.SPLITTING``):

* ``strang``: ``G(h/2) P(h) G(h/2)`` (Strang 1968). ``P`` itself is second order: each parcel
  samples the gas at the step's midpoint, estimated as ``U + S_prev h/2`` with the source
  rates of the previous step (``S`` changes by O(h) between steps, so the estimate is
  O(h^2)), at the predicted midpoint of its path, where its sources are also deposited. The
  composition is second order in time (Strang's argument needs each operator to be at least
  second order).
* ``lie``: ``G(h) P(h)``, with the parcels sampling the gas as it is and depositing at their
  start positions: first order, the sequential coupling of most spray codes, kept for
  comparison.

The gas transport of ``strang`` costs two half steps (twice the gas work of ``lie``); the
parcel work, usually dominant, is one pass per step for both.

The exchange is explicit: stable and accurate while ``h`` is small against the coupled
relaxation time ``tau_p / (1 + m_l/m_g)``; ``time.parcel_cfl`` and ``time.lifetime_fraction``
add step limits from the spray.
"""

from __future__ import annotations

import numpy as np

from spraysolver.coupling.deposition import bandwidth_cells, boundary_codes
from spraysolver.coupling.models import DEPOSITION, INTERPOLATION, SPLITTING
from spraysolver.coupling.parcel_step import StepInputs, parcel_step_kernel
from spraysolver.gas.solver import Gas
from spraysolver.gas.thermo import NVAR
from spraysolver.spray.spray import Spray


class Coupler:
    """Advances gas and spray together by one step of a splitting (module docstring)."""

    def __init__(
        self,
        gas: Gas,
        gas_kinds: dict[str, str],
        interpolation: str = "linear",
        deposition: str = "nearest",
        bandwidth: float = 2.0,
        bandwidth_unit: str = "cells",
        splitting: str = "strang",
        two_way: bool = True,
    ) -> None:
        for registry, name in (
            (INTERPOLATION, interpolation),
            (DEPOSITION, deposition),
            (SPLITTING, splitting),
        ):
            registry.code(name)  # ValueError naming the allowed values
        grid = gas.grid
        self.gas = gas
        self.splitting = splitting
        self.two_way = two_way
        self._schemes = (interpolation, deposition)
        self._kernel = None
        self._bc = boundary_codes(gas_kinds)
        self._h = bandwidth_cells(bandwidth, bandwidth_unit, grid.dx, grid.dy)
        self.source = grid.field(NVAR)
        """Source rates of the last parcel step (kg m-3 s-1, ..., layout of ``Gas.U``)."""
        self._U_mid = grid.field(NVAR)
        self._W_mid = grid.field(NVAR)
        self.lifetime = np.inf
        """Shortest remaining droplet lifetime seen in the last parcel step (s), over the
        droplets that live at least ``lifetime_floor`` (s) longer."""
        self.lifetime_floor = 0.0

    def step(self, spray: Spray, t: float, dt: float) -> None:
        """Advance gas and spray from ``t`` to ``t + dt`` (s)."""
        if self.splitting == "strang":
            self.gas.advance(0.5 * dt)
            self._parcels(spray, t, dt, midpoint=True)
            self.gas.advance(0.5 * dt)
        else:
            self.gas.advance(dt)
            self._parcels(spray, t, dt, midpoint=False)
        spray.apply_boundaries(self.gas.grid)  # its compaction also drops the evaporated

    def _parcels(self, spray: Spray, t: float, dt: float, midpoint: bool) -> None:
        """The operator ``P(dt)``: the parcel step of the parcels in flight, then the release
        of the parcels due in ``[t, t + dt)`` and their step over the rest of it (``dt`` less
        their delay, ``Spray.inject``), sampling the same gas; then ``U += S dt`` with
        two-way coupling (both steps deposit into ``S``)."""
        gas, S = self.gas, self.source
        if midpoint and self.two_way:
            np.multiply(S, 0.5 * dt, out=self._U_mid)
            self._U_mid += gas.U
            W = gas.primitives(self._U_mid, self._W_mid)
        else:
            W = gas.update_primitives()
        S.fill(0.0)
        p = spray.parcels
        if self._kernel is None:  # bound at the first step: the model codes are the spray's
            self._kernel = parcel_step_kernel(*self._schemes, spray.codes)
        droplet = (spray.fuel_params, spray.carrier_params, spray.model_params)
        inputs = StepInputs(
            W,
            gas.thermo,
            S,
            1.0 / (gas.grid.cell_volume * dt),
            gas.grid.geometry,
            self._bc,
            self._h,
            dt,
            droplet,
            midpoint,
            self.lifetime_floor,
        )
        self.lifetime = self._kernel.advance(p, gas.grid, inputs)
        new, delay = spray.inject(t, dt)
        if delay.size:
            released = tuple(a[new] for a in p.arrays)
            self.lifetime = min(self.lifetime, self._kernel(inputs, released, delay))
        if self.two_way:
            np.multiply(S, dt, out=self._U_mid)
            gas.U += self._U_mid
