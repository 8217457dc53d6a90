"""Error metrics of a campaign: restriction of the reference, norms, ensemble statistics.

Restriction (conservative, exact for integer ratios): the reference field on ``r nx`` cells
is averaged over each block of ``r`` fine cells (``r x r`` in 2D), which is the exact cell
average of the fine piecewise-constant solution over the coarse cell (the fine cells nest
exactly in the coarse ones). Non-integer ratios are refused (``ValueError``): they would need
an interpolation, whose own error would pollute the measured one.

Norms are volume averages on the run's mesh, in the units of the field
(``V`` the domain volume, ``dV`` the equal cell volumes):

    L1 = sum |e| dV / V,    L2 = sqrt(sum e^2 dV / V),    Linf = max |e|

and, for a time series compared on ``m`` common output times, the same with ``dV / V``
replaced by ``1 / m``.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

NORMS = ("L1", "L2", "Linf")
TIME_RTOL = 1e-9
"""Two output times are the same time when they agree to this fraction of the end time."""


def restrict(fine: np.ndarray, factor: int) -> np.ndarray:
    """Average blocks of ``factor`` cells along each axis (the last one or two axes).

    ``fine`` has shape ``(nx_f,)`` or ``(ny_f, nx_f)`` with both sizes multiples of
    ``factor``; the result has ``(nx_f / factor,)`` or ``(ny_f / factor, nx_f / factor)``.
    """
    if factor < 1 or int(factor) != factor:
        raise ValueError(f"restriction factor must be a positive integer, got {factor!r}")
    if any(n % factor for n in fine.shape):
        raise ValueError(f"shape {fine.shape} is not a multiple of the ratio {factor}")
    if fine.ndim == 1:
        return fine.reshape(-1, factor).mean(axis=1)
    ny, nx = fine.shape
    return fine.reshape(ny // factor, factor, nx // factor, factor).mean(axis=(1, 3))


def ratio(n_fine: int, n_coarse: int) -> int:
    """``n_fine / n_coarse`` if it is an integer, else ``ValueError``."""
    if n_fine % n_coarse:
        raise ValueError(f"{n_fine} cells do not refine {n_coarse} by an integer ratio")
    return n_fine // n_coarse


def norm(error: np.ndarray, kind: str) -> float:
    """The volume-averaged ``L1``, ``L2`` or ``Linf`` norm of an error on equal cells."""
    e = np.abs(np.asarray(error, dtype=float))
    if kind == "L1":
        return float(e.mean())
    if kind == "L2":
        return float(np.sqrt(np.mean(e * e)))
    if kind == "Linf":
        return float(e.max())
    raise ValueError(f"norm {kind!r} is not one of {', '.join(NORMS)}")


def field_at(ds: xr.Dataset, name: str, time: float | None) -> np.ndarray:
    """Field ``name`` at output ``time`` (s; ``None`` for the last output).

    Raises ``ValueError`` when the file has no output at that time.
    """
    times = ds["time"].values
    if time is None:
        k = len(times) - 1
    else:
        hits = np.flatnonzero(np.isclose(times, time, rtol=0.0, atol=TIME_RTOL * times[-1]))
        if not len(hits):
            raise ValueError(f"no output at t = {time:g} s (outputs at {times.tolist()})")
        k = int(hits[0])
    return np.asarray(ds[name].isel(time=k).values, dtype=float)


def common_times(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(ia, ib)`` of the times two series share (to ``TIME_RTOL`` of the end)."""
    scale = max(float(np.max(np.abs(a))), float(np.max(np.abs(b))), 1e-300)
    ia, ib = [], []
    for i, t in enumerate(a):
        hits = np.flatnonzero(np.abs(b - t) <= TIME_RTOL * scale)
        if len(hits):
            ia.append(i)
            ib.append(int(hits[0]))
    if not ia:
        raise ValueError("the run and the reference share no output time")
    return np.array(ia), np.array(ib)


def ensemble_statistics(samples: list[np.ndarray], reference: np.ndarray, kind: str) -> dict:
    """Errors of an ensemble of runs (same mesh) against a reference on that mesh.

    Returns ``error`` (per sample norm of ``sample - reference``), ``bias`` (norm of
    ``mean(samples) - reference``), ``cell_std`` (norm of the per-cell standard deviation
    over the samples, ``ddof = 1``; NaN for one sample) and ``deviation`` (per sample norm of
    ``sample - mean(samples)``; for L2, ``cell_std^2 = sum deviation^2 / (n - 1)`` exactly,
    so the spread can be resampled over the samples).
    """
    stack = np.stack(samples)
    mean = stack.mean(axis=0)
    errors = [norm(s - reference, kind) for s in stack]
    deviations = [norm(s - mean, kind) for s in stack]
    bias = norm(mean - reference, kind)
    spread = cell_spread(stack, kind)
    return {"error": errors, "bias": bias, "cell_std": spread, "deviation": deviations}


def cell_spread(samples: np.ndarray | list[np.ndarray], kind: str) -> float:
    """Norm of the per-cell standard deviation over the samples (``ddof = 1``), the spread
    of an ensemble; NaN for one sample."""
    stack = np.stack(samples)
    return norm(stack.std(axis=0, ddof=1), kind) if len(stack) > 1 else float("nan")
