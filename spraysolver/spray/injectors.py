"""Where parcels come from: initial clouds and injectors.

An :class:`InitialCloud` fills a region at ``t = 0``; an :class:`Injector` (registry
:data:`spraysolver.spray.models.INJECTOR`) releases liquid on a schedule, from a nozzle
(:class:`PointInjector`, :class:`ConeInjector`) or throughout a region
(:class:`VolumeInjector`). Both draw parcel sizes from a size distribution
(``spray.sizes``), positions from loading profiles (``spray.profiles``) and every other
random property from one unit sequence of a stream of ``spray.sampling``; every parcel of
a cloud or an injector carries the same mass (``spray.sizes``).

Units. In 2D, masses are per unit depth (kg m-1) and an injector's ``mass_flow_rate`` is in
kg s-1 per metre of depth; in 1D masses are per square metre of cross-section (kg m-2) and the
flow rate is kg s-1 m-2 (as :class:`spraysolver.grid.Grid` counts cell volumes).

"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spraysolver.spray.parcels import ParcelBatch, droplet_mass
from spraysolver.spray.profiles import UNIFORM, Profile, place
from spraysolver.spray.sampling import UnitSampler
from spraysolver.spray.scaling import round_parcels
from spraysolver.spray.sizes import SizeDistribution

Field = float | Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A parcel property: a constant, or a function of the positions ``(x, y)`` (m)."""


def _field(value: Field, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = value(x, y) if callable(value) else value
    return np.broadcast_to(np.asarray(out, dtype=float), x.shape).copy()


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
        x, y = place(pts, self.x_range, self.y_range, self.profile_x, self.profile_y, self.dim)
        d = self.size.sample(pts[:, -1])
        count = (self.mass / n) / droplet_mass(d, self.rho_l)
        u, v = _field(self.u, x, y), _field(self.v, x, y)
        return ParcelBatch(x, y, u, v, d, _field(self.T, x, y), count)


# -- injectors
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
            sampling=sampling,
            dims=dim + 1,
            positions=dim,
            aspect=aspect,
            **schedule,  # type: ignore[arg-type]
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
        x, y = place(pts, self.x_range, self.y_range, self.profile_x, self.profile_y, self.dim)
        d = self.size.sample(pts[:, -1])
        return x, y, np.full(n, self.velocity[0]), np.full(n, self.velocity[1]), d


class PointInjector(ConeInjector):
    """A :class:`ConeInjector` with zero half-angle: every parcel moves along ``direction``."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(half_angle=0.0, **kwargs)  # type: ignore[arg-type]
