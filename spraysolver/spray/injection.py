"""Injection: droplet size distributions, unit-cube samplers, initial clouds and injectors.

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

Unit samplers (:data:`spraysolver.spray.models.SAMPLING`) give points in ``[0, 1)^k`` that are
mapped by inverse CDFs (monotone, so stratification carries over to each variable):

- ``random``: ``Generator.random``;
- ``latin-hypercube``: one uniform per stratum in every dimension separately: for ``N``
  points, ``u_ij = (pi_j(i) + U_ij) / N`` with independent random permutations ``pi_j``. It
  stratifies each marginal only: in 2D the points in a mesh cell are as noisy as random ones;
- ``stratified``: jittered stratification (Cook, ACM Trans. Graph. 5, 1986) of the *position*
  dimensions jointly, so that what a mesh cell receives is stratified (:func:`stratum_rows`),
  and the remaining dimensions (size, ...) as a Latin hypercube. With one position dimension,
  or none (the size and angle of a nozzle's parcels), it is the Latin hypercube itself;
- ``sobol``: ``scipy.stats.qmc.Sobol`` (Owen-scrambled, scrambling seeded from the stream).
  Its balance properties are exact for the first ``2^m`` points; other ``N`` use the first ``N``
  points of the sequence (still low-discrepancy; scipy's power-of-2 warning is silenced).
  An injector draws one sequence for its whole duration, so a parcel's values do not depend
  on the step sizes. Choose ``n_ref`` and the levels so ``N_int`` is a power of two for
  the full balance;
- ``lattice``: deterministic centred points, ``u_i0 = (i + 1/2) / N`` for a cloud's first
  dimension and the centred Kronecker (R_k) sequence ``u_ij = frac(1/2 + i alpha_j)``
  otherwise (Roberts' generalised golden ratios); noise-free, for deterministic tests.

Randomness (docs/theory.md section 6): the only random numbers are drawn from
``np.random.Generator(np.random.PCG64(ss))`` with ``ss = SeedSequence(seed, spawn_key=(group,
index))``: ``group`` :data:`SPAWN_CLOUD` = 0 for initial clouds and :data:`SPAWN_INJECTOR` = 1
for injectors, ``index`` the position of the cloud / injector in the case. This equals
``SeedSequence(seed).spawn(2)[group].spawn(index + 1)[index]``: a stream depends only on
``(seed, group, index)``, so adding an injector (or a cloud) leaves every other stream
unchanged. Groups >= 2 are free for other stochastic sub-models.

Units. In 2D, masses are per unit depth (kg m-1) and an injector's ``mass_flow_rate`` is in
kg s-1 per metre of depth; in 1D masses are per square metre of cross-section (kg m-2) and the
flow rate is kg s-1 m-2 (as :class:`spraysolver.grid.Grid` counts cell volumes).
"""

from __future__ import annotations

import inspect
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import special
from scipy.stats import qmc

from spraysolver.spray.models import SAMPLING, SIZE
from spraysolver.spray.parcels import ParcelBatch, droplet_mass
from spraysolver.spray.scaling import round_parcels

SPAWN_CLOUD = 0
"""Spawn-key group of initial-cloud streams."""
SPAWN_INJECTOR = 1
"""Spawn-key group of injector streams."""

_BELOW_ONE = float(np.nextafter(1.0, 0.0))


