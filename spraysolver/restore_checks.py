"""Sense checks of a state restored from a checkpoint, made whatever its signature.

A signature (``spraysolver.signing``) tells who wrote a checkpoint, not whether its values
make sense: a checkpoint accepted with ``--trust-checkpoint``, or written by a faulty
version, could carry a time beyond the end, parcels that no injector released or a
negative density, and the resumed run would go on from it without a word. After
``Simulation.restore`` every value is checked against the case and against itself:

- every floating-point value is finite;
- ``0 <= time <= time.end``; the step count equals the steps the time-step limits counted;
- the output progress is consistent: ``next_output`` equals the ``fields.nc`` records
  written (the first output is at ``t = 0``), the time lies within the output interval
  that ends at ``next_output * interval``, and ``parcels.nc`` has as many snapshots when the
  case writes them (none otherwise); ``checkpoint.verify_outputs`` then checks those
  records against the files;
- the gas density and pressure are positive in every cell;
- every parcel is physical (``Spray.first_bad``), in a cell of the mesh, with a known
  status; the parcels in the store are the initial ones plus those injected less those
  removed and flowed out; each injector released between 0 and all of its parcels, no more
  than one away from the number due by the time (``Injector.due``), drew as many points,
  and the tally of injected parcels and mass agrees with what the injectors released.

A failed check raises ``checkpoint.CheckpointError`` naming the value and what is allowed.
"""

from __future__ import annotations

import numpy as np

from spraysolver.checkpoint import CHECKPOINT_FILE, CheckpointError, Progress
from spraysolver.simulation import TIME_TOLERANCE, Simulation
from spraysolver.spray.parcels import OUTFLOW

MASS_TOLERANCE = 1e-9
"""Relative agreement asked of the injected mass tally and the injectors' ``released *
parcel_mass``: the tally sums ``count * droplet_mass(d, rho_l(T))`` in floating point over
up to millions of parcels (round-off about ``n * 1e-16``), while an edit that drops or adds
parcels changes it by at least one parcel's mass."""


def _refuse(name: str, allowed: str, got: object) -> CheckpointError:
    return CheckpointError(f"{CHECKPOINT_FILE}: {name} must be {allowed} (got {got})")


def check_restored(sim: Simulation, done: Progress, initial_parcels: int, wall_time: float) -> None:
    """Refuse a restored ``sim``, ``done`` and ``wall_time`` (s, the earlier attempts' wall
    time) that make no sense (module docstring); ``initial_parcels`` is the number of
    parcels the case's clouds start with."""
    if not 0.0 <= wall_time < np.inf:
        raise _refuse("wall_time_s", "finite and >= 0", wall_time)
    for name, value in sim.state().items():
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            raise _refuse(name, "finite", "a non-finite value")
    _check_time(sim, done)
    W = sim.gas.interior(sim.gas.update_primitives())
    for index, name in ((0, "U (density)"), (3, "U (pressure)")):
        if not (W[index] > 0.0).all():
            raise _refuse(name, "positive in every cell", f"{float(np.min(W[index])):.6g}")
    if sim.spray is not None:
        _check_spray(sim, initial_parcels)


def _check_time(sim: Simulation, done: Progress) -> None:
    """The time, the step count and the output progress (module docstring)."""
    end, interval = sim.case.time.end, sim.case.output_interval
    if not 0.0 <= sim.time <= end:
        raise _refuse("time", f"between 0 and time.end = {end:.6g} s", f"{sim.time:.6g}")
    counted = sum(sim.dt_limits.values())
    if sim.steps != counted or min(sim.dt_limits.values(), default=0) < 0:
        raise _refuse("steps", f"the {counted} steps of dt_limits", sim.steps)
    if sim.parcel_steps < 0:
        raise _refuse("parcel_steps", ">= 0", sim.parcel_steps)
    if done.next_output < 1 or done.field_records != done.next_output:
        allowed = f"the fields.nc records written ({done.field_records})"
        raise _refuse("progress.next_output", allowed, done.next_output)
    slack = TIME_TOLERANCE * interval
    first = (done.next_output - 1) * interval
    last = min(done.next_output * interval, end)
    if not first - slack <= sim.time <= last + slack:
        allowed = f"within the output interval [{first:.6g}, {last:.6g}] s of next_output"
        raise _refuse("time", allowed, f"{sim.time:.6g}")
    snapshots = done.field_records if sim.spray is not None and sim.case.output.parcels else 0
    if done.parcel_records != snapshots or done.parcel_rows < 0:
        raise _refuse("progress.parcel_records", f"{snapshots}", done.parcel_records)


def _check_spray(sim: Simulation, initial_parcels: int) -> None:
    """The parcels and the injectors' counts (module docstring)."""
    spray, grid = sim.spray, sim.grid
    p = spray.parcels
    k, field = spray.first_bad()
    if k >= 0:
        raise _refuse(f"parcel {k} {field}", "finite and physical", getattr(p, field)[k])
    cells = grid.nx * (grid.ny if grid.dim == 2 else 1)
    if p.n and not (0 <= int(p.cell.min()) and int(p.cell.max()) < cells):
        raise _refuse("spray/parcels/cell", f"a cell index in 0..{cells - 1}", "one outside")
    if p.n and not (0 <= int(p.status.min()) and int(p.status.max()) <= OUTFLOW):
        raise _refuse("spray/parcels/status", f"a status code in 0..{OUTFLOW}", "another")
    tallies = {"injected": spray.injected, "parcels/outflow": p.outflow,
               "parcels/removed": p.removed}  # fmt: skip
    for name, tally in tallies.items():
        if tally.values[0] < 0 or tally.values[0] != int(tally.values[0]) or tally.mass < 0:
            raise _refuse(f"spray/{name}", "a whole count and a mass >= 0", tally.values[:3])
    expected = initial_parcels + spray.injected.parcels - p.outflow.parcels - p.removed.parcels
    if p.n != expected:
        allowed = (
            f"the {initial_parcels} initial parcels + {spray.injected.parcels} injected - "
            f"{p.outflow.parcels} flowed out - {p.removed.parcels} removed = {expected}"
        )
        raise _refuse("spray/parcels/n", allowed, p.n)
    released = mass = 0.0
    for n, injector in enumerate(spray.injectors):
        due = injector.due(sim.time)
        if not (0 <= injector.released <= injector.n_int and abs(injector.released - due) <= 1):
            allowed = f"0..{injector.n_int} and within 1 of the {due} due at t = {sim.time:.6g} s"
            raise _refuse(f"spray/injector{n}/released", allowed, injector.released)
        if injector._sampler.drawn != injector.released:
            raise _refuse(f"spray/injector{n}/drawn", f"{injector.released}", "another count")
        released += injector.released
        mass += injector.injected_mass
    if spray.injected.parcels != released:
        raise _refuse("spray/injected", f"{int(released)} parcels", spray.injected.parcels)
    if abs(spray.injected.mass - mass) > MASS_TOLERANCE * max(mass, spray.injected.mass):
        raise _refuse("spray/injected", f"a mass of {mass:.9g} kg", f"{spray.injected.mass:.9g}")
