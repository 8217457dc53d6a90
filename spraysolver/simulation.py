"""The state of a run and its step: the objects a case describes (built by ``case.build``),
advanced from one time to the next, with the diagnostics the outputs are made of.

The run loop that drives it to the end time, and writes the outputs, is ``run.driver``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from spraysolver import __version__, checkpoint
from spraysolver.case.build import build
from spraysolver.case.schema import Case
from spraysolver.gas.thermo import ENERGY, MOM_X, MOM_Y, RHO, RHO_Y

TIME_TOLERANCE = 1e-9
"""A step that would end within this fraction of dt before an output time is stretched to it."""


class RunFailure(RuntimeError):
    """A run that could not continue; the message says why and where."""


class Simulation:
    """The objects of one case and the step that advances them."""

    def __init__(self, case: Case) -> None:
        self.case = case
        built = build(case)
        self.grid, self.mixture, self.carrier = built.grid, built.mixture, built.carrier
        self.gas, self.spray, self.coupler = built.gas, built.spray, built.coupler
        self.time = 0.0
        self.steps = 0
        self.parcel_steps = 0
        """Parcels in flight summed over the steps taken (the parcel work of the run)."""
        self.dt_limits: dict[str, int] = {}
        """How many steps each time-step limit set (``acoustic``, ``diffusive``, ``fixed``,
        ``parcel-cfl``, ``lifetime``); the last, shortened step of an output interval counts
        as ``output``."""
        self._good_U = self.gas.U.copy()  # the state at the start of the current step
        self._good_time: float | None = None
        self._lifetime_floor: float | None = None
        """The acoustic step of the last ``stable_dt`` (s), handed to the coupler by
        ``step``: droplets that vanish within it do not limit the next step."""

    # ------------------------------------------------------------------ stepping

    def stable_dt(self) -> tuple[float, str]:
        """The time step the case asks for (s) and the limit that set it: ``fixed``, or the
        acoustic ``cfl / max signal rate``, lowered by the spray limits ``parcel-cfl``
        (``parcel_cfl / max(|u|/dx + |v|/dy)`` over parcels) and ``lifetime``
        (``lifetime_fraction`` times the shortest droplet lifetime of the last step, over the
        droplets that outlive an acoustic step: a droplet about to vanish does not shrink
        the step, so the limit never stalls the run)."""
        rate = self.gas.max_signal_rate()
        if not math.isfinite(rate):
            raise RunFailure(self._describe_bad_state())
        if self.spray is not None:
            self._check_parcels()
        time = self.case.time
        if time.dt is not None:
            return time.dt, "fixed"
        dt, limit = self.case.cfl / rate, "acoustic"
        diffusive = self.gas.max_diffusive_rate()
        if diffusive > 0.0:  # explicit diffusion: dt (acoustic + diffusive rate) <= cfl
            dt = self.case.cfl / (rate + diffusive)
            limit = "diffusive" if diffusive > rate else "acoustic"
        if self.spray is not None:
            p = self.spray.parcels
            if time.parcel_cfl is not None and p.n:
                g = self.grid
                speed = np.abs(p.u) / g.dx + (np.abs(p.v) / g.dy if g.dim == 2 else 0.0)
                fastest = float(np.max(speed))
                if fastest > 0.0 and time.parcel_cfl / fastest < dt:
                    dt, limit = time.parcel_cfl / fastest, "parcel-cfl"
            if time.lifetime_fraction is not None:
                # droplets that vanish within an acoustic step do not limit the next one
                self._lifetime_floor = self.case.cfl / rate
                life = time.lifetime_fraction * self.coupler.lifetime
                if life < dt:
                    dt, limit = life, "lifetime"
        return dt, limit

    def step(self, dt: float) -> None:
        """Advance every component by ``dt`` seconds."""
        np.copyto(self._good_U, self.gas.U)
        self._good_time = self.time
        if self.coupler is not None:
            self.parcel_steps += self.spray.parcels.n
            if self._lifetime_floor is not None:
                self.coupler.lifetime_floor = self._lifetime_floor
            self.coupler.step(self.spray, self.time, dt)
        else:
            self.gas.advance(dt)
        self.time += dt
        self.steps += 1

    def advance_to(self, target: float, on_step: Callable[[], None] | None = None) -> None:
        """Step until ``self.time == target`` exactly, shortening the last step to land on it;
        ``on_step`` is called after every step (the run driver's handlers; it may raise to
        stop the run there)."""
        while self.time < target:
            if self.steps >= self.case.time.max_steps:
                raise RunFailure(
                    f"reached time.max_steps = {self.case.time.max_steps} at t = {self.time:.6g} s"
                )
            dt, limit = self.stable_dt()
            if self.time + dt >= target - TIME_TOLERANCE * dt:
                limit = "output" if target - self.time < dt else limit
                self.step(target - self.time)
                self.time = target
            else:
                self.step(dt)
            self.dt_limits[limit] = self.dt_limits.get(limit, 0) + 1
            if on_step is not None:
                on_step()

    def _check_parcels(self) -> None:
        """Stop on the first parcel with a non-finite or non-physical value."""
        k, name = self.spray.first_bad()
        if k >= 0:
            p = self.spray.parcels
            at = f"x = {p.x[k]:.6g} m" + (f", y = {p.y[k]:.6g} m" if self.grid.dim == 2 else "")
            raise RunFailure(
                f"non-physical parcel state at step {self.steps}, t = {self.time:.6g} s: "
                f"{name} = {getattr(p, name)[k]:.6g} in parcel {k} ({at})"
            )

    def _describe_bad_state(self) -> str:
        """Name the first cell whose state is non-finite or non-physical."""
        W = self.gas.interior(self.gas.update_primitives())
        for index, name in ((0, "rho"), (3, "p")):
            bad = ~(np.isfinite(W[index]) & (W[index] > 0.0))
            if bad.any():
                j, i = np.argwhere(bad)[0]
                return self._where(j, i, name, W[index, j, i])
        bad = ~np.isfinite(W).all(axis=0)
        j, i = np.argwhere(bad)[0]
        return self._where(j, i, "state", np.nan)

    def _where(self, j: int, i: int, name: str, value: float) -> str:
        g = self.grid
        at = f"x = {g.x_centres[i]:.6g} m" + (f", y = {g.y_centres[j]:.6g} m" if g.dim == 2 else "")
        cell = f"cell (i={i}, j={j})" if g.dim == 2 else f"cell i={i}"
        return (
            f"non-physical gas state at step {self.steps}, t = {self.time:.6g} s: "
            f"{name} = {value:.6g} in {cell} ({at})"
        )

    # ------------------------------------------------------------------ diagnostics

    def fields(self) -> dict[str, np.ndarray]:
        """Interior fields in the names of docs/theory.md section 4, shape ``(ny, nx)``."""
        W = self.gas.interior(self.gas.update_primitives())
        rho, u, v, p, Y = W
        T = p / (rho * self.mixture.gas_constant(Y))
        out = {"rho": rho, "u": u, "p": p, "T": T, "Y_vapor": Y}
        if self.grid.dim == 2:
            out["v"] = v
        if self.spray is not None:
            mass, number = self.spray.on_mesh(self.grid)
        else:
            mass = number = np.zeros_like(rho)
        out["liquid_mass_density"] = mass
        out["parcels_per_cell"] = number
        return out

    def series(self) -> dict[str, float]:
        """Domain totals (per unit cross-section in 1D, per unit depth in 2D)."""
        totals = self.gas.totals()
        liquid = (0.0, 0.0, 0.0, 0.0) if self.spray is None else self.spray.totals()
        out = {
            "gas_mass": totals[RHO],
            "liquid_mass": liquid[0],
            "total_mass": totals[RHO] + liquid[0],
            "momentum_x": totals[MOM_X] + liquid[1],
            "total_energy": totals[ENERGY] + liquid[3],
            "n_parcels": 0 if self.spray is None else self.spray.parcels.n,
        }
        if self.grid.dim == 2:
            out["momentum_y"] = totals[MOM_Y] + liquid[2]
        if self.spray is not None:
            out["vapor_mass"] = totals[RHO_Y]
            out["injected_mass"] = self.spray.injected.mass
            out["outflow_mass"] = self.spray.parcels.outflow.mass
            nozzles = [i.position for i in self.spray.injectors if i.position is not None]
            if nozzles:
                out["penetration"] = self.spray.penetration(nozzles[0])
            if self.spray.injectors:
                out["sauter_mean_diameter"] = self.spray.sauter_mean_diameter()
        out.update(self.budget_series())
        return out

    def budget_series(self) -> dict[str, float]:
        """The time-integrated terms that close the domain totals of ``series``
        (docs/theory.md, "Budgets"): for ``q`` the mass, x and y momentum and total energy,

            q(t) - q(0) = injected_q - outflow_q + boundary_q_in + liquid_wall_q

        to round-off. ``boundary_*_in`` (when a gas side is not periodic) is the gas flux
        the finite-volume update applied through the boundary faces, integrated over the
        Runge-Kutta stages with their weights (``Gas.boundary_inflow``; at a slip wall the
        wall pressure impulse); ``injected_*`` what the injectors released, at release;
        ``outflow_*`` the liquid carried out through outflow sides; ``liquid_wall_*`` the
        change of the liquid by reflect and stick sides (``Spray.wall_change``)."""
        out: dict[str, float] = {}
        two_d = self.grid.dim == 2
        if any(bc.kind != "periodic" for bc in self.gas.boundaries.values()):
            inflow = self.gas.boundary_inflow()
            out["boundary_mass_in"] = inflow[RHO]
            out["boundary_momentum_x_in"] = inflow[MOM_X]
            if two_d:
                out["boundary_momentum_y_in"] = inflow[MOM_Y]
            out["boundary_energy_in"] = inflow[ENERGY]
        spray = self.spray
        if spray is not None:
            outflow = spray.parcels.outflow
            terms = {
                "injected": (
                    spray.injected.momentum_x,
                    spray.injected.momentum_y,
                    spray.injected_energy,
                ),
                "outflow": (outflow.momentum_x, outflow.momentum_y, spray.outflow_energy),
                "liquid_wall": tuple(spray.wall_change),
            }
            for name, (mom_x, mom_y, energy) in terms.items():
                out[f"{name}_momentum_x"] = mom_x
                if two_d:
                    out[f"{name}_momentum_y"] = mom_y
                out[f"{name}_energy"] = energy
        return out

    def attributes(self) -> dict[str, object]:
        """Global netCDF attributes (docs/theory.md section 4)."""
        g = self.grid
        attrs: dict[str, object] = {
            "Conventions": "CF-1.10",
            "title": " ".join(self.case.description.split()),
            "source": f"spraysolver {__version__}",
            "spraysolver_version": __version__,
            "case_toml": self.case.to_toml(),
            "seed": self.case.seed,
            "dim": g.dim,
            "dx": g.dx,
            "parcel_rule": self.case.parcels.rule if self.spray is not None else "none",
            "n_parcels_target": self.case.n_parcels_target(),
        }
        if self.spray is not None:
            rule = self.case.parcels.scaling_rule()
            attrs["parcel_exponent_b"] = rule.exponent_b(g.dim)
            attrs["parcel_sampling"] = self.case.parcels.sampling
            attrs["fuel"] = self.spray.fuel.name
        if g.dim == 2:
            attrs["dy"] = g.dy
        return attrs

    # ------------------------------------------------------------------ state

    def state(self) -> dict[str, np.ndarray]:
        """Everything the run needs to continue exactly, as arrays (see
        ``spraysolver.checkpoint``)."""
        out: dict[str, object] = {
            "U": self.gas.U,
            "x_faces": self.gas.x_faces,
            "y_faces": self.gas.y_faces,
            "time": self.time,
            "steps": self.steps,
            "parcel_steps": self.parcel_steps,
            "dt_limits": json.dumps(self.dt_limits),
        }
        if self.coupler is not None:
            out["source"] = self.coupler.source
            out["lifetime"] = self.coupler.lifetime
            out.update({f"spray/{k}": v for k, v in checkpoint.spray_state(self.spray).items()})
        return {k: np.asarray(v) for k, v in out.items()}

    def restore(self, state: dict[str, np.ndarray]) -> float:
        """Continue from a ``state()``; returns the wall time the run had used (s).
        ``checkpoint.CheckpointError`` if an array does not fit this run."""
        check = checkpoint.check_shape
        np.copyto(self.gas.U, check(state, "U", self.gas.U.shape))
        np.copyto(self.gas.x_faces, check(state, "x_faces", self.gas.x_faces.shape))
        np.copyto(self.gas.y_faces, check(state, "y_faces", self.gas.y_faces.shape))
        self.time = float(check(state, "time", ()))
        self.steps = int(check(state, "steps", ()))
        self.parcel_steps = int(check(state, "parcel_steps", ()))
        try:
            limits = json.loads(str(state["dt_limits"]))
            self.dt_limits = {str(k): int(v) for k, v in limits.items()}
        except (KeyError, ValueError, TypeError, AttributeError):
            raise checkpoint.CheckpointError("checkpoint: dt_limits unreadable") from None
        if self.coupler is not None:
            np.copyto(self.coupler.source, check(state, "source", self.coupler.source.shape))
            self.coupler.lifetime = float(check(state, "lifetime", ()))
            checkpoint.restore_spray(self.spray, state)
        return float(check(state, "wall_time_s", ()))

    @contextmanager
    def at_last_good(self) -> Iterator[float | None]:
        """Within the block the gas holds the state at the start of the last step (what
        ``fields()`` then returns), and the block is given that step's start time; ``None``,
        and the current state, before the first step. The current state is back afterwards."""
        if self._good_time is None:
            yield None
            return
        self.gas.U, self._good_U = self._good_U, self.gas.U
        try:
            yield self._good_time
        finally:
            self.gas.U, self._good_U = self._good_U, self.gas.U