# ====================================================================== random streams
def spray_stream(seed: int, group: int, index: int) -> np.random.Generator:
    """The generator of stream ``(group, index)`` of a run with ``seed`` (module docstring)."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(group), int(index)))
    return np.random.Generator(np.random.PCG64(ss))


def injector_stream(seed: int, index: int) -> np.random.Generator:
    """The stream of injector number ``index`` (0-based, case order)."""
    return spray_stream(seed, SPAWN_INJECTOR, index)


def cloud_stream(seed: int, index: int) -> np.random.Generator:
    """The stream of initial cloud number ``index`` (0-based, case order)."""
    return spray_stream(seed, SPAWN_CLOUD, index)


# ====================================================================== size distributions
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


# ====================================================================== unit samplers
def _kronecker_alphas(k: int) -> np.ndarray:
    """Roberts' R_k constants ``alpha_j = phi_k^-(j+1)``, ``phi_k^(k+1) = phi_k + 1``."""
    phi = 2.0
    for _ in range(64):
        phi = (1.0 + phi) ** (1.0 / (k + 1))
    return np.mod(phi ** -np.arange(1.0, k + 1.0), 1.0)


def kronecker_alphas(dims: int, positions: int = 0) -> np.ndarray:
    """The generator of the ``lattice`` sequence ``{0.5 + i alpha}`` over ``dims`` dimensions.

    Roberts' ``R_dims`` in general. With two position dimensions and more after them, the
    positions take ``R_2`` and the rest ``R_(dims-2)``: the projection of ``R_3`` onto its
    first two coordinates is not a good set of the square at the scale of a cell (per-cell
    count error of a 64 x 64 mesh, relative L2: 0.84, 0.59, 0.16 at 4, 16, 64 points per
    cell, against 0.51, 0.25, 0.13 for random points and 0.20, 0.06, 0.02 for ``R_2``). The
    two generators come from fields of degree 3 and ``dims - 2`` (the plastic number, the
    golden ratio for one more dimension), which share only the rationals, so ``1`` and the
    components stay linearly independent over the rationals and the sequence is equidistributed
    in all ``dims`` dimensions (Weyl)."""
    if positions == 2 and dims > 2:
        return np.concatenate([_kronecker_alphas(2), _kronecker_alphas(dims - 2)])
    return _kronecker_alphas(dims)


class UnitSampler:
    """Points of ``[0, 1)^dims`` drawn in sequence: ``draw(n)`` continues where the last
    draw stopped, so a sequence drawn in chunks equals the sequence drawn at once.

    ``total`` (the number of points ever drawn) is required by ``stratified``,
    ``latin-hypercube`` and by ``lattice`` with ``centred_first``.

    ``positions``: how many leading dimensions ``_place`` maps to x (and y). With two,
    ``stratified`` splits the unit square of ``(u_0, u_1)`` into ``N = total`` strata of
    probability exactly ``1/N`` (rows of :func:`stratum_rows`, row ``r`` spanning
    ``[c_r, c_r+1) / N`` in ``u_1`` and cut evenly in ``u_0`` into its ``n_r = c_r+1 - c_r``
    strata), draws one point uniformly in each and visits the strata in the order of a
    random permutation (for an injector, its release order); the other dimensions are a
    Latin hypercube. Point and cone injectors pass 0 (their dimensions are size and angle)
    and 1D sources pass 1: ``stratified`` is then the Latin hypercube, drawing the same
    random numbers. ``aspect``: height / width of the region the two positions map to, so
    that the strata are about square there.
    """

    def __init__(
        self,
        method: str,
        dims: int,
        rng: np.random.Generator,
        total: int | None = None,
        centred_first: bool = False,
        positions: int = 0,
        aspect: float = 1.0,
    ) -> None:
        SAMPLING.code(method)  # ValueError naming the allowed values
        if not 0 <= positions <= min(dims, 2):
            raise ValueError(f"need 0 <= positions <= min(dims, 2), got {positions}")
        self.method, self.dims, self.rng, self.total = method, int(dims), rng, total
        self.centred_first = centred_first
        self.drawn = 0
        latin = method in ("stratified", "latin-hypercube")
        if latin or (method == "lattice" and centred_first):
            if total is None or total < 1:
                raise ValueError(f"sampling {method!r} needs the total number of points")
        self._rows = None
        if latin:
            # one permutation per Latin-hypercube dimension, drawn in order after the strata's
            joint = method == "stratified" and positions == 2
            if joint:
                self._rows = stratum_rows(total, aspect)
            dtype = np.int32 if total < 2**31 else np.int64
            count = dims - 1 if joint else dims
            self._perm = np.stack([rng.permutation(total).astype(dtype) for _ in range(count)])
        elif method == "sobol":
            self._sobol = _sobol(dims, rng)
        elif method == "lattice":
            if centred_first:
                self._alpha = _kronecker_alphas(dims - 1)
            else:
                self._alpha = kronecker_alphas(dims, positions)

    def draw(self, n: int) -> np.ndarray:
        """The next ``n`` points, shape ``(n, dims)``."""
        i0 = self.drawn
        if self.total is not None and i0 + n > self.total:
            raise ValueError(f"{i0 + n} points requested from a sampler of {self.total}")
        self.drawn += n
        if n == 0:
            return np.empty((0, self.dims))
        if self.method == "random":
            return self.rng.random((n, self.dims))
        if self.method in ("stratified", "latin-hypercube"):
            jitter = self.rng.random((n, self.dims))
            perm = self._perm[:, i0 : i0 + n].T
            if self._rows is None:
                return _latin(perm, jitter, self.total)
            square = _jittered(perm[:, 0], jitter[:, :2], self._rows, self.total)
            return np.hstack([square, _latin(perm[:, 1:], jitter[:, 2:], self.total)])
        if self.method == "sobol":
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*balance properties.*")
                return self._sobol.random(n)
        i = np.arange(i0, i0 + n, dtype=np.float64)[:, None]
        kron = np.mod(0.5 + i * self._alpha[None, :], 1.0)
        if not self.centred_first:
            return kron
        return np.hstack([(i + 0.5) / self.total, kron])


