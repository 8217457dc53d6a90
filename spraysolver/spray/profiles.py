"""Loading profiles: normalised densities on the unit interval, and positions drawn from them.

A profile (registry :data:`spraysolver.spray.models.PROFILE`, built by :func:`profile`)
gives the shape of a cloud's or a volume injector's liquid loading across its region,
``xi = (x - x0) / (x1 - x0)``: ``pdf(xi)`` with unit integral, its ``cdf`` and the inverse
``ppf`` that maps unit points to positions (:func:`place`).

- ``uniform``: ``f(xi) = 1``;
- ``fourier``: ``f(xi) = 1 + sum_k (a_k cos(2 pi k xi) + b_k sin(2 pi k xi)) / a0``, exact CDF;
- ``tabulated``: the piecewise-linear interpolant through equally spaced values (error
  ``O(h^2)`` for a smooth profile), its CDF integrated and inverted exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from spraysolver.spray.models import PROFILE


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

    def __init__(
        self, a0: float = 1.0, cos: tuple[float, ...] = (), sin: tuple[float, ...] = ()
    ) -> None:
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

    def __init__(self, values: np.ndarray) -> None:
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


def profile(name: str, **params: object) -> Profile:
    """Build a registered loading profile from its case-table keys, e.g.
    ``profile("fourier", cos=[0.5], sin=[])``."""
    PROFILE.code(name)  # ValueError naming the allowed values
    return PROFILE[name].load()(**params)


def place(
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
