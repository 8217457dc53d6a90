"""Run outputs: ``fields.nc`` and ``parcels.nc`` streamed as the run goes, and ``run.json``.

Writing scheme (what makes the files safe to read during a run). HDF5, under netCDF-4, is
not safe to read while another process modifies the file: a reader holding ``fields.nc``
open (``xarray.open_dataset`` in a notebook) keeps an HDF5 file lock that makes the next
append fail ("NetCDF: HDF error"), and with locking switched off (``HDF5_USE_FILE_LOCKING``)
the reader could see a record half written. So the writer never modifies a file that has
a published name: every output copies the file it goes into to a hidden sibling
(``.fields.nc.writing``), appends the record to the copy, closes it and renames it over
the published name (``os.replace``, atomic on POSIX). A reader that has the file open keeps
the version it opened, complete and unchanging, for as long as it likes; a reader that
opens the name gets the latest complete version; the run never sees the readers. A reader
sees new outputs by opening the file again. A killed run leaves the last published version
of every file complete (and perhaps a stale hidden copy, replaced at the next write).

Bounded files. The copy costs time proportional to the size of the file, so the outputs go
into a set of files of bounded size (``_Sets``, names in ``analysis.outputs``): a file takes
records while they fit in ``SET_BYTES`` (or ``output.records_per_file`` of them), and the next
record starts the next file (``fields_000001.nc``, ...), which appears by the same rename
with that record in it. Every output then costs at most the copy of ``SET_BYTES``, however
many came before (``benchmarks/output_writing.py``); a full file changes no more
(but ``fields.nc``, given the attributes of a set, ``_note_set``, when the second file starts).

``run.json`` is replaced atomically in the same way.

CF: the variables carry ``units``, ``long_name`` and, where the CF standard-name table has
one, ``standard_name``; the files pass the IOOS ``compliance-checker --test=cf:1.8`` but for
the time reference (``docs/theory.md``, "Output files and CF").
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from contextlib import contextmanager, suppress
from pathlib import Path

import netCDF4
import numpy as np

from spraysolver.analysis.outputs import set_path, set_paths

FIELDS_FILE = "fields.nc"
RUN_FILE = "run.json"
PARCELS_FILE = "parcels.nc"
CHECKPOINT_FILE = "checkpoint.npz"
LAST_GOOD_FILE = "last_good.nc"
"""Gas state before the failing step, written when a run fails."""
OUTPUT_FILES = (FIELDS_FILE, RUN_FILE, PARCELS_FILE, CHECKPOINT_FILE, LAST_GOOD_FILE)
"""Every file a run may write into its output directory."""

# name: (units, long_name); "{L}" is replaced by the per-depth unit of a domain total
FIELD_ATTRS = {
    "rho": ("kg m-3", "gas density"),
    "u": ("m s-1", "gas velocity, x component"),
    "v": ("m s-1", "gas velocity, y component"),
    "p": ("Pa", "gas pressure"),
    "T": ("K", "gas temperature"),
    "Y_vapor": ("1", "fuel vapour mass fraction"),
    "liquid_mass_density": ("kg m-3", "liquid mass per unit volume, deposited on the mesh"),
    "parcels_per_cell": ("1", "number of computational parcels in the cell"),
}
SERIES_ATTRS = {
    "gas_mass": ("kg {L}", "gas mass in the domain"),
    "liquid_mass": ("kg {L}", "liquid mass in the domain"),
    "total_mass": ("kg {L}", "gas plus liquid mass in the domain"),
    "momentum_x": ("kg m s-1 {L}", "gas plus liquid x momentum in the domain"),
    "momentum_y": ("kg m s-1 {L}", "gas plus liquid y momentum in the domain"),
    "total_energy": ("J {L}", "gas plus liquid total energy in the domain"),
    "n_parcels": ("1", "computational parcels in the domain"),  # int32: a count
    "vapor_mass": ("kg {L}", "fuel vapour mass in the gas"),
    "injected_mass": ("kg {L}", "liquid mass released by the injectors so far"),
    "outflow_mass": ("kg {L}", "liquid mass carried out through open boundaries so far"),
    "boundary_mass_in": ("kg {L}", "gas mass that entered through the non-periodic sides so far"),
    "boundary_momentum_x_in": (
        "kg m s-1 {L}",
        "gas x momentum that entered through the non-periodic sides so far (with the "
        "pressure impulse of the sides and walls)",
    ),
    "boundary_momentum_y_in": (
        "kg m s-1 {L}",
        "gas y momentum that entered through the non-periodic sides so far (with the "
        "pressure impulse of the sides and walls)",
    ),
    "boundary_energy_in": (
        "J {L}",
        "gas total energy that entered through the non-periodic sides so far (with the work "
        "of the pressure and transport fluxes)",
    ),
    "injected_momentum_x": ("kg m s-1 {L}", "liquid x momentum released by the injectors so far"),
    "injected_momentum_y": ("kg m s-1 {L}", "liquid y momentum released by the injectors so far"),
    "injected_energy": (
        "J {L}",
        "liquid total energy (enthalpy plus kinetic energy) released by the injectors so far",
    ),
    "outflow_momentum_x": (
        "kg m s-1 {L}",
        "liquid x momentum carried out through open boundaries so far",
    ),
    "outflow_momentum_y": (
        "kg m s-1 {L}",
        "liquid y momentum carried out through open boundaries so far",
    ),
    "outflow_energy": (
        "J {L}",
        "liquid total energy carried out through open boundaries so far",
    ),
    "liquid_wall_momentum_x": (
        "kg m s-1 {L}",
        "liquid x momentum given by the reflecting and sticking parcel walls so far",
    ),
    "liquid_wall_momentum_y": (
        "kg m s-1 {L}",
        "liquid y momentum given by the reflecting and sticking parcel walls so far",
    ),
    "liquid_wall_energy": (
        "J {L}",
        "liquid total energy given by the reflecting and sticking parcel walls so far",
    ),
    "penetration": ("m", "distance from the first nozzle injector holding 95 % of the liquid mass"),
    "sauter_mean_diameter": (
        "m",
        "Sauter mean diameter D32 of the droplets in the domain (0 when there is no liquid)",
    ),
}

PARCEL_ATTRS = {
    "x": ("m", "parcel position, x"),
    "y": ("m", "parcel position, y"),
    "u": ("m s-1", "parcel velocity, x component"),
    "v": ("m s-1", "parcel velocity, y component"),
    "d": ("m", "droplet diameter"),
    "T": ("K", "droplet temperature"),
    "count": ("1", "droplets per parcel"),
}


STANDARD_NAMES = {"time": "time", "x": "projection_x_coordinate", "y": "projection_y_coordinate"}
"""CF standard names of the coordinates (CF standard-name table): the mesh
coordinates are Cartesian distances, CF's ``projection_x/y_coordinate`` (in m)."""

