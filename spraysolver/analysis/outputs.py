"""The files that hold a run's outputs, and opening them as one dataset.

A run publishes its outputs in files of bounded size, so that publishing the next output
costs the same however many came before (``spraysolver.output``): ``fields.nc`` holds the
first outputs and, once it is full, the run goes on in ``fields_000001.nc``,
``fields_000002.nc``, ... (``parcels.nc``, ``parcels_000001.nc``, ... for parcel snapshots).
Each file is a complete CF file with the same coordinates and attributes; together, in the
order of their names, they hold every output once. A run whose outputs fit in one file
(every shipped case) writes ``fields.nc`` alone.

    open_fields("out")            # every output of the run in out/, as one dataset
    open_parcels("out")           # the same for the parcel snapshots

or, with xarray alone (the names sort in time order)::

    xr.open_mfdataset("out/fields*.nc", combine="nested", concat_dim="time",
                      data_vars="minimal", coords="minimal", compat="override")

This module imports nothing from the solver (the files are the interface), and the writer
(``spraysolver.output``) takes the names from it; xarray is imported only by the functions
that open files, so that a run does not pay for it at start-up.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import xarray as xr

SET_DIGITS = 6
"""Digits of a continuation file's number: enough for the most records a run may write
(``case.rules.MAX_OUTPUTS`` outputs and the initial one), one per file, so that the names
sort in time order."""


def set_path(first: Path, index: int) -> Path:
    """The path of file ``index`` of the set that starts with ``first`` (``fields.nc``):
    ``first`` itself for 0, ``fields_000001.nc`` for 1, and so on."""
    first = Path(first)
    if index == 0:
        return first
    return first.with_name(f"{first.stem}_{index:0{SET_DIGITS}d}{first.suffix}")


def set_paths(first: Path) -> list[Path]:
    """The files of the set that starts with ``first``, in order, as far as they exist
    without a gap (a missing ``first`` gives an empty list)."""
    paths = []
    while set_path(first, len(paths)).is_file():
        paths.append(set_path(first, len(paths)))
    return paths


def _first(path: str | Path, name: str) -> Path:
    """``DIR/name`` for a directory, else ``path`` itself (a ``fields.nc``)."""
    path = Path(path)
    return path / name if path.is_dir() else path


def open_fields(path: str | Path) -> xr.Dataset:
    """Every output of a run as one dataset: ``path`` is its output directory or its
    ``fields.nc``; the files of the set are concatenated along ``time`` (lazily, with
    dask). ``FileNotFoundError`` if there is no such file."""
    import xarray as xr

    paths = set_paths(_first(path, "fields.nc"))
    if not paths:
        raise FileNotFoundError(f"{_first(path, 'fields.nc')}: no such file")
    if len(paths) == 1:
        return xr.open_dataset(paths[0])
    return xr.open_mfdataset(
        paths,
        combine="nested",
        concat_dim="time",
        data_vars="minimal",
        coords="minimal",
        compat="override",
        combine_attrs="override",
    )


def open_parcels(path: str | Path) -> xr.Dataset:
    """Every parcel snapshot of a run as one dataset (``parcels.nc`` and its continuation
    files): the per-snapshot variables concatenated along ``time``, the parcel rows along
    ``parcel``, so that ``row_size`` still indexes the rows."""
    import xarray as xr

    paths = set_paths(_first(path, "parcels.nc"))
    if not paths:
        raise FileNotFoundError(f"{_first(path, 'parcels.nc')}: no such file")
    parts = [xr.open_dataset(p) for p in paths]
    if len(parts) == 1:
        return parts[0]
    per_time = [ds[[v for v in ds.variables if ds[v].dims == ("time",)]] for ds in parts]
    per_row = [ds[[v for v in ds.variables if ds[v].dims == ("parcel",)]] for ds in parts]
    out = xr.merge(
        [xr.concat(per_time, "time"), xr.concat(per_row, "parcel")], combine_attrs="override"
    )
    out.attrs = parts[0].attrs
    out.set_close(lambda: [ds.close() for ds in parts])
    return out
