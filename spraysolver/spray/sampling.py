"""Random streams and unit-cube samplers: where every random number of a run comes from.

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
"""

from __future__ import annotations

import inspect
import math
import warnings

import numpy as np
from scipy.stats import qmc

from spraysolver.spray.models import SAMPLING

SPAWN_CLOUD = 0
"""Spawn-key group of initial-cloud streams."""
SPAWN_INJECTOR = 1
"""Spawn-key group of injector streams."""

_BELOW_ONE = float(np.nextafter(1.0, 0.0))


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


def _jittered(strata: np.ndarray, jitter: np.ndarray, rows: np.ndarray, total: int) -> np.ndarray:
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