AIR_STANDARD_NAMES = {
    "rho": "air_density",
    "p": "air_pressure",
    "T": "air_temperature",
    "u": "x_wind",
    "v": "y_wind",
}
"""CF standard names of the gas fields when the carrier gas is air (CF standard-name table;
``x_wind`` is the air velocity component along the grid's x axis). With another carrier gas
CF has no name for them and the fields carry ``long_name`` only."""

TEMPERATURE = {"units_metadata": "temperature: on_scale"}
"""CF-1.11 (section 3.1.3): a temperature in K is a value on the scale, not a difference."""

INTEGER_SERIES = {"n_parcels"}
"""Series stored as int32 (CF-1.8 knows no 64-bit integers)."""

TIME_ATTRS = {
    "units": "s",
    "standard_name": "time",
    "long_name": "simulated time since the start of the run",
    "axis": "T",
}
"""``time`` is plain seconds of simulated time: a laboratory simulation has no calendar
date, and a reference date (CF's "s since ...") would make xarray and other CF clients decode
microseconds of simulated time into calendar datetimes. ``compliance-checker`` reports this
one rule (CF section 4.4); see ``docs/theory.md``."""

HISTORY = "written by spraysolver {version} (spraysolver run); start and wall time in run.json"
"""The ``history`` attribute. It carries no timestamp, so that reruns stay bit-identical."""