def stratum_rows(total: int, aspect: float = 1.0) -> np.ndarray:
    """Row starts ``c_r = floor(r N / k)``, ``r = 0 ... k``, of ``N = total`` equal-probability
    strata of the unit square: ``k = round(sqrt(N aspect))`` rows (clipped to ``[1, N]``), row
    ``r`` holding ``n_r = c_r+1 - c_r`` strata (``floor(N/k)`` or ``ceil(N/k)``, summing to
    ``N``). A stratum of row ``r`` is ``1/n_r`` wide and ``n_r / N`` high: probability ``1/N``,
    about square when the square maps to a region ``aspect`` times as high as wide."""
    k = min(max(round(math.sqrt(total * aspect)), 1), total)
    return np.arange(k + 1, dtype=np.int64) * total // k


def _latin(perm: np.ndarray, jitter: np.ndarray, total: int) -> np.ndarray:
    """Latin-hypercube points ``(pi_j(i) + U_ij) / N``."""
    # (N - 1 + U) / N can round to 1.0: keep the points in [0, 1)
    return np.minimum((perm + jitter) / total, _BELOW_ONE)


def _jittered(
    strata: np.ndarray, jitter: np.ndarray, rows: np.ndarray, total: int
) -> np.ndarray:
    """One point in each of ``strata`` (indices into the strata of :func:`stratum_rows`, row
    by row): stratum ``c_r + j`` gives ``((j + U_0) / n_r, (c_r + n_r U_1) / N)``."""
    r = np.searchsorted(rows, strata, side="right") - 1
    start, width = rows[r], rows[r + 1] - rows[r]
    x = (strata - start + jitter[:, 0]) / width
    y = (start + width * jitter[:, 1]) / total
    return np.minimum(np.stack([x, y], axis=1), _BELOW_ONE)


def _sobol(dims: int, rng: np.random.Generator) -> qmc.Sobol:
    """A scrambled Sobol' engine seeded from ``rng`` (``rng=`` since scipy 1.15, ``seed=``
    before)."""
    key = "rng" if "rng" in inspect.signature(qmc.Sobol).parameters else "seed"
    return qmc.Sobol(d=dims, scramble=True, **{key: rng})


