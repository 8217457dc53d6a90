"""What the campaign and analysis files (``campaign.nc``, ``convergence.nc``) need to follow
CF-1.8 like ``fields.nc``: no 64-bit integers (CF-1.8 knows none; numpy and Python integers
are 64-bit), and a ``history`` attribute naming what wrote the file."""

from __future__ import annotations

import numpy as np
import xarray as xr

INT32 = np.iinfo(np.int32)


def _narrow(values: np.ndarray) -> np.ndarray:
    """64-bit integers as int32 when every value fits (counts, cells, seeds, steps), else as
    float64 (exact up to 2^53); other arrays unchanged."""
    if values.dtype.kind not in "iu" or values.dtype.itemsize < 8:
        return values
    if values.size == 0 or (INT32.min <= values.min() and values.max() <= INT32.max):
        return values.astype(np.int32)
    return values.astype(np.float64)


def _narrow_attribute(value: object) -> object:
    """A Python or numpy integer attribute as ``_narrow`` stores an integer variable."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        return value
    return _narrow(np.array([value], np.int64))[0]


def cf_dataset(ds: xr.Dataset, command: str) -> xr.Dataset:
    """``ds`` with its 64-bit integer variables and attributes narrowed (``_narrow``) and
    ``history = "written by spraysolver VERSION (COMMAND)"`` (no timestamp, so that the same
    inputs write the same file)."""
    from spraysolver import __version__

    out = ds.copy()
    for name, var in out.variables.items():
        values = _narrow(var.values)
        if values is not var.values:
            out[name] = var.copy(data=values)
    for var in out.variables.values():
        var.attrs = {k: _narrow_attribute(v) for k, v in var.attrs.items()}
    out.attrs = {k: _narrow_attribute(v) for k, v in out.attrs.items()}
    out.attrs["history"] = f"written by spraysolver {__version__} ({command})"
    return out