OUTPUT_FILES_NOTE = (
    "this run's outputs are in {first} and, once it is full, in {next} and the files "
    "numbered after it; spraysolver.analysis.outputs.open_fields(DIR) (open_parcels) opens "
    "them as one dataset"
)
"""The ``output_files`` attribute of the files of a set that has more than one
(``output_file_index`` is a file's place in the set: 0 for ``fields.nc``). A run whose
outputs fit in one file writes neither, so that its file is the one it always was."""


@contextmanager
def _netcdf_errors(path: Path):
    """Report the netCDF library's errors (a full disk shows up as "NetCDF: HDF error")
    as ``OSError`` naming the file, like any other failed write."""
    try:
        yield
    except RuntimeError as err:
        raise OSError(f"cannot write {path} ({err}; is the disk full?)") from None


SPACE_MARGIN = 1.5
"""Free space an output needs, as a multiple of its data size, plus ``SPACE_SLACK`` bytes
for HDF5 metadata."""
SPACE_SLACK = 256 * 1024


def ensure_space(path: Path, data_bytes: int) -> None:
    """Raise ``OSError`` before writing ``data_bytes`` more to a new version of ``path`` if
    the disk (or the process's file-size limit, ``ulimit -f``) leaves less than the margin.

    A new version is a copy of ``path`` plus the new data, so the disk must hold the current
    size again besides the margin. A write that fails half way leaves the published file
    untouched (it only ever changes by a rename), but this check makes the run fail with a
    clear message before it starts the copy. Another process can still fill the disk between
    the check and the write.
    """
    import resource

    size = path.stat().st_size if path.exists() else 0
    need = SPACE_MARGIN * data_bytes + SPACE_SLACK
    stat = os.statvfs(path.parent)
    free = stat.f_bavail * stat.f_frsize - size
    limit, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if limit != resource.RLIM_INFINITY:
        free = min(free, limit - size)
    if free < need:
        raise OSError(
            f"not enough space to write the next output to {path}: {free / 2**20:.3g} MiB "
            f"left, {need / 2**20:.3g} MiB needed; every output until now is in the files written"
        )


def writing_path(path: Path) -> Path:
    """The hidden sibling in which the next version of ``path`` is written."""
    return path.with_name(f".{path.name}.writing")


@contextmanager
def new_version(path: Path, data_bytes: int, create: bool = False):
    """An open ``netCDF4.Dataset`` on a private copy of ``path`` (a new empty file with
    ``create``); when the block ends without error the copy is closed and renamed over
    ``path``, so that readers only ever see complete versions. On an error ``path`` is left
    as it was and the copy is removed."""
    path = Path(path)
    ensure_space(path, data_bytes)
    work = writing_path(path)
    try:
        with _netcdf_errors(path):
            if not create:
                shutil.copyfile(path, work)
            with netCDF4.Dataset(work, "w" if create else "a", format="NETCDF4") as ds:
                yield ds
        os.replace(work, path)
    finally:
        work.unlink(missing_ok=True)


def per_depth_unit(dim: int) -> str:
    """Domain totals are per m2 of cross-section in 1D and per m of depth in 2D."""
    return "m-2" if dim == 1 else "m-1"


def _global_attributes(attributes: dict[str, object], index: int, first: Path) -> dict:
    """The run's attributes and ``history``, and for a continuation file (``index`` > 0 in
    the set that starts with ``first``) where it stands in its set."""
    from spraysolver import __version__

    out = {**attributes, "history": HISTORY.format(version=__version__)}
    return {**out, **_set_attributes(index, first)} if index else out


def _set_attributes(index: int, first: Path) -> dict[str, object]:
    """``output_file_index`` and ``output_files`` of file ``index`` of a set."""
    note = OUTPUT_FILES_NOTE.format(first=first.name, next=set_path(first, 1).name)
    return {"output_file_index": np.int32(index), "output_files": note}


