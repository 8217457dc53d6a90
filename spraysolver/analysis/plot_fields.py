"""Plot the fields and diagnostics of a spraysolver ``fields.nc``.

Usage::

    python postprocess/plot_fields.py FIELDS_NC [--out DIR] [--times T ...] [--fields NAME ...]

Reads only the netCDF file (xarray) and imports nothing else from spraysolver: the file
format (``docs/theory.md``, "Output files") is the interface. Writes PNG files into ``--out``
(default: the directory of the netCDF file) and prints their paths, one per
line:

- 1D: ``<stem>_profiles.png``, one panel per field, one line per chosen time;
- 2D: ``<stem>_t<index>.png`` per chosen time, one ``pcolormesh`` panel per field;
- ``<stem>_diagnostics.png``: the relative change of the conserved totals from
  their initial value on a log scale (round-off conservation is visible), the
  gas and liquid masses, and the number of parcels.

Exit status 0 on success, 2 on bad input (one-line message on stderr).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
import xarray as xr
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from spraysolver.analysis import outputs

FIELDS = ("rho", "u", "v", "p", "T", "Y_vapor", "liquid_mass_density", "parcels_per_cell")
"""Mesh fields a spraysolver ``fields.nc`` holds (``v`` only in 2D)."""
SERIES = ("gas_mass", "liquid_mass", "total_mass", "momentum_x", "total_energy", "n_parcels")
"""Time series every ``fields.nc`` holds (plus ``momentum_y`` in 2D)."""
DEFAULT_FIELDS_1D = ("rho", "u", "p", "T", "Y_vapor")
DEFAULT_FIELDS_2D = ("rho", "u", "v", "p", "T", "Y_vapor")
FLOOR = 1e-18
"""Where an exactly zero relative change is drawn on the log axis."""


class PlotError(Exception):
    """Bad input: a missing or foreign file, an unknown field, a time out of range."""


def units_text(da: xr.DataArray) -> str:
    """``[units]`` of a variable (``[-]`` when dimensionless), with non-breaking spaces."""
    units = str(da.attrs.get("units", ""))
    return "[" + ("-" if units in ("", "1") else units).replace(" ", "\u00a0") + "]"


def label(da: xr.DataArray, width: int = 32) -> str:
    """An axis label ``long_name [units]`` from a variable's CF attributes, wrapped."""
    text = f"{da.attrs.get('long_name', da.name)} {units_text(da)}"
    return "\n".join(textwrap.wrap(text, width))


def _uniform(values: np.ndarray) -> bool:
    """Whether an array is constant up to round-off (its colour scale would show noise)."""
    lo, hi = float(np.nanmin(values)), float(np.nanmax(values))
    return hi - lo <= 1e-12 * max(abs(lo), abs(hi))


def open_fields(path: Path) -> xr.Dataset:
    """Open and check a spraysolver ``fields.nc``; raise :class:`PlotError` if it is not one."""
    if not path.is_file():
        raise PlotError(f"{path}: no such file")
    try:
        ds = outputs.open_fields(path)  # with the files that continue it, if any
    except Exception as err:  # netCDF4/h5netcdf/scipy each raise their own types
        raise PlotError(f"{path}: not a readable netCDF file ({type(err).__name__})") from err
    two_d = "y" in ds.dims
    required = ["time", "x", *FIELDS, *SERIES]
    if two_d:
        required += ["y", "momentum_y"]
    else:
        required.remove("v")
    missing = [name for name in required if name not in ds.variables]
    if missing:
        ds.close()
        raise PlotError(
            f"{path}: not a spraysolver fields.nc (missing variables: {', '.join(missing)})"
        )
    if ds.sizes["time"] == 0:
        ds.close()
        raise PlotError(f"{path}: no output time written yet")
    return ds


