"""A run: step the objects a case describes (built by ``case.build``) to the end time, and
stream the outputs."""

from __future__ import annotations

import json
import math
import signal
import sys
import threading
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from spraysolver import __version__, checkpoint
from spraysolver.case.build import build
from spraysolver.case.schema import AIR, Case
from spraysolver.gas.thermo import ENERGY, MOM_X, MOM_Y, RHO, RHO_Y
from spraysolver.output import (
    FIELDS_FILE,
    LAST_GOOD_FILE,
    PARCELS_FILE,
    FieldWriter,
    ParcelWriter,
    write_run_json,
)
from spraysolver.threads import threads

TIME_TOLERANCE = 1e-9
"""A step that would end within this fraction of dt before an output time is stretched to it."""


class RunFailure(RuntimeError):
    """A run that could not continue; the message says why and where."""


class Interrupted(RuntimeError):
    """A run stopped by SIGINT or SIGTERM after a checkpoint (``signal`` is its number)."""

    def __init__(self, message: str, signal: int = 0) -> None:
        super().__init__(message)
        self.signal = signal


class _StopOnSignal:
    """Within the block, SIGINT and SIGTERM only record the signal (the step loop stops
    at the end of the current step); the previous handlers are restored on exit. Outside
    the main thread (no signal handlers there) it records nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name if self.signal else ""

    def _record(self, signum: int, _frame) -> None:
        self.signal = signum

    def __enter__(self) -> _StopOnSignal:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._record)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def pass_on(self) -> None:
        """Deliver a signal that arrived after the last step (the run completed anyway) to
        the handler that was in place before the block, when that handler is the caller's
        own (a campaign stopping between its runs); Python's defaults are not called, since
        the run they would stop has already finished."""
        previous = self._previous.get(self.signal) if self.signal is not None else None
        defaults = (signal.default_int_handler, signal.SIG_DFL, signal.SIG_IGN, None)
        if callable(previous) and previous not in defaults:
            previous(self.signal, None)


@dataclass
class RunResult:
    """What a finished run reports."""

    steps: int
    time: float
    wall_time: float
    outputs: int


class Simulation:
    """The objects of one case, and the loop that advances them."""

    def __init__(self, case: Case) -> None:
        self.case = case
        built = build(case)
        self.grid, self.mixture, self.carrier = built.grid, built.mixture, built.carrier
        self.gas, self.spray, self.coupler = built.gas, built.spray, built.coupler
        self.time = 0.0
        self.steps = 0
        self.parcel_steps = 0
        """Parcels in flight summed over the steps taken (the parcel work of the run)."""
        self.startup_s: float | None = None
        """Wall time of this process's run until its first step had finished (s): numba's
        compilation or cache load and the first output, which do not scale with the work."""
        self.dt_limits: dict[str, int] = {}
        """How many steps each time-step limit set (``acoustic``, ``diffusive``, ``fixed``,
        ``parcel-cfl``, ``lifetime``); the last, shortened step of an output interval counts
        as ``output``."""
        self._good_U = self.gas.U.copy()  # the state at the start of the current step
        self._good_time: float | None = None
        self._stop: _StopOnSignal | None = None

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
                self.coupler.lifetime_floor = self.case.cfl / rate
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
            if self._stop is not None and self._stop.signal is not None:
                raise Interrupted(
                    f"stopped by {self._stop.name} at t = {self.time:.6g} s", self._stop.signal
                )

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

    # ------------------------------------------------------------------ the run

    def run(
        self,
        out_dir: Path,
        progress: bool = False,
        case_dir: Path | None = None,
        on_output: Callable[[Simulation], None] | None = None,
        resume: bool = False,
    ) -> RunResult:
        """Run to ``time.end``, writing ``fields.nc`` and ``run.json`` into ``out_dir``
        (and ``parcels.nc`` and checkpoints when the case asks for them).

        ``on_output`` is called after each output is on disk (the files are closed and
        complete then). With ``resume`` the run continues from ``out_dir``'s checkpoint
        (``checkpoint.CheckpointError`` if there is none for this case). On a failure
        ``run.json`` says ``failed`` with the reason, every output already written stays
        readable, the gas state before the failing step is dumped to ``last_good.nc``, and
        ``RunFailure`` is raised. SIGINT and SIGTERM end the current step, write a
        checkpoint, mark ``run.json`` ``interrupted`` and raise ``Interrupted``.
        """
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        case_toml = self.case.to_toml()
        done = checkpoint.Progress()
        previous_wall = 0.0
        if resume:
            state, done = checkpoint.load(out_dir, case_toml)
            previous_wall = self.restore(state)
            checkpoint.verify_outputs(out_dir, case_toml, self.case.seed, done)
        started = wallclock.perf_counter()
        t0 = started - previous_wall
        record = {
            "status": "running",
            "spraysolver_version": __version__,
            "case_dir": str(case_dir) if case_dir is not None else None,
            "started": datetime.now(UTC).isoformat(timespec="seconds"),
            "resumed_at_s": self.time if resume else None,
            "end_time_s": self.case.time.end,
            "time_step": "fixed" if self.case.time.dt is not None else f"cfl={self.case.cfl}",
            "threads": threads(),
        }
        write_run_json(out_dir, {**record, **self._progress(t0)})
        end, interval = self.case.time.end, self.case.output_interval
        every = self.case.output.checkpoint_every
        bar = _Progress(end, progress, self.time, self._models())
        signals = _StopOnSignal()
        try:
            writers = self._writers(out_dir, done)
            if not resume:
                self._write_output(writers, done)
            with signals:
                self._stop = signals
                while self.time < end:
                    target = min(done.next_output * interval, end)
                    if end - target < TIME_TOLERANCE * interval:
                        target = end
                    self.advance_to(target, on_step=lambda: self._tick(bar, started))
                    self._write_output(writers, done)
                    done.next_output += 1
                    if every and (done.next_output - 1) % every == 0:
                        self.save_checkpoint(out_dir, done, t0)
                    write_run_json(out_dir, {**record, **self._progress(t0)})
                    if on_output is not None:
                        on_output(self)
        except Interrupted as stop:
            self.save_checkpoint(out_dir, done, t0)
            write_run_json(
                out_dir,
                {**record, **self._progress(t0), "status": "interrupted", "reason": str(stop)},
            )
            raise
        except KeyboardInterrupt:  # SIGINT before the step loop's handler (start-up)
            write_run_json(
                out_dir, {**record, **self._progress(t0), "status": "interrupted",
                          "reason": "SIGINT while starting, before the first checkpoint"},
            )  # fmt: skip
            raise
        except (RunFailure, OSError, MemoryError) as failure:
            reason = (
                str(failure) if isinstance(failure, RunFailure)
                else "out of memory" if isinstance(failure, MemoryError)
                else f"output error: {failure}"
            )  # fmt: skip
            if isinstance(failure, RunFailure):
                reason += self._dump_last_good(out_dir)
            write_run_json(
                out_dir, {**record, **self._progress(t0), "status": "failed", "reason": reason}
            )
            raise RunFailure(reason) from failure
        finally:
            self._stop = None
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
        signals.pass_on()  # a signal after the last step stops a campaign between its runs
        return RunResult(
            steps=self.steps, time=self.time, wall_time=wall, outputs=done.field_records
        )

    # ------------------------------------------------------------------ files

    def _writers(self, out_dir: Path, done: checkpoint.Progress) -> tuple:
        """The fields writer (and parcel writer, or None), new or continuing ``done``."""
        g = self.grid
        fields = FieldWriter(
            out_dir / FIELDS_FILE, g.x_centres, g.y_centres if g.dim == 2 else None,
            list(self.fields()), list(self.series()), self.attributes(),
            records=done.field_records if done.field_records else None,
            carrier_is_air=self.case.gas.carrier.molar_mass == AIR.molar_mass,
        )  # fmt: skip
        parcels = None
        if self.spray is not None and self.case.output.parcels:
            parcels = ParcelWriter(
                out_dir / PARCELS_FILE, g.dim, self.attributes(),
                records=(done.parcel_records, done.parcel_rows) if done.field_records else None,
            )  # fmt: skip
        return fields, parcels

    def _write_output(self, writers: tuple, done: checkpoint.Progress) -> None:
        """Append one output; its digest goes into ``done`` (checked on resume)."""
        fields, parcels = writers
        data, series = self.fields(), self.series()
        fields.append(self.time, data, series)
        done.field_records = fields.count
        record = {"time": self.time, **{n: data[n] for n in fields.field_names},
                  **{n: series[n] for n in fields.series_names}}  # fmt: skip
        done.field_variables = sorted(record)
        done.field_digest = checkpoint.chain(done.field_digest, checkpoint.record_digest(record))
        if parcels is not None:
            p = self.spray.parcels
            parcels.append(self.time, p)
            done.parcel_records, done.parcel_rows = parcels.count, parcels.written
            record = {"time": self.time, "row_size": p.n,
                      **{f"parcel_{n}": getattr(p, n) for n in parcels.names}}  # fmt: skip
            done.parcel_variables = sorted(record)
            digest = checkpoint.record_digest(record)
            done.parcel_digest = checkpoint.chain(done.parcel_digest, digest)

    def state(self) -> dict[str, np.ndarray]:
        """Everything the run needs to continue exactly, as arrays (see
        ``spraysolver.checkpoint``)."""
        out: dict[str, object] = {
            "U": self.gas.U, "time": self.time, "steps": self.steps,
            "parcel_steps": self.parcel_steps, "dt_limits": json.dumps(self.dt_limits),
        }  # fmt: skip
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

    def save_checkpoint(self, out_dir: Path, done: checkpoint.Progress, t0: float) -> None:
        """Write the checkpoint of the current state and output progress."""
        state = {**self.state(), "wall_time_s": wallclock.perf_counter() - t0}
        checkpoint.save(out_dir, self.case.to_toml(), state, done)

    def _dump_last_good(self, out_dir: Path) -> str:
        """Write the gas state at the start of the failing step to ``last_good.nc``;
        returns the text added to the failure reason."""
        if self._good_time is None:
            return ""
        g = self.grid
        self.gas.U, self._good_U = self._good_U, self.gas.U  # fields() of the good state
        try:
            liquid = ("liquid_mass_density", "parcels_per_cell")
            gas = {k: v for k, v in self.fields().items() if k not in liquid}
            attributes = {**self.attributes(), "comment": "gas state at the start of the "
                          "failing step (parcels: see the last checkpoint)"}  # fmt: skip
            dump = FieldWriter(
                out_dir / LAST_GOOD_FILE,
                g.x_centres,
                g.y_centres if g.dim == 2 else None,
                list(gas),
                [],
                attributes,
                carrier_is_air=self.case.gas.carrier.molar_mass == AIR.molar_mass,
            )
            dump.append(self._good_time, gas, {})
        except OSError:
            return ""
        finally:
            self.gas.U, self._good_U = self._good_U, self.gas.U
        return f"; gas state before that step in {LAST_GOOD_FILE}"

    def _tick(self, bar: _Progress, started: float) -> None:
        """After every step of ``run``: the start-up time once, and the progress display."""
        if self.startup_s is None:
            self.startup_s = round(wallclock.perf_counter() - started, 6)
        bar.update(self.time)

    def _models(self) -> str:
        """The models whose kernels this run compiles, for the compile notice."""
        gas = self.case.gas
        text = f"the {gas.flux} / {gas.reconstruction} gas step"
        if self.spray is not None:
            spray = self.case.spray
            text += f" and the {spray.drag} / {spray.heat} / {spray.evaporation} droplets"
        return text

    def _progress(self, t0: float) -> dict[str, object]:
        out: dict[str, object] = {
            "steps": self.steps,
            "cell_steps": self.steps * self.grid.nx * self.grid.ny,
            "parcel_steps": self.parcel_steps,
            "startup_s": self.startup_s,
            "time_s": self.time,
            "wall_time_s": round(wallclock.perf_counter() - t0, 6),
            "dt_limits": dict(sorted(self.dt_limits.items())),
        }
        if self.spray is not None:
            out["n_parcels"] = self.spray.parcels.n
        return out


COMPILE_NOTICE_AFTER = 2.0
"""Seconds the first step may take before the run says that it is compiling kernels (a warm
start loads them from numba's cache in well under a second)."""


class _Progress:
    """What a run shows while it goes: a tqdm bar over simulated seconds on an interactive
    terminal, and on any stderr one line if the first step (which compiles the numba
    kernels, or loads them from the cache) takes longer than ``COMPILE_NOTICE_AFTER``."""

    def __init__(self, total: float, enabled: bool, start: float, models: str) -> None:
        self._bar = None
        self._timer: threading.Timer | None = None
        self._first = True
        if not enabled:
            return
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                initial=start,
                desc="first step (loading or compiling kernels)",
                bar_format="{desc} {percentage:3.0f}%|{bar}| t = {n:.4g} of {total:.4g} s "
                "[{elapsed} elapsed, {remaining} left]",
                leave=False,
            )
        message = (
            f"spraysolver: compiling the numba kernels for {models} (first run after an "
            "install or an edit of the code: about 20 s for the gas alone, 40 s with "
            "droplets, on 2 cores; cached afterwards)"
        )
        self._timer = threading.Timer(COMPILE_NOTICE_AFTER, self._notice, (message,))
        self._timer.daemon = True
        self._timer.start()

    def _notice(self, message: str) -> None:
        if self._bar is not None:
            self._bar.write(message, file=sys.stderr)
            self._bar.set_description("compiling kernels")
        else:
            print(message, file=sys.stderr, flush=True)

    def update(self, time: float) -> None:
        """Called after every step with the simulated time reached."""
        if self._first:
            self._first = False
            if self._timer is not None:
                self._timer.cancel()
            if self._bar is not None:
                self._bar.set_description("simulated", refresh=False)
        if self._bar is not None:
            self._bar.update(time - self._bar.n)

    def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        if self._bar is not None:
            self._bar.close()