def _time_variable(ds: netCDF4.Dataset) -> None:
    ds.createDimension("time", None)
    ds.createVariable("time", "f8", ("time",)).setncatts(TIME_ATTRS)


SET_BYTES = 64 * 2**20
"""Data one output file holds at most (the first output of a file excepted) unless the case
gives ``output.records_per_file``: publishing an output copies the file it goes into, so
this bounds the cost of every output."""


class _Sets:
    """Where the next record of a set of output files (``fields.nc``, ``fields_000001.nc``,
    ...; ``analysis.outputs``) goes: a file holds ``per_file`` records or, without it, as
    many as fit in ``SET_BYTES`` (at least one); the next record then starts a new file.

    The placement depends only on the records' sizes, so a resumed run (``resume``) puts
    every record where the uninterrupted run would."""

    def __init__(self, first: Path, per_file: int | None) -> None:
        self.first = Path(first)
        self.per_file = per_file
        self.index = 0
        self.records = 0  # in file ``index``
        self.bytes = 0

    @property
    def path(self) -> Path:
        return set_path(self.first, self.index)

    def place(self, data_bytes: int) -> bool:
        """Choose the file of a record of ``data_bytes``; whether it is a new file (then
        the full file before it has been given the set's attributes, ``_note_set``)."""
        if self.per_file is None:
            full = self.bytes + data_bytes > SET_BYTES
        else:
            full = self.records >= self.per_file
        if not (self.records and full):
            return False
        _note_set(self.path, self.index, self.first)
        self.index, self.records, self.bytes = self.index + 1, 0, 0
        return True

    def added(self, data_bytes: int) -> None:
        self.records += 1
        self.bytes += data_bytes

    def resume(self, records: int, sizes_of: Callable[[netCDF4.Dataset], list[int]]) -> None:
        """Continue after ``records`` records, found in the existing files (``sizes_of(ds)``
        the data bytes of each record of a file), and remove the files after the one they
        end in (the killed run's, written again as the run goes on)."""
        left, paths = records, set_paths(self.first)
        for index, path in enumerate(paths):
            with netCDF4.Dataset(path, "r") as ds:
                sizes = sizes_of(ds)
            self.index = index
            self.records = min(left, len(sizes))
            self.bytes = int(sum(sizes[: self.records]))
            left -= self.records
            if left == 0:
                break
        if left > 0 or not paths:
            have = records - left
            raise OSError(f"{self.first}: holds {have} outputs, the checkpoint expects {records}")
        for stale in paths[self.index + 1 :]:
            stale.unlink()


def _note_set(path: Path, index: int, first: Path) -> None:
    """Give a full file the attributes of a set (``_set_attributes``) before the next file
    starts, so that a reader of ``fields.nc`` alone learns that the run went on. Only
    ``fields.nc`` lacks them (it was created not knowing), and the new version is published
    like an output; a resumed run finds them already there and changes nothing."""
    with netCDF4.Dataset(path, "r") as ds:
        if "output_files" in ds.ncattrs():
            return
    with new_version(path, 0) as ds:
        ds.setncatts(_set_attributes(index, first))


