"""A run: build the objects a case describes, step them to the end time, stream the outputs."""

from __future__ import annotations

import math
import sys
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from spraysolver import __version__, spray_case
from spraysolver.config import Case, DensityWave, Riemann, State, Uniform
from spraysolver.coupling.exchange import Coupler
from spraysolver.gas import initial
from spraysolver.gas.boundaries import BoundaryCondition
from spraysolver.gas.solver import Gas
from spraysolver.gas.thermo import ENERGY, MOM_X, MOM_Y, RHO, RHO_Y, Mixture
from spraysolver.grid import Grid
from spraysolver.output import FIELDS_FILE, PARCELS_FILE, FieldWriter, ParcelWriter, write_run_json
from spraysolver.spray.fuels import Carrier

TIME_TOLERANCE = 1e-9
"""A step that would end within this fraction of dt before an output time is stretched to it."""


class RunFailure(RuntimeError):
    """A run that could not continue; the message says why and where."""


@dataclass
class RunResult:
    """What a finished run reports."""

    steps: int
    time: float
    wall_time: float
    outputs: int


def primitive_state(state: State, mixture: Mixture) -> initial.PrimitiveState:
    """``(rho, u, v, p, Y)`` of a case-file state, converting ``T`` to ``p = rho R(Y) T``."""
    p = (
        state.p
        if state.p is not None
        else state.rho * mixture.gas_constant(state.Y_vapor) * state.T
    )
    return (state.rho, state.u, state.v, p, state.Y_vapor)


