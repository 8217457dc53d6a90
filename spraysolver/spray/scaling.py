"""Parcel-scaling rule: how many parcels a cloud or an injector gets on a mesh of ``nx`` cells.

docs/theory.md section 1 (fixed semantics). For ``nx`` cells per direction and ``d`` refined
directions (1 or 2),

    N(nx) = N_ref * (nx / nx_ref)^(d + b)          parcels per cell ∝ dx^-b

is the total number of parcels of an initial cloud, or the number an injector releases over
its whole injection duration. The named rules fix ``b``:

============================  ==========================================================
``fixed-total``               ``N = N_ref`` at every level (``b = -d``)
``fixed-per-cell``            ``b = 0``
``power`` (``exponent = b``)  the general rule
``target-order`` (``order``)  ``b = 2 p - 1``: the transient statistical error
                              ``O(dx^((1 + b)/2))`` then has order ``p`` (Schmidt & Bedford,
                              Int. J. Multiphase Flow 102, 2018, and docs/theory.md section 1)
============================  ==========================================================

Rounding (unbiased in mass). ``N`` is real. The number of parcels actually created is
``N_int = max(1, round_half_up(N))`` (:func:`round_parcels`) and every parcel carries the mass
``M / N_int``, so the liquid mass is ``M`` to round-off whatever ``N`` is: the fractional
parcel is not dropped, its weight is spread over the ``N_int`` parcels through their droplet
counts (``count = (M / N_int) / (rho_l pi d^3 / 6)``). Only the *number* of parcels is rounded
(by at most half a parcel), never the mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

RULES = ("fixed-total", "fixed-per-cell", "power", "target-order")
"""The named parcel-scaling rules (docs/theory.md section 1)."""


@dataclass(frozen=True)
class ScalingRule:
    """The arithmetic of a parcel-scaling rule.

    ``exponent`` is used only by ``power`` and ``order`` only by ``target-order``. ``n_ref``
    (> 0, real) is the parcel number on the reference mesh of ``nx_ref`` (>= 1) cells per
    direction. The keys are checked where they are read, once, by the case schema
    (``case.schema.ParcelsTable``, which a campaign's rules share); this class trusts them.
    """

    rule: str
    exponent: float | None = None
    order: float | None = None
    n_ref: float = 1000.0
    nx_ref: int = 64

    def exponent_b(self, dim: int) -> float:
        """The exponent ``b`` of ``ppc ∝ dx^-b``; ``-dim`` for ``fixed-total``."""
        _check_dim(dim)
        if self.rule == "fixed-total":
            return -float(dim)
        if self.rule == "fixed-per-cell":
            return 0.0
        if self.rule == "power":
            return float(self.exponent)
        return 2.0 * float(self.order) - 1.0

    def n_parcels(self, nx: int, dim: int) -> float:
        """The exact real parcel number ``N_ref (nx / nx_ref)^(dim + b)`` on ``nx`` cells."""
        if nx < 1:
            raise ValueError(f"nx must be >= 1, got {nx!r}")
        _check_dim(dim)
        if self.rule == "fixed-total":
            return float(self.n_ref)
        return float(self.n_ref) * (nx / self.nx_ref) ** (dim + self.exponent_b(dim))

    def n_int(self, nx: int, dim: int) -> int:
        """The parcel number actually created on ``nx`` cells (:func:`round_parcels`)."""
        return round_parcels(self.n_parcels(nx, dim))

    def parcel_mass(self, total_mass: float, nx: int, dim: int) -> float:
        """Mass per parcel (kg, or per unit depth / area) so that ``n_int`` parcels carry
        ``total_mass`` exactly."""
        return total_mass / self.n_int(nx, dim)


def round_parcels(n: float) -> int:
    """``max(1, floor(n + 1/2))``: the integer parcel number for a real ``N`` (see module doc)."""
    if not (math.isfinite(n) and n > 0):
        raise ValueError(f"parcel number must be a finite number > 0, got {n!r}")
    return max(1, math.floor(n + 0.5))


def _check_dim(dim: int) -> None:
    if dim not in (1, 2):
        raise ValueError(f"dim must be 1 or 2, got {dim!r}")
