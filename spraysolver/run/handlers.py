"""The handlers of a run's files: outputs, checkpoints, the failure dump and ``run.json``.

Each is a ``run.handler.Handler``; ``run.driver.run_simulation`` calls them in the order
``OutputFiles``, ``Checkpoints``, ``FailureDump``, ``RunRecord`` (then the caller's
``OnOutput``), so that at an output the checkpoint is written after the output it counts,
and ``run.json`` last, once everything it describes is on disk.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from datetime import UTC, datetime

from spraysolver import __version__, checkpoint
from spraysolver.case.schema import AIR
from spraysolver.output import (
    FIELDS_FILE,
    LAST_GOOD_FILE,
    PARCELS_FILE,
    FieldWriter,
    ParcelWriter,
    write_run_json,
)
from spraysolver.run.handler import Handler, Interrupted, Run
from spraysolver.simulation import RunFailure, Simulation
from spraysolver.threads import threads


class OutputFiles(Handler):
    """``fields.nc`` (and ``parcels.nc``): opened, or continued on resume, at the start; one
    record per output time, its digest chained into ``run.done`` (checked on resume)."""

    def start(self, run: Run) -> None:
        sim, done = run.simulation, run.done
        g = sim.grid
        self.fields = FieldWriter(
            run.out_dir / FIELDS_FILE,
            g.x_centres,
            g.y_centres if g.dim == 2 else None,
            list(sim.fields()),
            list(sim.series()),
            sim.attributes(),
            records=done.field_records if done.field_records else None,
            carrier_is_air=sim.case.gas.carrier.molar_mass == AIR.molar_mass,
            records_per_file=sim.case.output.records_per_file,
        )
        self.parcels = None
        if sim.spray is not None and sim.case.output.parcels:
            self.parcels = ParcelWriter(
                run.out_dir / PARCELS_FILE,
                g.dim,
                sim.attributes(),
                records=(done.parcel_records, done.parcel_rows) if done.field_records else None,
                records_per_file=sim.case.output.records_per_file,
            )
        if not run.resume:
            self._write(sim, done)

    def output(self, run: Run) -> None:
        self._write(run.simulation, run.done)
        run.done.next_output += 1

    def _write(self, sim: Simulation, done: checkpoint.Progress) -> None:
        """Append one output and chain its digest into ``done``."""
        data, series = sim.fields(), sim.series()
        self.fields.append(sim.time, data, series)
        done.field_records = self.fields.count
        record = {
            "time": sim.time,
            **{n: data[n] for n in self.fields.field_names},
            **{n: series[n] for n in self.fields.series_names},
        }
        done.field_variables = sorted(record)
        done.field_digest = checkpoint.chain(done.field_digest, checkpoint.record_digest(record))
        if self.parcels is not None:
            p = sim.spray.parcels
            self.parcels.append(sim.time, p)
            done.parcel_records, done.parcel_rows = self.parcels.count, self.parcels.written
            record = {
                "time": sim.time,
                "row_size": p.n,
                **{f"parcel_{n}": getattr(p, n) for n in self.parcels.names},
            }
            done.parcel_variables = sorted(record)
            digest = checkpoint.record_digest(record)
            done.parcel_digest = checkpoint.chain(done.parcel_digest, digest)


class Checkpoints(Handler):
    """The checkpoint: after every ``every``-th output (never for ``every = 0``) and when a
    signal interrupts the run."""

    def __init__(self, every: int) -> None:
        self.every = every

    def output(self, run: Run) -> None:
        if self.every and (run.done.next_output - 1) % self.every == 0:
            save_checkpoint(run)

    def stop(self, run: Run) -> None:
        if isinstance(run.error, Interrupted):
            save_checkpoint(run)


def save_checkpoint(run: Run) -> None:
    """Write the checkpoint of the current state and output progress."""
    sim = run.simulation
    state = {**sim.state(), "wall_time_s": run.elapsed()}
    checkpoint.save(run.out_dir, sim.case.to_toml(), state, run.done)


class FailureDump(Handler):
    """On a ``RunFailure``: the gas state at the start of the failing step in
    ``last_good.nc``, and a note of it in the reason."""

    def stop(self, run: Run) -> None:
        if not isinstance(run.error, RunFailure):
            return
        sim = run.simulation
        g = sim.grid
        with sim.at_last_good() as time:
            if time is None:
                return
            try:
                liquid = ("liquid_mass_density", "parcels_per_cell")
                gas = {k: v for k, v in sim.fields().items() if k not in liquid}
                attributes = {
                    **sim.attributes(),
                    "comment": "gas state at the start of the failing step "
                    "(parcels: see the last checkpoint)",
                }
                dump = FieldWriter(
                    run.out_dir / LAST_GOOD_FILE,
                    g.x_centres,
                    g.y_centres if g.dim == 2 else None,
                    list(gas),
                    [],
                    attributes,
                    carrier_is_air=sim.case.gas.carrier.molar_mass == AIR.molar_mass,
                )
                dump.append(time, gas, {})
            except OSError:
                return
        run.reason += f"; gas state before that step in {LAST_GOOD_FILE}"


class RunRecord(Handler):
    """``run.json``, the one place it is written: ``running`` when the run opens and after
    every output, then the status the run stopped with (``completed``, ``interrupted`` or
    ``failed``, with the reason). A completed run records how far its outputs got and their
    chained digests (``outputs``, a ``checkpoint.Progress``), so that it can be verified
    without a checkpoint (``outdir.verify_completed``)."""

    def open(self, run: Run) -> None:
        sim, case = run.simulation, run.simulation.case
        self.record = {
            "status": "running",
            "spraysolver_version": __version__,
            "case_dir": str(run.case_dir) if run.case_dir is not None else None,
            "started": datetime.now(UTC).isoformat(timespec="seconds"),
            "resumed_at_s": sim.time if run.resume else None,
            "end_time_s": case.time.end,
            "time_step": "fixed" if case.time.dt is not None else f"cfl={case.cfl}",
            "threads": threads(),
        }
        self._write(run)

    def output(self, run: Run) -> None:
        self._write(run)

    def stop(self, run: Run) -> None:
        if run.status == "completed":
            g = run.simulation.grid
            steps = run.simulation.steps
            self._write(
                run,
                status="completed",
                finished=datetime.now(UTC).isoformat(timespec="seconds"),
                cell_updates_per_s=g.nx * g.ny * steps / run.wall if run.wall > 0 else None,
                outputs=dataclasses.asdict(run.done),
            )
        else:
            self._write(run, status=run.status, reason=run.reason)

    def _write(self, run: Run, **extra: object) -> None:
        write_run_json(run.out_dir, {**self.record, **progress_record(run), **extra})


def progress_record(run: Run) -> dict[str, object]:
    """The counters of ``run.json``: steps, work, times and the time-step limits."""
    sim = run.simulation
    out: dict[str, object] = {
        "steps": sim.steps,
        "cell_steps": sim.steps * sim.grid.nx * sim.grid.ny,
        "parcel_steps": sim.parcel_steps,
        "startup_s": run.startup_s,
        "time_s": sim.time,
        "wall_time_s": round(run.elapsed(), 6),
        "dt_limits": dict(sorted(sim.dt_limits.items())),
    }
    if sim.spray is not None:
        out["n_parcels"] = sim.spray.parcels.n
    return out


class OnOutput(Handler):
    """The caller's function, called with the simulation after each output is on disk."""

    def __init__(self, function: Callable[[Simulation], None]) -> None:
        self.function = function

    def output(self, run: Run) -> None:
        self.function(run.simulation)