class FieldWriter:
    """Streams gas and liquid fields and domain totals to ``fields.nc`` (and, past
    ``SET_BYTES`` or ``records_per_file`` records, to ``fields_000001.nc``, ...)."""

    def __init__(
        self,
        path: Path,
        x: np.ndarray,
        y: np.ndarray | None,
        field_names: list[str],
        series_names: list[str],
        attributes: dict[str, object],
        records: int | None = None,
        carrier_is_air: bool = True,
        records_per_file: int | None = None,
    ) -> None:
        """A new file, or with ``records`` the existing files of a resumed run: the next
        output goes to record ``records`` (later records, if any, are written again).
        ``carrier_is_air`` (a carrier of air's molar mass) gives the gas fields their CF
        ``air_*`` standard names. A file holds ``records_per_file`` records, by default as
        many as fit in ``SET_BYTES``."""
        self.path = Path(path)
        self.x, self.y = x, y
        self.dim = 1 if y is None else 2
        self.field_names = field_names
        self.series_names = series_names
        self.attributes = attributes
        self.standard = AIR_STANDARD_NAMES if carrier_is_air else {}
        cells = len(x) * (1 if y is None else len(y))
        self.record_bytes = 8 * (len(field_names) * cells + len(series_names) + 1)
        self.sets = _Sets(self.path, records_per_file)
        self.count = 0
        if records is not None:
            self.sets.resume(records, lambda ds: [self.record_bytes] * len(ds["time"]))
            self.count = records
            return
        with new_version(self.path, 8 * (len(x) + (0 if y is None else len(y))), create=True) as ds:
            self._header(ds)

    def _header(self, ds: netCDF4.Dataset) -> None:
        """The attributes, coordinates and (empty) variables of a new file of the set."""
        x, y = self.x, self.y
        spatial = ("x",) if y is None else ("y", "x")
        ds.setncatts(_global_attributes(self.attributes, self.sets.index, self.path))
        _time_variable(ds)
        for name, centres in (("x", x), ("y", y)):
            if centres is None:
                continue
            ds.createDimension(name, len(centres))
            var = ds.createVariable(name, "f8", (name,))
            var.setncatts(
                {
                    "units": "m",
                    "standard_name": STANDARD_NAMES[name],
                    "long_name": f"cell-centre {name} coordinate",
                    "axis": name.upper(),
                }
            )
            var[:] = centres
        for name in self.field_names:
            units, long_name = FIELD_ATTRS[name]
            var = ds.createVariable(name, "f8", ("time", *spatial))
            extra = {"standard_name": self.standard[name]} if name in self.standard else {}
            if units == "K":
                extra.update(TEMPERATURE)
            var.setncatts({"units": units, "long_name": long_name, **extra})
        depth = per_depth_unit(self.dim)
        for name in self.series_names:
            units, long_name = SERIES_ATTRS[name]
            var = ds.createVariable(name, "i4" if name in INTEGER_SERIES else "f8", ("time",))
            var.setncatts({"units": units.replace("{L}", depth), "long_name": long_name})

    def append(self, time: float, fields: dict[str, np.ndarray], series: dict[str, float]) -> None:
        """Publish a new version of the current file with one more output record (or a
        new file of the set holding it)."""
        create = self.sets.place(self.record_bytes)
        with new_version(self.sets.path, self.record_bytes, create=create) as ds:
            if create:
                self._header(ds)
            n = self.sets.records
            ds["time"][n] = time
            for name in self.field_names:
                data = fields[name]
                ds[name][n] = data[0] if self.dim == 1 else data
            for name in self.series_names:
                ds[name][n] = series[name]
        self.sets.added(self.record_bytes)
        self.count += 1


