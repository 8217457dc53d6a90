"""Droplet size distributions of the mass, and the moments of a parcel sample.

Size distributions (registry :data:`spraysolver.spray.models.SIZE`). Every distribution is
defined by its **mass (volume) distribution** ``Q3(d)``, truncated to ``[d_min, d_max]`` and
renormalised:

- ``monodisperse``: every droplet has diameter ``d``;
- ``rosin-rammler``: ``1 - Q3(d) = exp(-(d / X)^q)`` with ``X`` the diameter below which
  63.2 % of the mass lies and ``q`` the spread (Lefebvre & McDonell, Atomization and Sprays,
  2nd ed. 2017, section 3.4: the standard mass-fraction form);
- ``log-normal``: ``ln d`` of the *mass* is normal, mean ``ln d_mmd``, deviation ``sigma``;
  :meth:`LogNormal.from_number_median` converts a count median by Hatch-Choate
  (``ln d_mmd = ln d_cmd + 3 sigma^2``).

Sampling choice: **equal-mass parcels from the mass-weighted pdf.** A parcel's diameter is
drawn from ``q3 = dQ3/dd`` and every parcel of a cloud or an injector carries the same mass
``m_p = M / N_int``, i.e. ``count = m_p / (rho_l pi d^3 / 6)``. The count-weighted sample is
then an unbiased estimate of the number distribution (``E[count g(d)] ∝ ∫ q3 g / d^3``, and
``q0 ∝ q3 / d^3``), total mass is exact by construction, and what the mesh receives from a cell
is ``m_p`` times the parcels in it: the source variance is the purely positional ``f / ppc`` of
Schmidt & Bedford (2018). Sampling the number pdf with equal counts instead would multiply that
variance by ``E[m^2] / E[m]^2`` (a factor of several for ``q ~ 2`` Rosin-Rammler sprays, as the
few largest drops carry most of the mass) and make every mass-weighted moment a ratio estimator
dominated by rare large drops. Sampled moments (:func:`sauter_mean` etc.) weight by ``count``.
With equal masses, ``D32 = N / sum(1/d_i)`` and the mass median is the median of the ``d_i``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from spraysolver.spray.models import SIZE


class SizeDistribution:
    """Base class: a mass distribution ``Q3`` truncated to ``[d_min, d_max]`` (m).

    Subclasses give the untruncated ``_cdf, _sf, _ppf, _isf, _pdf`` and the partial moment
    ``_partial(s, a, b) = ∫_a^b d^s q3(d) dd``.
    """

    d_min: float
    d_max: float

    def _check_range(self) -> None:
        if not (0.0 < self.d_min < self.d_max < math.inf):
            raise ValueError(f"need 0 < d_min < d_max < inf, got [{self.d_min}, {self.d_max}]")

    # -- untruncated pieces (subclasses)
    def _cdf(self, d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _sf(self, d: np.ndarray) -> np.ndarray:
        return 1.0 - self._cdf(d)

    def _ppf(self, p: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _isf(self, s: np.ndarray) -> np.ndarray:
        return self._ppf(1.0 - s)

    def _pdf(self, d: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _partial(self, s: float, a: float, b: float) -> float:
        raise NotImplementedError

    # -- truncated distribution
    def _mass_in_range(self) -> float:
        lo, hi = self._cdf(self.d_min), self._cdf(self.d_max)
        if lo > 0.5:
            return float(self._sf(self.d_min) - self._sf(self.d_max))
        return float(hi - lo)

    def mass_cdf(self, d: np.ndarray | float) -> np.ndarray:
        """Truncated mass fraction of droplets smaller than ``d``."""
        d = np.clip(np.asarray(d, dtype=float), self.d_min, self.d_max)
        return (self._cdf(d) - self._cdf(self.d_min)) / self._mass_in_range()

    def mass_pdf(self, d: np.ndarray | float) -> np.ndarray:
        """Truncated mass pdf ``q3(d)`` (m-1), zero outside ``[d_min, d_max]``."""
        d = np.asarray(d, dtype=float)
        inside = (d >= self.d_min) & (d <= self.d_max)
        return np.where(inside, self._pdf(d) / self._mass_in_range(), 0.0)

    def sample(self, u: np.ndarray) -> np.ndarray:
        """Diameters (m) for unit numbers ``u`` in ``[0, 1)``: the truncated inverse ``Q3``."""
        u = np.asarray(u, dtype=float)
        c_lo, c_hi = self._cdf(self.d_min), self._cdf(self.d_max)
        s_lo, s_hi = self._sf(self.d_min), self._sf(self.d_max)
        p = c_lo + u * (c_hi - c_lo)
        upper = p > 0.5  # invert the survival function there: no cancellation near 1
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(upper, self._isf(s_lo - u * (s_lo - s_hi)), self._ppf(p))
        return np.clip(d, self.d_min, self.d_max)

    def mass_moment(self, s: float) -> float:
        """``E3[d^s] = ∫ d^s q3(d) dd`` over the truncated mass distribution (m^s)."""
        return self._partial(float(s), self.d_min, self.d_max) / self._mass_in_range()

    def number_moment(self, k: float) -> float:
        """Raw moment ``∫ d^k q0 dd`` of the number distribution ``q0 ∝ q3 / d^3`` (m^k)."""
        return self.mass_moment(k - 3.0) / self.mass_moment(-3.0)

    def number_mean(self) -> float:
        """Number mean diameter ``D10`` (m)."""
        return self.number_moment(1.0)

    def sauter_mean(self) -> float:
        """Sauter mean diameter ``D32 = M3 / M2 = 1 / E3[1/d]`` (m)."""
        return 1.0 / self.mass_moment(-1.0)

    def mass_mean(self) -> float:
        """De Brouckere (mass-weighted) mean ``D43 = E3[d]`` (m)."""
        return self.mass_moment(1.0)

    def mass_median(self) -> float:
        """Mass median diameter ``MMD``: half the liquid mass is in smaller drops (m)."""
        return float(self.sample(np.array([0.5]))[0])


@dataclass(frozen=True)
class Monodisperse(SizeDistribution):
    """All droplets of diameter ``d`` (m)."""

    d: float

    def __post_init__(self) -> None:
        if not (0.0 < self.d < math.inf):
            raise ValueError(f"monodisperse diameter must be > 0 and finite, got {self.d!r}")

    @property
    def d_min(self) -> float:  # type: ignore[override]
        return self.d

    @property
    def d_max(self) -> float:  # type: ignore[override]
        return self.d

    def mass_cdf(self, d: np.ndarray | float) -> np.ndarray:
        return np.where(np.asarray(d, dtype=float) >= self.d, 1.0, 0.0)

    def mass_pdf(self, d: np.ndarray | float) -> np.ndarray:
        raise ValueError("a monodisperse distribution has no pdf")

    def sample(self, u: np.ndarray) -> np.ndarray:
        return np.full(np.shape(u), self.d)

    def mass_moment(self, s: float) -> float:
        return self.d**s

    def number_moment(self, k: float) -> float:
        return self.d**k

    def sauter_mean(self) -> float:
        return self.d


@dataclass(frozen=True)
class RosinRammler(SizeDistribution):
    """Rosin-Rammler mass distribution ``1 - Q3 = exp(-(d/X)^q)``, truncated; ``X`` (m)."""

    x_char: float
    q: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        if not (self.x_char > 0 and self.q > 0):
            raise ValueError("rosin-rammler needs x_char > 0 and q > 0")
        self._check_range()

    def _z(self, d: np.ndarray) -> np.ndarray:
        return (np.asarray(d, dtype=float) / self.x_char) ** self.q

    def _cdf(self, d: np.ndarray) -> np.ndarray:
        return -np.expm1(-self._z(d))

    def _sf(self, d: np.ndarray) -> np.ndarray:
        return np.exp(-self._z(d))

    def _ppf(self, p: np.ndarray) -> np.ndarray:
        return self.x_char * (-np.log1p(-p)) ** (1.0 / self.q)

    def _isf(self, s: np.ndarray) -> np.ndarray:
        return self.x_char * (-np.log(s)) ** (1.0 / self.q)

    def _pdf(self, d: np.ndarray) -> np.ndarray:
        z = self._z(d)
        return self.q / np.asarray(d, dtype=float) * z * np.exp(-z)

    def _partial(self, s: float, a: float, b: float) -> float:
        """``X^s ∫_{za}^{zb} t^(s/q) e^-t dt`` with ``t = (d/X)^q``."""
        za, zb = float(self._z(a)), float(self._z(b))
        return self.x_char**s * _gamma_interval(1.0 + s / self.q, za, zb)


@dataclass(frozen=True)
class LogNormal(SizeDistribution):
    """Log-normal mass distribution: ``ln d`` of the mass ~ N(ln d_mmd, sigma^2), truncated.

    ``d_mmd`` (m) is the mass median of the untruncated distribution.
    """

    d_mmd: float
    sigma: float
    d_min: float
    d_max: float

    def __post_init__(self) -> None:
        if not (self.d_mmd > 0 and self.sigma > 0):
            raise ValueError("log-normal needs d_mmd > 0 and sigma > 0")
        self._check_range()

    @classmethod
    def from_number_median(
        cls, d_cmd: float, sigma: float, d_min: float, d_max: float
    ) -> LogNormal:
        """From the count median ``d_cmd`` (Hatch-Choate: ``d_mmd = d_cmd exp(3 sigma^2)``)."""
        return cls(d_cmd * math.exp(3.0 * sigma * sigma), sigma, d_min, d_max)

    def _w(self, d: np.ndarray) -> np.ndarray:
        return (np.log(np.asarray(d, dtype=float)) - math.log(self.d_mmd)) / self.sigma

    def _cdf(self, d: np.ndarray) -> np.ndarray:
        return special.ndtr(self._w(d))

    def _sf(self, d: np.ndarray) -> np.ndarray:
        return special.ndtr(-self._w(d))

    def _ppf(self, p: np.ndarray) -> np.ndarray:
        return self.d_mmd * np.exp(self.sigma * special.ndtri(p))

    def _isf(self, s: np.ndarray) -> np.ndarray:
        return self.d_mmd * np.exp(-self.sigma * special.ndtri(s))

    def _pdf(self, d: np.ndarray) -> np.ndarray:
        d = np.asarray(d, dtype=float)
        w = self._w(d)
        return np.exp(-0.5 * w * w) / (d * self.sigma * math.sqrt(2.0 * math.pi))

    def _partial(self, s: float, a: float, b: float) -> float:
        """``exp(s mu + s^2 sigma^2 / 2) [Phi(wb - s sigma) - Phi(wa - s sigma)]``."""
        mu, sg = math.log(self.d_mmd), self.sigma
        wa, wb = float(self._w(a)) - s * sg, float(self._w(b)) - s * sg
        if wa > 0.0:
            prob = special.ndtr(-wa) - special.ndtr(-wb)
        else:
            prob = special.ndtr(wb) - special.ndtr(wa)
        return math.exp(s * mu + 0.5 * (s * sg) ** 2) * float(prob)


def _gamma_interval(a: float, x1: float, x2: float) -> float:
    """``∫_{x1}^{x2} t^(a-1) e^-t dt`` for ``0 < x1 < x2 < inf`` and any real ``a``.

    ``a > 0``: regularised incomplete gamma functions (the complement when ``x1 > a``, to
    avoid cancellation); ``a = 0``: ``E1(x1) - E1(x2)``; ``a < 0``: integration by parts,
    ``G(a) = (x2^a e^-x2 - x1^a e^-x1 + G(a + 1)) / a`` (Abramowitz & Stegun 6.5.22).
    """
    if a > 0.0:
        if x1 > a:
            return math.gamma(a) * float(special.gammaincc(a, x1) - special.gammaincc(a, x2))
        return math.gamma(a) * float(special.gammainc(a, x2) - special.gammainc(a, x1))
    if a == 0.0:
        return float(special.exp1(x1) - special.exp1(x2))
    boundary = x2**a * math.exp(-x2) - x1**a * math.exp(-x1)
    return (boundary + _gamma_interval(a + 1.0, x1, x2)) / a


def size_distribution(name: str, **params: float) -> SizeDistribution:
    """Build a registered size distribution, e.g. ``size_distribution("rosin-rammler",
    x_char=50e-6, q=2.5, d_min=5e-6, d_max=200e-6)``."""
    SIZE.code(name)  # ValueError naming the allowed values
    return SIZE[name].load()(**params)


# -- moments of a parcel sample (count-weighted)
def number_mean(d: np.ndarray, count: np.ndarray) -> float:
    """Sampled ``D10 = sum(n d) / sum(n)`` (m)."""
    return float(np.sum(count * d) / np.sum(count))


def sauter_mean(d: np.ndarray, count: np.ndarray) -> float:
    """Sampled ``D32 = sum(n d^3) / sum(n d^2)`` (m)."""
    return float(np.sum(count * d**3) / np.sum(count * d**2))


def mass_mean(d: np.ndarray, count: np.ndarray) -> float:
    """Sampled ``D43 = sum(n d^4) / sum(n d^3)`` (m)."""
    return float(np.sum(count * d**4) / np.sum(count * d**3))


def mass_median(d: np.ndarray, count: np.ndarray) -> float:
    """Sampled mass median diameter (m): the mass-weighted median of ``d``."""
    order = np.argsort(d, kind="stable")
    m = np.cumsum((count * d**3)[order])
    return float(d[order][np.searchsorted(m, 0.5 * m[-1])])