class Simulation:
    """The objects of one case, and the loop that advances them."""

    def __init__(self, case: Case) -> None:
        self.case = case
        mesh = case.mesh
        y = mesh.y if mesh.y is not None else [0.0, 1.0]
        self.grid = Grid(mesh.dim, mesh.nx, mesh.ny or 1, mesh.x[0], mesh.x[1], y[0], y[1])
        gas_cfg = case.gas
        vapor = (gas_cfg.vapor.molar_mass, gas_cfg.vapor.cp)
        if case.spray is not None:  # the vapour is the fuel's (same cp_v as the droplet model)
            fuel = spray_case.build_fuel(case.spray)
            vapor = (fuel.molar_mass, fuel.cp_vapour)
        self.mixture = Mixture.from_species(gas_cfg.carrier.molar_mass, gas_cfg.carrier.cp, *vapor)
        boundaries = self._boundaries()
        self.gas = Gas(
            self.grid,
            self.mixture,
            boundaries,
            flux=gas_cfg.flux,
            reconstruction=gas_cfg.reconstruction,
            integrator=case.time.integrator,
        )
        self._initialise()
        self.time = 0.0
        self.steps = 0
        self.dt_limits: dict[str, int] = {}
        """How many steps each time-step limit set (``acoustic``, ``fixed``, ``parcel-cfl``,
        ``lifetime``); the last, shortened step of an output interval counts as ``output``."""
        self.spray = self.coupler = None
        if case.spray is not None:
            kinds = {side: bc.kind for side, bc in boundaries.items()}
            carrier = Carrier.from_gas_constant(self.mixture.R_c, self.mixture.cv_c)
            self.spray = spray_case.build_spray(case, self.grid, carrier, kinds)
            c = case.coupling
            self.coupler = Coupler(
                self.gas, kinds, c.interpolation, c.deposition, c.bandwidth, c.bandwidth_unit,
                c.splitting, c.two_way,
            )  # fmt: skip

    def _boundaries(self) -> dict[str, BoundaryCondition]:
        sides = {}
        for name in ("x_low", "x_high", "y_low", "y_high"):
            side = getattr(self.case.boundary, name)
            if side is None:
                sides[name] = BoundaryCondition("periodic")
            elif side.type == "inflow":
                sides[name] = BoundaryCondition("inflow", primitive_state(side, self.mixture))
            else:
                sides[name] = BoundaryCondition(side.type)
        return sides

    def _initialise(self) -> None:
        init, U, grid, mix = self.case.initial, self.gas.U, self.grid, self.mixture
        if isinstance(init, Uniform):
            initial.uniform(U, grid, mix, primitive_state(init, mix))
        elif isinstance(init, Riemann):
            left, right = primitive_state(init.left, mix), primitive_state(init.right, mix)
            initial.riemann(U, grid, mix, left, right, init.axis, init.position)
        elif isinstance(init, DensityWave):
            state = primitive_state(init, mix)
            initial.density_wave(U, grid, mix, state, init.amplitude, tuple(init.wavenumber))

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
        time = self.case.time
        if time.dt is not None:
            return time.dt, "fixed"
        dt, limit = self.case.cfl / rate, "acoustic"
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
                self.coupler.lifetime_floor = self.case.cfl / rate
                life = time.lifetime_fraction * self.coupler.lifetime
                if life < dt:
                    dt, limit = life, "lifetime"
        return dt, limit

    def step(self, dt: float) -> None:
        """Advance every component by ``dt`` seconds."""
        if self.coupler is not None:
            self.coupler.step(self.spray, self.time, dt)
        else:
            self.gas.advance(dt)
        self.time += dt
        self.steps += 1

    def advance_to(self, target: float, on_step: Callable[[], None] | None = None) -> None:
        """Step until ``self.time == target`` exactly, shortening the last step to land on it;
        ``on_step`` is called after every step (progress display)."""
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
        """Interior fields in DESIGN.md names, shape ``(ny, nx)``."""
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
            "n_parcels": 0.0 if self.spray is None else float(self.spray.parcels.n),
        }
        if self.grid.dim == 2:
            out["momentum_y"] = totals[MOM_Y] + liquid[2]
        if self.spray is not None:
            out["vapor_mass"] = totals[RHO_Y]
            out["injected_mass"] = self.spray.injected.mass
            out["outflow_mass"] = self.spray.parcels.outflow.mass
            if self.spray.injectors:
                out["penetration"] = self.spray.penetration(self.spray.injectors[0].position)
                out["sauter_mean_diameter"] = self.spray.sauter_mean_diameter()
        return out

    def attributes(self) -> dict[str, object]:
        """Global netCDF attributes (DESIGN.md section 4)."""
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
            "n_parcels_target": spray_case.n_parcels_target(self.case),
        }
        if self.spray is not None:
            rule = spray_case.scaling_rule(self.case.parcels)
            attrs["parcel_exponent_b"] = rule.exponent_b(g.dim)
            attrs["parcel_sampling"] = self.case.parcels.sampling
            attrs["fuel"] = self.spray.fuel.name
        if g.dim == 2:
            attrs["dy"] = g.dy
        return attrs

    # ------------------------------------------------------------------ the run

    def run(
        self,
        out_dir: Path,
        progress: bool = False,
        case_dir: Path | None = None,
        on_output: Callable[[Simulation], None] | None = None,
    ) -> RunResult:
        """Run to ``time.end``, writing ``fields.nc`` and ``run.json`` into ``out_dir``.

        ``on_output`` is called after each output is on disk (the files are closed and
        complete then). On a failure ``run.json`` says ``failed`` with the reason, every
        output already written stays readable, and ``RunFailure`` is raised.
        """
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        started = datetime.now(UTC).isoformat(timespec="seconds")
        t0 = wallclock.perf_counter()
        record = {
            "status": "running",
            "spraysolver_version": __version__,
            "case_dir": str(case_dir) if case_dir is not None else None,
            "started": started,
            "end_time_s": self.case.time.end,
            "time_step": "fixed" if self.case.time.dt is not None else f"cfl={self.case.cfl}",
        }
        write_run_json(out_dir, {**record, "steps": 0, "time_s": 0.0, "wall_time_s": 0.0})
        fields = self.fields()
        writer = FieldWriter(
            out_dir / FIELDS_FILE,
            self.grid.x_centres,
            self.grid.y_centres if self.grid.dim == 2 else None,
            list(fields),
            list(self.series()),
            self.attributes(),
        )
        writer.append(self.time, fields, self.series())
        parcel_writer = None
        if self.spray is not None and self.case.output.parcels:
            parcel_writer = ParcelWriter(out_dir / PARCELS_FILE, self.grid.dim, self.attributes())
            parcel_writer.append(self.time, self.spray.parcels)
        end, interval = self.case.time.end, self.case.output_interval
        bar = _progress_bar(end, progress)
        try:
            k = 1
            while self.time < end:
                target = min(k * interval, end)
                if end - target < TIME_TOLERANCE * interval:
                    target = end
                self.advance_to(target, on_step=lambda: bar.update(self.time - bar.n))
                writer.append(self.time, self.fields(), self.series())
                if parcel_writer is not None:
                    parcel_writer.append(self.time, self.spray.parcels)
                k += 1
                write_run_json(out_dir, {**record, **self._progress(t0)})
                if on_output is not None:
                    on_output(self)
        except (RunFailure, OSError) as failure:
            reason = str(failure) if isinstance(failure, RunFailure) else f"output error: {failure}"
            write_run_json(
                out_dir, {**record, **self._progress(t0), "status": "failed", "reason": reason}
            )
            raise RunFailure(reason) from failure
        finally:
            bar.close()
        wall = wallclock.perf_counter() - t0
        cells = self.grid.nx * self.grid.ny
        write_run_json(
            out_dir,
            {
                **record,
                **self._progress(t0),
                "status": "completed",
                "finished": datetime.now(UTC).isoformat(timespec="seconds"),
                "cell_updates_per_s": cells * self.steps / wall if wall > 0 else None,
            },
        )
        return RunResult(steps=self.steps, time=self.time, wall_time=wall, outputs=writer.count)

    def _progress(self, t0: float) -> dict[str, object]:
        out: dict[str, object] = {
            "steps": self.steps,
            "time_s": self.time,
            "wall_time_s": round(wallclock.perf_counter() - t0, 6),
            "dt_limits": dict(sorted(self.dt_limits.items())),
        }
        if self.spray is not None:
            out["n_parcels"] = self.spray.parcels.n
        return out


class _NoBar:
    n = 0.0

    def update(self, _: float) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: float, enabled: bool):
    """A tqdm bar over simulated seconds on an interactive terminal, else a no-op."""
    if not enabled or not sys.stderr.isatty():
        return _NoBar()
    from tqdm import tqdm

    return tqdm(
        total=total,
        desc="simulated",
        bar_format="{desc} {percentage:3.0f}%|{bar}| t = {n:.4g} of {total:.4g} s "
        "[{elapsed} elapsed, {remaining} left]",
        leave=False,
    )