class ParcelWriter:
    """Parcel snapshots in ``parcels.nc`` (then ``parcels_000001.nc``, ... like
    ``FieldWriter``), a CF discrete-sampling file of ``featureType = "point"`` (CF-1.8
    section 9): every parcel row is one point with its own coordinates ``parcel_time``,
    ``parcel_x`` (and ``parcel_y``). The rows of one output are contiguous,
    ``row_size(time)`` of them per output time, so a snapshot is one slice."""

    def __init__(
        self,
        path: Path,
        dim: int,
        attributes: dict[str, object],
        records: tuple[int, int] | None = None,
        records_per_file: int | None = None,
    ) -> None:
        """A new file, or with ``records = (snapshots, parcels)`` the existing files of a
        resumed run, continued after that many snapshots and parcel rows. A file holds
        ``records_per_file`` snapshots, by default as many as fit in ``SET_BYTES``."""
        self.path = Path(path)
        self.dim = dim
        self.attributes = attributes
        self.names = ["x", "u", "d", "T", "count"] if dim == 1 else list(PARCEL_ATTRS)
        self.sets = _Sets(self.path, records_per_file)
        self.count = 0
        self.written = 0
        if records is not None:
            self.sets.resume(
                records[0], lambda ds: [self._bytes(int(n)) for n in ds["row_size"][:]]
            )
            self.count, self.written = records
            self.start = self._rows_before()  # the first row of the current file
            return
        self.start = 0
        with new_version(self.path, 0, create=True) as ds:
            self._header(ds)

    def _bytes(self, rows: int) -> int:
        """The data bytes of a snapshot of ``rows`` parcels (its rows, time and row size)."""
        return 8 * ((len(self.names) + 1) * rows + 2)

    def _rows_before(self) -> int:
        """Parcel rows in the files before the current one."""
        rows = 0
        for path in set_paths(self.path)[: self.sets.index]:
            with netCDF4.Dataset(path, "r") as ds:
                rows += len(ds.dimensions["parcel"])
        return rows

    def _header(self, ds: netCDF4.Dataset) -> None:
        """The attributes and (empty) variables of a new file of the set."""
        coordinates = "parcel_time parcel_x" + (" parcel_y" if self.dim == 2 else "")
        attrs = _global_attributes(self.attributes, self.sets.index, self.path)
        ds.setncatts({**attrs, "featureType": "point"})
        _time_variable(ds)
        ds.createDimension("parcel", None)
        rows = ds.createVariable("row_size", "i4", ("time",))
        rows.setncatts({"long_name": "parcels in each snapshot", "sample_dimension": "parcel"})
        # the snapshot time of each row: a coordinate of the rows, not a second time
        # axis (no standard_name or axis, so that CF clients find one: ``time``)
        ptime = ds.createVariable("parcel_time", "f8", ("parcel",))
        ptime.setncatts({"units": "s", "long_name": "simulated time of the snapshot"})
        for name in self.names:
            units, long_name = PARCEL_ATTRS[name]
            var = ds.createVariable(f"parcel_{name}", "f8", ("parcel",))
            var.setncatts({"units": units, "long_name": long_name})
            if units == "K":
                var.setncatts(TEMPERATURE)
            if name in ("x", "y"):
                var.setncatts({"standard_name": STANDARD_NAMES[name], "axis": name.upper()})
            else:
                var.setncatts({"coordinates": coordinates})

    def append(self, time: float, parcels) -> None:
        """Publish a new version of the current file with the parcels of one more output
        (or a new file of the set holding them)."""
        n = parcels.n
        data_bytes = self._bytes(n)
        create = self.sets.place(data_bytes)
        if create:
            self.start = self.written
        start = self.written - self.start
        with new_version(self.sets.path, data_bytes, create=create) as ds:
            if create:
                self._header(ds)
            for name in self.names:
                ds[f"parcel_{name}"][start : start + n] = getattr(parcels, name)
            ds["parcel_time"][start : start + n] = np.full(n, time)
            ds["row_size"][self.sets.records] = n
            ds["time"][self.sets.records] = time
        self.sets.added(data_bytes)
        self.count += 1
        self.written += n


def run_files(out_dir: Path) -> list[str]:
    """The names of the files a run wrote in ``out_dir`` (``OUTPUT_FILES`` and the files that
    continue ``fields.nc`` and ``parcels.nc``, even past a gap), in name order."""
    out_dir = Path(out_dir)
    names = [name for name in OUTPUT_FILES if (out_dir / name).exists()]
    for first in (FIELDS_FILE, PARCELS_FILE):
        stem, suffix = first.rsplit(".", 1)
        names += [p.name for p in out_dir.glob(f"{stem}_[0-9]*.{suffix}")]
    return sorted(names)


def output_records(path: Path) -> int:
    """Complete output records in a ``fields.nc`` (0 if it is missing or unreadable)."""
    try:
        with netCDF4.Dataset(path, "r") as ds:
            return len(ds.dimensions["time"])
    except (OSError, KeyError, RuntimeError):
        return 0


def write_run_json(out_dir: Path, record: dict) -> None:
    """Atomically replace ``run.json`` with ``record``."""
    path = Path(out_dir) / RUN_FILE
    tmp = path.with_suffix(".json.tmp")
    try:
        tmp.write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as err:  # a write error (a full disk) does not carry the file name
        with suppress(OSError):
            tmp.unlink()
        raise OSError(f"cannot write {path} ({err.strerror or err})") from None