# ====================================================================== loading profiles
class Profile:
    """A normalised density on the unit interval: ``pdf``, ``cdf`` and inverse ``ppf``."""

    def pdf(self, xi: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def cdf(self, xi: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF: bracket in a table of exact CDF values, then safeguarded Newton."""
        u = np.asarray(u, dtype=float)
        nodes = np.linspace(0.0, 1.0, 1025)
        table = self.cdf(nodes)
        j = np.clip(np.searchsorted(table, u, side="right") - 1, 0, nodes.size - 2)
        lo, hi = nodes[j], nodes[j + 1]
        xi = 0.5 * (lo + hi)
        for _ in range(100):
            r = self.cdf(xi) - u
            lo = np.where(r < 0.0, xi, lo)
            hi = np.where(r > 0.0, xi, hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                step = xi - r / self.pdf(xi)
            bisect = ~((step > lo) & (step < hi))
            new = np.where(bisect, 0.5 * (lo + hi), step)
            done = np.all(np.abs(new - xi) <= 4e-16) or np.all(hi - lo <= 4e-16)
            xi = new
            if done:
                break
        return np.clip(xi, 0.0, 1.0)


class UniformProfile(Profile):
    """Uniform loading."""

    def pdf(self, xi: np.ndarray) -> np.ndarray:
        return np.ones_like(np.asarray(xi, dtype=float))

    def cdf(self, xi: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(xi, dtype=float), 0.0, 1.0)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return np.asarray(u, dtype=float).copy()


class FourierProfile(Profile):
    """Smooth loading ``a0 + sum_k a_k cos(2 pi k xi) + b_k sin(2 pi k xi)`` (normalised by
    ``a0``); must be >= 0 on ``[0, 1]``. The CDF is exact, so sampling is exact."""

    def __init__(self, a0: float, cos: tuple[float, ...] = (), sin: tuple[float, ...] = ()):
        self.a0 = float(a0)
        kmax = max(len(cos), len(sin))
        self.a = np.zeros(kmax)
        self.b = np.zeros(kmax)
        self.a[: len(cos)] = cos
        self.b[: len(sin)] = sin
        self.k = np.arange(1, kmax + 1)
        if self.a0 <= 0 or np.min(self.pdf(np.linspace(0.0, 1.0, 4097))) < 0.0:
            raise ValueError("Fourier loading profile must have a0 > 0 and stay >= 0")

    def pdf(self, xi: np.ndarray) -> np.ndarray:
        w = 2.0 * np.pi * np.asarray(xi, dtype=float)[..., None] * self.k
        return 1.0 + (np.cos(w) @ self.a + np.sin(w) @ self.b) / self.a0

    def cdf(self, xi: np.ndarray) -> np.ndarray:
        xi = np.clip(np.asarray(xi, dtype=float), 0.0, 1.0)
        w = 2.0 * np.pi * xi[..., None] * self.k
        tk = 2.0 * np.pi * self.k
        return xi + (
            np.sin(w) @ (self.a / tk) - np.cos(w) @ (self.b / tk) + np.sum(self.b / tk)
        ) / (self.a0)


class TabulatedProfile(Profile):
    """Piecewise-linear loading through ``values`` at equally spaced nodes of ``[0, 1]``.

    The sampled density is this interpolant (error ``O(h^2)`` for a smooth profile with
    ``h = 1 / (len(values) - 1)``); the CDF is its exact integral and is inverted exactly.
    """

    def __init__(self, values: np.ndarray):
        f = np.asarray(values, dtype=float)
        if f.ndim != 1 or f.size < 2 or np.min(f) < 0.0 or not np.sum(f) > 0:
            raise ValueError("tabulated loading needs >= 2 non-negative values, not all zero")
        self.h = 1.0 / (f.size - 1)
        c = np.concatenate([[0.0], np.cumsum(0.5 * self.h * (f[:-1] + f[1:]))])
        self.f, self.c = f / c[-1], c / c[-1]

    @classmethod
    def from_function(
        cls, func: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, nodes: int = 4097
    ) -> TabulatedProfile:
        """Tabulate ``func(x) >= 0`` (any units) at ``nodes`` points of ``[lo, hi]`` (m)."""
        return cls(func(np.linspace(lo, hi, nodes)))

    def _locate(self, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xi = np.clip(np.asarray(xi, dtype=float), 0.0, 1.0)
        j = np.clip((xi / self.h).astype(np.int64), 0, self.f.size - 2)
        return j, xi / self.h - j

    def pdf(self, xi: np.ndarray) -> np.ndarray:
        j, t = self._locate(xi)
        return self.f[j] + t * (self.f[j + 1] - self.f[j])

    def cdf(self, xi: np.ndarray) -> np.ndarray:
        j, t = self._locate(xi)
        return self.c[j] + self.h * t * (self.f[j] + 0.5 * t * (self.f[j + 1] - self.f[j]))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        j = np.clip(np.searchsorted(self.c, u, side="right") - 1, 0, self.f.size - 2)
        r = (u - self.c[j]) / self.h  # solve f_j t + (f_j+1 - f_j) t^2 / 2 = r
        a, b = 0.5 * (self.f[j + 1] - self.f[j]), self.f[j]
        disc = np.sqrt(np.maximum(b * b + 4.0 * a * r, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(disc + b > 0.0, 2.0 * r / (b + disc), 0.0)
        return np.clip((j + np.clip(t, 0.0, 1.0)) * self.h, 0.0, 1.0)


UNIFORM = UniformProfile()
"""The uniform loading profile."""

Field = float | Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A parcel property: a constant, or a function of the positions ``(x, y)`` (m)."""


def _field(value: Field, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = value(x, y) if callable(value) else value
    return np.broadcast_to(np.asarray(out, dtype=float), x.shape).copy()


def _place(
    pts: np.ndarray,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    profile_x: Profile,
    profile_y: Profile,
    dim: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(x, y)`` (m) in a region with loading profiles, from unit points whose
    first one (1D) or two (2D) coordinates map through the inverse CDFs; in 1D every point
    sits at ``y = (y0 + y1) / 2``."""
    (x0, x1), (y0, y1) = x_range, y_range
    x = x0 + (x1 - x0) * profile_x.ppf(pts[:, 0])
    if dim == 2:
        y = y0 + (y1 - y0) * profile_y.ppf(pts[:, 1])
    else:
        y = np.full(pts.shape[0], 0.5 * (y0 + y1))
    return x, y


# ====================================================================== initial cloud
@dataclass(frozen=True)
class InitialCloud:
    """Liquid of total ``mass`` filling ``[x0, x1]`` (x ``[y0, y1]`` in 2D) with loading
    ``M f_x(xi) f_y(eta) / (Lx Ly)`` (kg m-3; ``Ly = 1`` m in 1D), ``xi = (x - x0) / Lx``.

    ``mass``: kg per metre of depth (2D) or per m2 of cross-section (1D). ``rho_l``: liquid
    density (kg m-3). ``u, v`` (m s-1) and ``T`` (K) are constants or functions of ``(x, y)``.
    In 1D every parcel sits at ``y = (y0 + y1) / 2`` and ``profile_y`` is ignored.
    """

    mass: float
    size: SizeDistribution
    rho_l: float
    x_range: tuple[float, float]
    y_range: tuple[float, float] = (0.0, 1.0)
    dim: int = 1
    profile_x: Profile = UNIFORM
    profile_y: Profile = UNIFORM
    u: Field = 0.0
    v: Field = 0.0
    T: Field = 300.0

    def __post_init__(self) -> None:
        if self.dim not in (1, 2):
            raise ValueError(f"dim must be 1 or 2, got {self.dim!r}")
        if not (self.mass > 0 and self.rho_l > 0):
            raise ValueError("cloud mass and rho_l must be > 0")
        for lo, hi in (self.x_range, self.y_range):
            if not hi > lo:
                raise ValueError(f"empty cloud region [{lo}, {hi}]")

    def loading(self, x: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
        """Liquid mass per volume (kg m-3) of the cloud at ``(x, y)``."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        xi = (np.asarray(x, dtype=float) - x0) / (x1 - x0)
        rho = self.mass / (x1 - x0) * np.where((xi >= 0) & (xi <= 1), self.profile_x.pdf(xi), 0)
        if self.dim == 2:
            eta = (np.asarray(y, dtype=float) - y0) / (y1 - y0)
            inside = (eta >= 0) & (eta <= 1)
            rho = rho * np.where(inside, self.profile_y.pdf(eta), 0.0) / (y1 - y0)
        return rho

    def sample(
        self, n_parcels: float, rng: np.random.Generator, sampling: str = "random"
    ) -> ParcelBatch:
        """``round_parcels(n_parcels)`` parcels of mass ``mass / N_int`` each.

        Unit dimensions: ``(x, d)`` in 1D, ``(x, y, d)`` in 2D, mapped by inverse CDFs; in 2D
        ``stratified`` stratifies ``(x, y)`` jointly (:class:`UnitSampler`).
        """
        n = round_parcels(n_parcels)
        dims = 2 if self.dim == 1 else 3
        aspect = (self.y_range[1] - self.y_range[0]) / (self.x_range[1] - self.x_range[0])
        sampler = UnitSampler(
            sampling, dims, rng, total=n, centred_first=True, positions=self.dim, aspect=aspect
        )
        pts = sampler.draw(n)
        x, y = _place(pts, self.x_range, self.y_range, self.profile_x, self.profile_y, self.dim)
        d = self.size.sample(pts[:, -1])
        count = (self.mass / n) / droplet_mass(d, self.rho_l)
        u, v = _field(self.u, x, y), _field(self.v, x, y)
        return ParcelBatch(x, y, u, v, d, _field(self.T, x, y), count)


# ====================================================================== injectors
class Injector:
    """Liquid released at ``mass_flow_rate`` during ``[start, start + duration)`` (s): the
    release schedule every injector shares; subclasses say where and how parcels start.

    Over its duration the injector releases ``N_int = round_parcels(n_parcels)`` parcels of
    equal mass ``m_p = mass_flow_rate * duration / N_int`` (so the total is exact to round-off
    for any ``n_parcels``), parcel ``k`` at the centred time ``t_k = start + (k + 1/2)
    duration / N_int``. :meth:`parcels_for_step` returns the parcels with ``t_k < t + dt``
    not released yet: the mass owed for the fraction of a parcel not yet due is carried to
    the next step (the released mass never lags ``mass_flow_rate * (t - start)`` by more than
    ``m_p / 2``), and any step reaching ``start + duration`` releases the rest, whatever the
    step sequence. Parcel ``k``'s properties come from point ``k`` of one unit sequence of
    ``dims`` dimensions (``sampling``), so they do not depend on the step sizes either; its
    first ``positions`` dimensions are positions in a region ``aspect`` times as high as wide
    (:class:`UnitSampler`).
    ``mass_flow_rate``: kg s-1 per metre of depth (2D), per m2 (1D).
    """

    position: tuple[float, float] | None = None
    """The nozzle (m), for injectors that have one."""

    def __init__(
        self,
        *,
        mass_flow_rate: float,
        start: float,
        duration: float,
        size: SizeDistribution,
        rho_l: float,
        T: float,
        n_parcels: float,
        rng: np.random.Generator,
        sampling: str,
        dims: int,
        positions: int = 0,
        aspect: float = 1.0,
    ) -> None:
        if not (mass_flow_rate > 0 and duration > 0 and rho_l > 0):
            raise ValueError("need mass_flow_rate > 0, duration > 0, rho_l > 0")
        self.mass_flow_rate, self.start, self.duration = mass_flow_rate, start, duration
        self.size, self.rho_l, self.T = size, rho_l, T
        self.total_mass = mass_flow_rate * duration
        self.n_int = round_parcels(n_parcels)
        self.parcel_mass = self.total_mass / self.n_int
        self.released = 0
        self._sampler = UnitSampler(
            sampling, dims, rng, total=self.n_int, positions=positions, aspect=aspect
        )

    @property
    def end(self) -> float:
        """End of the injection ``start + duration`` (s)."""
        return self.start + self.duration

    @property
    def injected_mass(self) -> float:
        """Mass released so far, ``released * m_p`` (kg, or per depth / area)."""
        return self.released * self.parcel_mass

    def due(self, t: float) -> int:
        """Parcels with release time ``t_k < t``: ``ceil((t - start) N_int / duration - 1/2)``,
        clipped to ``[0, N_int]`` (``N_int`` from ``start + duration`` on)."""
        if t >= self.end:
            return self.n_int
        k = math.ceil((t - self.start) * self.n_int / self.duration - 0.5)
        return min(max(k, 0), self.n_int)

    def parcels_for_step(self, t: float, dt: float) -> ParcelBatch:
        """The parcels released in ``[t, t + dt)`` (see the class docstring)."""
        k0 = self.released
        k1 = max(self.due(t + dt), k0)
        n = k1 - k0
        if n == 0:
            return ParcelBatch.empty()
        self.released = k1
        pts = self._sampler.draw(n)
        x, y, u, v, d = self._start(pts)
        k = np.arange(k0, k1, dtype=np.float64)
        t_inject = self.start + (k + 0.5) * (self.duration / self.n_int)
        count = self.parcel_mass / droplet_mass(d, self.rho_l)
        return ParcelBatch(x, y, u, v, d, np.full(n, float(self.T)), count, t_inject)

    def _start(self, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(x, y, u, v, d)`` of the parcels of unit points ``pts``."""
        raise NotImplementedError


def _unit_direction(direction: tuple[float, float], dim: int, speed: float) -> tuple[float, float]:
    """``direction`` scaled to unit length (only its x sign in 1D); checks ``dim`` and
    ``speed >= 0``."""
    if dim not in (1, 2):
        raise ValueError(f"dim must be 1 or 2, got {dim!r}")
    norm = math.hypot(*direction) if dim == 2 else abs(direction[0])
    if not norm > 0:
        raise ValueError("injector direction must be non-zero")
    if not speed >= 0:
        raise ValueError("need speed >= 0")
    return (direction[0] / norm, direction[1] / norm if dim == 2 else 0.0)


class ConeInjector(Injector):
    """A nozzle at ``position`` (m) releasing parcels at speed ``speed`` (m s-1) inside a
    cone of ``half_angle`` (rad) about ``direction``, on the schedule of :class:`Injector`.

    Geometry: in 2D the direction of parcel ``k`` makes the angle ``phi = half_angle (2 w - 1)``
    with ``direction`` (a planar fan, uniform in angle); in 1D only the sign of
    ``direction[0]`` counts, ``u = sign * speed * cos(phi)`` and ``v = 0``. Unit dimensions:
    ``(d, phi)``, no positions: ``stratified`` is a Latin hypercube of them.
    """

    def __init__(
        self,
        *,
        position: tuple[float, float],
        direction: tuple[float, float],
        half_angle: float,
        speed: float,
        sampling: str = "random",
        dim: int = 2,
        **schedule: object,
    ) -> None:
        self.direction = _unit_direction(direction, dim, speed)
        if not (0.0 <= half_angle <= math.pi):
            raise ValueError("half_angle must be in [0, pi] (radians)")
        self.position = (float(position[0]), float(position[1]))
        self.half_angle, self.speed, self.dim = float(half_angle), float(speed), dim
        super().__init__(sampling=sampling, dims=2, **schedule)  # type: ignore[arg-type]

    def _start(self, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        n = pts.shape[0]
        d = self.size.sample(pts[:, 0])
        phi = self.half_angle * (2.0 * pts[:, 1] - 1.0)
        if self.dim == 2:
            theta = math.atan2(self.direction[1], self.direction[0]) + phi
            u, v = self.speed * np.cos(theta), self.speed * np.sin(theta)
        else:
            u, v = self.direction[0] * self.speed * np.cos(phi), np.zeros(n)
        x, y = np.full(n, self.position[0]), np.full(n, self.position[1])
        return x, y, u, v, d


class VolumeInjector(Injector):
    """Liquid released throughout a region, on the schedule of :class:`Injector`: a
    distributed source whose mass per volume and time is

        S(x, y) = mass_flow_rate f_x(xi) f_y(eta) / (Lx Ly)     (kg m-3 s-1; Ly = 1 m in 1D)

    with the loading profiles ``f_x``, ``f_y`` of :class:`InitialCloud` over ``x_range``
    (x ``y_range``). A smooth profile gives a source without the kink of a point nozzle, so
    the deterministic solution can converge at the scheme's order. Every parcel starts with
    the velocity ``speed * direction`` (m s-1). Unit dimensions: ``(x, d)`` in 1D, ``(x, y,
    d)`` in 2D, mapped by the inverse CDFs; in 1D parcels sit at ``y = (y0 + y1) / 2``. In 2D
    ``stratified`` stratifies ``(x, y)`` jointly (:class:`UnitSampler`).
    """

    def __init__(
        self,
        *,
        x_range: tuple[float, float],
        y_range: tuple[float, float],
        direction: tuple[float, float],
        speed: float,
        profile_x: Profile = UNIFORM,
        profile_y: Profile = UNIFORM,
        sampling: str = "random",
        dim: int = 2,
        **schedule: object,
    ) -> None:
        unit = _unit_direction(direction, dim, speed)
        for lo, hi in (x_range, y_range):
            if not hi > lo:
                raise ValueError(f"empty injection region [{lo}, {hi}]")
        self.x_range, self.y_range, self.dim = x_range, y_range, dim
        self.profile_x, self.profile_y = profile_x, profile_y
        self.velocity = (speed * unit[0], speed * unit[1])
        aspect = (y_range[1] - y_range[0]) / (x_range[1] - x_range[0])
        super().__init__(
            sampling=sampling, dims=dim + 1, positions=dim, aspect=aspect, **schedule  # type: ignore[arg-type]
        )

    def rate(self, x: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
        """Liquid mass released per volume and time at ``(x, y)`` (kg m-3 s-1), during the
        injection."""
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        xi = (np.asarray(x, dtype=float) - x0) / (x1 - x0)
        inside = (xi >= 0) & (xi <= 1)
        out = self.mass_flow_rate / (x1 - x0) * np.where(inside, self.profile_x.pdf(xi), 0.0)
        if self.dim == 2:
            eta = (np.asarray(y, dtype=float) - y0) / (y1 - y0)
            inside = (eta >= 0) & (eta <= 1)
            out = out * np.where(inside, self.profile_y.pdf(eta), 0.0) / (y1 - y0)
        return out

    def _start(self, pts: np.ndarray) -> tuple[np.ndarray, ...]:
        n = pts.shape[0]
        x, y = _place(pts, self.x_range, self.y_range, self.profile_x, self.profile_y, self.dim)
        d = self.size.sample(pts[:, -1])
        return x, y, np.full(n, self.velocity[0]), np.full(n, self.velocity[1]), d


class PointInjector(ConeInjector):
    """A :class:`ConeInjector` with zero half-angle: every parcel moves along ``direction``."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(half_angle=0.0, **kwargs)  # type: ignore[arg-type]