def select_times(ds: xr.Dataset, times: Sequence[float] | None) -> list[int]:
    """Indices of the output times nearest to ``times`` (default: first, middle, last)."""
    t = ds["time"].values
    if not times:
        return sorted({0, (len(t) - 1) // 2, len(t) - 1})
    span = t[-1] - t[0]
    tol = 1e-9 * max(span, abs(t[-1]), 1e-300)
    indices: list[int] = []
    for wanted in times:
        if not t[0] - tol <= wanted <= t[-1] + tol:
            raise PlotError(f"time {wanted:g} s outside the output times [{t[0]:g}, {t[-1]:g}] s")
        index = int(np.argmin(np.abs(t - wanted)))
        if index not in indices:
            indices.append(index)
    return indices


def select_fields(ds: xr.Dataset, fields: Sequence[str] | None) -> list[str]:
    """The fields to draw (default depends on the dimension); unknown names raise."""
    two_d = "y" in ds.dims
    if not fields:
        chosen = list(DEFAULT_FIELDS_2D if two_d else DEFAULT_FIELDS_1D)
        if "liquid_mass_density" in ds and float(ds["liquid_mass_density"].max()) > 0.0:
            chosen.append("liquid_mass_density")  # a run with a spray
        return chosen
    allowed = [name for name in FIELDS if name in ds.data_vars]
    unknown = [name for name in fields if name not in allowed]
    if unknown:
        raise PlotError(f"unknown field {', '.join(unknown)}: allowed are {', '.join(allowed)}")
    return list(dict.fromkeys(fields))


def _grid(n: int, max_cols: int) -> tuple[int, int]:
    """Rows and columns of a panel grid for ``n`` panels."""
    cols = min(n, max_cols)
    return -(-n // cols), cols


def plot_profiles(ds: xr.Dataset, fields: list[str], indices: list[int], title: str) -> Figure:
    """1D: one panel per field, one line per output time, colour-coded by time."""
    rows, cols = _grid(len(fields), 3)
    fig = Figure(figsize=(4.2 * cols, 3.2 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    cmap = colormaps["viridis"]
    x = ds["x"]
    for ax, name in zip(axes, fields, strict=False):
        for k, i in enumerate(indices):
            colour = cmap(k / max(len(indices) - 1, 1) * 0.9)
            time = float(ds["time"][i])
            ax.plot(x.values, ds[name].isel(time=i).values, color=colour, label=f"t = {time:g} s")
        ax.set_xlabel(label(x))
        ax.set_ylabel(label(ds[name]))
        ax.grid(alpha=0.3)
    for ax in axes[len(fields) :]:
        ax.remove()
    axes[0].legend(fontsize="small")
    fig.suptitle(title)
    return fig


def plot_maps(ds: xr.Dataset, fields: list[str], index: int, title: str) -> Figure:
    """2D: one ``pcolormesh`` panel per field at output ``index``, equal aspect.

    A field uniform to round-off is drawn in one colour, its value in the title,
    rather than as a colour map of round-off noise.
    """
    rows, cols = _grid(len(fields), 3)
    x, y = ds["x"], ds["y"]
    extent_x = float(x[-1] - x[0]) or 1.0
    aspect = min(max(float(y[-1] - y[0]) / extent_x, 0.25), 4.0) if y.size > 1 else 1.0
    fig = Figure(figsize=(4.2 * cols, (3.0 * aspect + 1.1) * rows + 0.7), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, name in zip(axes, fields, strict=False):
        da = ds[name].isel(time=index)
        values = da.values
        heading = str(da.attrs.get("long_name", name))
        norm = {}
        if _uniform(values):
            centre = float(np.nanmean(values))
            half = 0.01 * abs(centre) or 1.0
            norm = {"vmin": centre - half, "vmax": centre + half}
            spread = float(np.nanmax(values) - np.nanmin(values))
            noise = f" \u00b1 {spread / 2:.1e}" if spread else ", exactly"
            heading += f" (uniform: {centre:.6g}{noise})"
        mesh = ax.pcolormesh(x.values, y.values, values, shading="nearest", **norm)
        ax.set_aspect("equal")
        ax.set_title("\n".join(textwrap.wrap(heading, 34)), fontsize="medium")
        ax.set_xlabel(f"x {units_text(x)}")
        ax.set_ylabel(f"y {units_text(y)}")
        fig.colorbar(mesh, ax=ax, label=f"{name} {units_text(da)}")
    for ax in axes[len(fields) :]:
        ax.remove()
    fig.suptitle(f"{title}\nt = {float(ds['time'][index]):g} s")
    return fig


CLOSED_BOUNDARIES = {"periodic", "wall"}
"""Boundary kinds through which no gas crosses (``[boundary]`` of the case)."""


def open_boundaries(ds: xr.Dataset) -> list[str]:
    """The sides of the domain through which gas may cross (outflow, inflow), read from the
    case embedded in the file (``case_toml``); the file does not record what crossed them."""
    import tomllib

    try:
        table = tomllib.loads(str(ds.attrs.get("case_toml", ""))).get("boundary", {})
    except tomllib.TOMLDecodeError:
        return []
    kinds = {side: k.get("type") if isinstance(k, dict) else k for side, k in table.items()}
    return [side for side, kind in kinds.items() if kind not in CLOSED_BOUNDARIES]


def open_system(ds: xr.Dataset) -> bool:
    """Whether gas or liquid may cross the domain's edges: liquid injected or carried out,
    or a gas boundary that is neither periodic nor a wall."""
    liquid = any(
        name in ds.variables and bool(np.any(ds[name].values != 0))
        for name in ("injected_mass", "outflow_mass")
    )
    return liquid or bool(open_boundaries(ds))


EXCHANGES = {
    "total_mass": (("outflow_mass", 1.0), ("injected_mass", -1.0), ("boundary_mass_in", -1.0)),
    "momentum_x": (
        ("outflow_momentum_x", 1.0),
        ("injected_momentum_x", -1.0),
        ("boundary_momentum_x_in", -1.0),
        ("liquid_wall_momentum_x", -1.0),
    ),
    "momentum_y": (
        ("outflow_momentum_y", 1.0),
        ("injected_momentum_y", -1.0),
        ("boundary_momentum_y_in", -1.0),
        ("liquid_wall_momentum_y", -1.0),
    ),
    "total_energy": (
        ("outflow_energy", 1.0),
        ("injected_energy", -1.0),
        ("boundary_energy_in", -1.0),
        ("liquid_wall_energy", -1.0),
    ),
}
"""Per conserved total, the exchanges ``fields.nc`` records (docs/theory.md, "Budgets")
with the sign that turns the total into a balance: ``X = total + outflow - injected -
boundary_in - liquid_wall``, constant when the budget closes."""


def budgets_recorded(ds: xr.Dataset) -> bool:
    """Whether the file records every exchange its system has: the gas through its open or
    wall sides and the liquid's injected, outflow and wall terms (files of earlier releases
    record only the liquid mass)."""
    sides = bool(open_boundaries(ds)) or "boundary_mass_in" in ds.variables
    liquid = "injected_mass" in ds.variables
    return (not sides or "boundary_energy_in" in ds.variables) and (
        not liquid or "injected_energy" in ds.variables
    )


def conserved_changes(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """``|X(t) - X(0)| / scale`` of the conserved totals balanced by the exchanges the file
    records (``EXCHANGES``): mass, momentum and total energy when it records them all
    (``budgets_recorded``); of a file that does not, the mass balanced against the liquid
    that crossed the domain's edges, and momentum and energy only for a closed system
    (``open_system``). Mass and energy are scaled by their initial magnitude. Momentum may
    start at zero, so it is scaled by ``sqrt(2 M(0) E(0))``, the largest momentum the
    initial mass and energy allow (``|P| <= sqrt(2 M E_kin)``).
    """
    balanced = budgets_recorded(ds)
    names = ["total_mass"]
    if balanced or not open_system(ds):
        names += [n for n in ("momentum_x", "momentum_y", "total_energy") if n in ds.variables]
    totals = {}
    for name in names:
        values = ds[name].values.astype(float).copy()
        for term, sign in EXCHANGES[name]:
            if term in ds.variables and (balanced or name == "total_mass"):
                values += sign * ds[term].values
        totals[name] = values
    m0 = abs(float(totals["total_mass"][0]))
    p_scale = np.sqrt(2.0 * m0 * abs(float(ds["total_energy"][0])))
    changes: dict[str, np.ndarray] = {}
    for name, values in totals.items():
        scale = p_scale if name.startswith("momentum") else abs(values[0])
        if not scale > 0:
            scale = float(np.max(np.abs(values))) or 1.0
        changes[name] = np.abs(values - values[0]) / scale
    return changes


def plot_diagnostics(ds: xr.Dataset, title: str) -> Figure:
    """Conservation (log scale), gas, liquid and vapour masses, parcel count and, for
    injector runs, liquid penetration and Sauter mean diameter versus time."""
    spray = [name for name in ("penetration", "sauter_mean_diameter") if name in ds]
    fig = Figure(figsize=(6.5, 8.0 + 2.5 * bool(spray)), layout="constrained")
    axes = fig.subplots(3 + bool(spray), 1, sharex=True)
    ax_cons, ax_mass, ax_parcels = axes[:3]
    t = ds["time"].values
    scales = {"total_mass": "M(0)", "total_energy": "E(0)"}
    names = {"total_mass": "(gas + liquid + outflow - injected mass)"}
    if budgets_recorded(ds) and open_system(ds):
        names = {n: f"({n} balanced by the exchanges in the file)" for n in EXCHANGES}
    for name, change in conserved_changes(ds).items():
        scale = scales.get(name, "sqrt(2 M(0) E(0))")
        text = f"{names.get(name, name)} / {scale}"
        ax_cons.semilogy(t, np.maximum(change, FLOOR), marker=".", label=text)
    eps = float(np.finfo(np.float64).eps)
    ax_cons.axhline(eps, color="grey", linestyle="--", linewidth=0.8, label="float64 epsilon")
    ax_cons.set_ylim(bottom=FLOOR / 3)
    ax_cons.set_ylabel("|X(t) - X(0)| / scale")
    what = "relative change of conserved totals"
    sides = open_boundaries(ds)
    if budgets_recorded(ds):
        if open_system(ds):
            what += " balanced by the boundary and injector exchanges recorded"
    elif sides:
        what += (f" (not a closed balance: the gas crossing the open {', '.join(sides)} "
                 "boundaries is not recorded; momentum and energy not drawn)")
    elif open_system(ds):
        what += " (momentum and energy exchanged with the injectors are not recorded)"
    ax_cons.set_title("\n".join(textwrap.wrap(f"{what}; exact zero drawn at {FLOOR:g}", 60)))
    ax_cons.legend(fontsize="small")
    for name in ("gas_mass", "liquid_mass", "vapor_mass"):
        if name in ds:
            values = ds[name].values
            ax_mass.plot(t, values, marker=".", label=str(ds[name].attrs.get("long_name")))
    ax_mass.set_ylabel(f"mass {units_text(ds['gas_mass'])}")
    ax_mass.legend(fontsize="small")
    ax_parcels.step(t, ds["n_parcels"].values, where="post", marker=".")
    ax_parcels.set_ylabel(label(ds["n_parcels"]))
    if spray:
        plot_spray(axes[3], t, ds)
    axes[-1].set_xlabel(label(ds["time"]))
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle("\n".join(textwrap.wrap(title, 60)))
    return fig


def plot_spray(ax, t: np.ndarray, ds: xr.Dataset) -> None:
    """Liquid penetration (nozzle injectors only) and Sauter mean diameter versus time, on
    one panel: the penetration on the left axis, the diameter on a twin right axis when both
    are in the file (a volume injector has a diameter but no nozzle to measure from)."""
    curves = [
        (name, scale, text)
        for name, scale, text in (
            ("penetration", 1e3, "liquid penetration [mm]"),
            ("sauter_mean_diameter", 1e6, "Sauter mean diameter [um]"),
        )
        if name in ds
    ]
    for k, (name, scale, text) in enumerate(curves):
        axis = ax if k == 0 else ax.twinx()
        axis.plot(t, ds[name].values * scale, marker=".", color=f"C{k}")
        axis.set_ylabel(text, color=f"C{k}")


def plot(
    path: str | Path,
    out_dir: str | Path | None = None,
    times: Sequence[float] | None = None,
    fields: Sequence[str] | None = None,
) -> list[Path]:
    """Write the PNG figures of ``path`` into ``out_dir`` and return their paths."""
    path = Path(path)
    out = Path(out_dir) if out_dir is not None else path.parent
    with open_fields(path) as ds:
        names = select_fields(ds, fields)
        indices = select_times(ds, times)
        title = str(ds.attrs.get("title", path.name))
        figures: list[tuple[str, Figure]] = []
        if "y" in ds.dims:
            for i in indices:
                figures.append((f"{path.stem}_t{i:04d}.png", plot_maps(ds, names, i, title)))
        else:
            figures.append((f"{path.stem}_profiles.png", plot_profiles(ds, names, indices, title)))
        figures.append((f"{path.stem}_diagnostics.png", plot_diagnostics(ds, title)))
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fig in figures:
        FigureCanvasAgg(fig)  # render off-screen with Agg; pyplot is never used
        fig.savefig(out / name, dpi=110)
        written.append(out / name)
    return written


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit with status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = _Parser(prog="plot_fields.py", description=__doc__.splitlines()[0])
    parser.add_argument("fields_nc", type=Path, help="a spraysolver fields.nc")
    parser.add_argument("--out", type=Path, help="output directory (default: the file's)")
    parser.add_argument("--times", type=float, nargs="+", help="output times in s (nearest)")
    parser.add_argument("--fields", nargs="+", help="fields to plot (e.g. rho u p)")
    args = parser.parse_args(argv)
    try:
        written = plot(args.fields_nc, args.out, args.times, args.fields)
    except (PlotError, OSError) as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    for png in written:
        print(png)
    return 0



if __name__ == "__main__":  # python -m spraysolver.analysis.plot_fields FIELDS_NC
    raise SystemExit(main())
