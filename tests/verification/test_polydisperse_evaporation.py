"""Issue 3: homogeneous d2-law vaporisation of a polydisperse cloud (after Pai & Subramaniam
2006) against the analytic solution of the spray equation.

Setup. A homogeneous cloud: liquid mass ``MASS`` (kg per m2 of cross-section) spread over a
1D slab of length ``LENGTH`` (the volume per m2), so positions play no role; the gas state
is fixed and uniform; no drag, no heat transfer (``T`` frozen at ``T0``, so the liquid
density is constant), d2-law evaporation with a constant ``K``::

    d^2(t) = d0^2 - K t      (diameter form, K in m2 s-1)
    r^2(t) = r0^2 - k t      (radius form, k = K / 4)

Droplet sizes: the truncated Rosin-Rammler *mass* distribution of the injection module,
``q3(d) = (q / X) (d / X)^(q-1) exp(-(d / X)^q)`` on ``[D_MIN, D_MAX]``, sampled with its
equal-mass parcels (each parcel carries the droplet count that gives it mass
``MASS / N``).

Analytic solution (derived here, independently of the module). The number pdf is
``f0(d0) ∝ q3(d0) / d0^3``. The spray equation ``df/dt + d(f dd/dt)/dd = 0`` with
``dd/dt = -K / (2 d)`` is solved along characteristics (``d^2 + K t = d0^2``)::

    f(d, t) = f0(sqrt(d^2 + K t)) d / sqrt(d^2 + K t),   d > 0
            (in radius form f(r, t) = f0(sqrt(r^2 + k t)) r / sqrt(r^2 + k t))

so with ``s^2 = K t`` the number density is ``n(t) = n0 P(d0 > s)``, ``D10 = E[sqrt(d0^2 -
s^2) | d0 > s]``, ``D32 = E[(d0^2 - s^2)^(3/2)] / E[d0^2 - s^2]`` over the survivors and the
liquid mass ``∝ E[(d0^2 - s^2)^(3/2); d0 > s]``. The moments are computed by quadrature of
``f(d, t)`` in the current diameter (a smooth integrand), and cross-checked against the
survivor expectations in ``d0`` (with the truncation points and the kink at ``d0 = s`` as
breakpoints) and, at t = 0, against the module's analytic moments.

The integrator is exact for the d2-law at constant temperature, so the parcel solution
differs from the analytic one only by the sampling error of the initial cloud; a step
longer than the smallest droplets' lifetime must give the same result as fine steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from spraysolver.materials import fuels as fl
from spraysolver.materials.air import AIR, R_UNIVERSAL
from spraysolver.materials.fuels import FUELS
from spraysolver.spray.droplet import advance_droplets, resolve_models
from spraysolver.spray.injectors import InitialCloud
from spraysolver.spray.models import droplet_parameters
from spraysolver.spray.parcels import Parcels
from spraysolver.spray.sampling import cloud_stream
from spraysolver.spray.sizes import RosinRammler

# ---------------------------------------------------------------------- the case
X_CHAR, Q_RR = 50e-6, 3.0  # Rosin-Rammler X (m) and spread q of the mass distribution
D_MIN, D_MAX = 10e-6, 80e-6  # truncation (m): 1.7 % of the untruncated mass is above D_MAX
K_D2 = 1.0e-7  # m2 s-1: d^2 = d0^2 - K t  (radius form r^2 = r0^2 - k t, k = K/4 = 2.5e-8)
T_FIRST = D_MIN**2 / K_D2  # 1e-3 s: lifetime of the smallest droplets
T_LIFE = D_MAX**2 / K_D2  # 0.064 s: lifetime of the largest droplets (T_FIRST = T_LIFE / 64)
MASS, LENGTH = 0.05, 1.0  # kg m-2 of liquid over a slab of 1 m: 0.05 kg m-3
FUEL = FUELS["n-decane"]
T0 = 300.0  # K, frozen (heat transfer "none")
RHO_L = float(fl.liquid_density(T0, FUEL.params))
CODES = resolve_models("none", "none", "d2-law")
PI6 = math.pi / 6.0

# output times: before the smallest droplets vanish (0.005 < 1/64), just after, ..., and near
# the end of the largest droplets' life (0.9: 1.4 % of the parcels survive)
TIMES = T_LIFE * np.array([0.0, 0.005, 0.03, 0.1, 0.3, 0.6, 0.9])
STATS = ("n", "d10", "d32", "mass")


# ---------------------------------------------------------------------- analytic solution
def mass_pdf(d: float) -> float:
    """Untruncated Rosin-Rammler mass pdf ``dQ3/dd`` of ``1 - Q3 = exp(-(d/X)^q)`` (m-1)."""
    z = (d / X_CHAR) ** Q_RR
    return Q_RR / d * z * math.exp(-z)


def number_pdf(d0: float) -> float:
    """Unnormalised truncated number pdf ``f0 = q3 / d^3`` (zero outside the truncation)."""
    return mass_pdf(d0) / d0**3 if D_MIN <= d0 <= D_MAX else 0.0


def quad(func, a: float, b: float, points=None) -> float:
    value, _ = integrate.quad(func, a, b, points=points, epsabs=0.0, epsrel=1e-13, limit=400)
    return value


MASS_NORM = quad(mass_pdf, D_MIN, D_MAX)  # truncation renormalisation of q3
DROPLETS_PER_F0 = MASS / (RHO_L * PI6 * MASS_NORM)  # droplets (per m2) = this * ∫ f0 dd0


def moments(t: float) -> np.ndarray:
    """``[∫ d^k f(d, t) dd for k = 0..3]`` from the spray-equation solution ``f(d, t)``
    (unnormalised, as ``f0``); the support is ``sqrt(D_MIN^2 - Kt) < d < sqrt(D_MAX^2 - Kt)``."""
    s2 = K_D2 * t
    lo = math.sqrt(max(D_MIN**2 - s2, 0.0))
    hi = math.sqrt(max(D_MAX**2 - s2, 0.0))

    def f(d: float) -> float:
        d0 = math.sqrt(d * d + s2)
        return number_pdf(d0) * d / d0

    return np.array([quad(lambda d, k=k: d**k * f(d), lo, hi) for k in range(4)])


def moments_from_d0(t: float) -> np.ndarray:
    """The same moments as survivor expectations over the initial diameters:
    ``∫ (d0^2 - K t)^(k/2) f0(d0) dd0`` over ``d0 > sqrt(K t)``, with the kink as a breakpoint."""
    s2 = K_D2 * t
    s = math.sqrt(s2)
    points = [s] if D_MIN < s < D_MAX else None

    def g(d0: float, k: int) -> float:
        return number_pdf(d0) * (d0 * d0 - s2) ** (0.5 * k) if d0 * d0 > s2 else 0.0

    return np.array([quad(lambda d0, k=k: g(d0, k), D_MIN, D_MAX, points) for k in range(4)])


def stats_from_moments(m: np.ndarray) -> dict[str, float]:
    """Number density (m-3), D10, D32 (m) and liquid mass (kg m-2) from the raw moments."""
    return {
        "n": DROPLETS_PER_F0 * m[0] / LENGTH,
        "d10": m[1] / m[0],
        "d32": m[3] / m[2],
        "mass": DROPLETS_PER_F0 * RHO_L * PI6 * m[3],
    }


def exact_stats(t: float) -> dict[str, float]:
    return stats_from_moments(moments(t))


def exact_mass(t: float) -> float:
    """Liquid mass (kg m-2) at ``t``: only the third moment."""
    s2 = K_D2 * t
    lo, hi = math.sqrt(max(D_MIN**2 - s2, 0.0)), math.sqrt(max(D_MAX**2 - s2, 0.0))
    if hi == 0.0:
        return 0.0

    def f3(d: float) -> float:
        d0 = math.sqrt(d * d + s2)
        return number_pdf(d0) * d**4 / d0

    return DROPLETS_PER_F0 * RHO_L * PI6 * quad(f3, lo, hi)


def exact_mass_rate(t: float) -> float:
    """``-dM/dt`` (kg m-2 s-1): each droplet loses ``rho_l pi K d / 4`` (from ``dm/dt = rho_l
    pi/6 d(d^3)/dt`` and ``d(d^2)/dt = -K``), so ``-dM/dt = rho_l pi K / 4 * sum d``."""
    m = moments(t)
    return RHO_L * math.pi * K_D2 / 4.0 * DROPLETS_PER_F0 * m[1]


EXACT = [exact_stats(t) for t in TIMES]


# ---------------------------------------------------------------------- parcel solution
def cloud(n: int, sampling: str, seed: int = 0) -> Parcels:
    """Equal-mass parcels of the cloud, sampled by the injection module."""
    size = RosinRammler(X_CHAR, Q_RR, D_MIN, D_MAX)
    batch = InitialCloud(MASS, size, RHO_L, (0.0, LENGTH), T=T0).sample(
        n, cloud_stream(seed, 0), sampling
    )
    p = Parcels(len(batch))
    p.add_batch(batch)
    return p


class Stepper:
    """Advances a parcel set in a fixed uniform gas; ``step`` returns the exchange array."""

    def __init__(self, p: Parcels):
        self.p = p
        n = len(p)
        T_g, pressure = 800.0, 1e5
        rho_g = pressure / (R_UNIVERSAL / AIR.molar_mass * T_g)
        self.gas = tuple(np.full(n, x) for x in (rho_g, 0.0, 0.0, T_g, pressure, 0.0))
        self.exchange = np.zeros((5, n))

    def step(self, dt: float) -> np.ndarray:
        p = self.p
        advance_droplets(
            (p.u, p.v, p.d, p.T),
            p.count,
            self.gas,
            dt,
            FUEL.params,
            AIR.params,
            CODES,
            droplet_parameters({"d2_rate": K_D2}),
            self.exchange,
        )
        return self.exchange


def sampled_stats(p: Parcels) -> dict[str, float]:
    """Count-weighted statistics of the live droplets (``d > 0``)."""
    return sampled_stats_of(p.d, p.count)


def sampled_stats_of(d: np.ndarray, count: np.ndarray) -> dict[str, float]:
    alive = d > 0.0
    c, d = count[alive], d[alive]
    n = np.sum(c)
    m3 = np.sum(c * d**3)
    return {
        "n": n / LENGTH,
        "d10": np.sum(c * d) / n,
        "d32": m3 / np.sum(c * d**2),
        "mass": RHO_L * PI6 * m3,
    }


def relative_errors(n: int, sampling: str, seed: int = 0) -> np.ndarray:
    """``(len(TIMES), 4)`` relative errors of the statistics, one step per output interval
    (the integrator is exact: see ``test_result_does_not_depend_on_dt``)."""
    p = cloud(n, sampling, seed)
    stepper = Stepper(p)
    errors = np.empty((TIMES.size, len(STATS)))
    for i, t in enumerate(TIMES):
        if i > 0:
            stepper.step(t - TIMES[i - 1])
        got = sampled_stats(p)
        errors[i] = [got[k] / EXACT[i][k] - 1.0 for k in STATS]
    return errors


# ---------------------------------------------------------------------- analytic checks
def test_analytic_solution_is_self_consistent():
    """f(d, t) quadrature = survivor expectations in d0 (measured agreement <= 3e-15); t = 0
    = the module's analytic moments (measured <= 7e-16); the mass is MASS at t = 0 and zero
    at T_LIFE; the mass rate is -dM/dt (central difference, measured 1e-9 with h = 1e-5 T)."""
    for t in TIMES:
        a, b = moments(t), moments_from_d0(t)
        assert np.allclose(a, b, rtol=1e-11, atol=0.0), t
    size = RosinRammler(X_CHAR, Q_RR, D_MIN, D_MAX)
    e0 = EXACT[0]
    assert e0["d10"] == pytest.approx(size.number_mean(), rel=1e-12)
    assert e0["d32"] == pytest.approx(size.sauter_mean(), rel=1e-12)
    n0 = MASS / (RHO_L * PI6 * size.number_moment(3.0) * LENGTH)
    assert e0["n"] == pytest.approx(n0, rel=1e-12)
    assert e0["mass"] == pytest.approx(MASS, rel=1e-13)
    assert exact_mass(T_LIFE) == 0.0
    h = 1e-5 * T_LIFE
    for t in (0.1 * T_LIFE, 0.5 * T_LIFE):
        fd = (exact_mass(t - h) - exact_mass(t + h)) / (2.0 * h)
        assert fd == pytest.approx(exact_mass_rate(t), rel=1e-7)
    # the statistics move a lot over the cloud's life: a real test of the evolution
    assert EXACT[3]["n"] < 0.5 * EXACT[0]["n"] and EXACT[-1]["n"] < 1e-3 * EXACT[0]["n"]
    assert EXACT[-1]["d32"] < 0.6 * EXACT[0]["d32"] and EXACT[-1]["mass"] < 1e-3 * MASS


# ---------------------------------------------------------------------- accuracy
# Relative-error tolerances with N = 2^16 parcels, (t <= 0.6 T_LIFE, t = 0.9 T_LIFE) per
# statistic. Late times are looser: only 1.4 % of the parcels (~900) survive at 0.9 T_LIFE.
# lattice (deterministic), measured max: early n 1.3e-4, d10 9.5e-5, d32 3.1e-5, mass
#   4.1e-5; late 4.1e-4, 1.6e-4, 3.6e-4, 1.0e-3 -> tolerances 2.5x those.
# sobol (seed 0 is tested; tolerances cover the worst of seeds 0-29 by 2-3x), measured
#   seed 0: early n 1.3e-4, d10 1.2e-4, d32 5e-9, mass 7e-9; late 4.6e-4, 4.3e-4, 2.2e-6,
#   7e-7; worst of 30 seeds: early 1.3e-4, 1.3e-4, 1.5e-7, 3.7e-8; late 7.1e-4, 7.1e-4,
#   1.0e-5, 4.5e-6. The number density and D10 are dominated by the small droplets whose
#   survivor indicator is discontinuous in the unit variable (an O(1/N) stratification
#   error: one parcel at the kink, ~1/900 of the survivors late); D32 and the mass are
#   weighted by d^2, d^3 and converge much faster.
TOLERANCE = {
    "lattice": (
        {"n": 3e-4, "d10": 2.5e-4, "d32": 1e-4, "mass": 1e-4},
        {"n": 1e-3, "d10": 4e-4, "d32": 1e-3, "mass": 2.5e-3},
    ),
    "sobol": (
        {"n": 3e-4, "d10": 3e-4, "d32": 5e-7, "mass": 1e-7},
        {"n": 2e-3, "d10": 2e-3, "d32": 3e-5, "mass": 1.5e-5},
    ),
}


@pytest.mark.parametrize("sampling", sorted(TOLERANCE))
def test_statistics_match_the_analytic_solution(sampling):
    """Number density, D10, D32 and liquid mass of 2^16 parcels at t / T_LIFE = 0, 0.005
    (before the smallest droplets vanish), 0.03 (just after), 0.1, 0.3, 0.6 and 0.9."""
    errors = np.abs(relative_errors(2**16, sampling))
    early, late = TOLERANCE[sampling]
    for j, name in enumerate(STATS):
        assert np.all(errors[:-1, j] <= early[name]), (name, errors[:, j])
        assert errors[-1, j] <= late[name], (name, errors[:, j])


# ---------------------------------------------------------------------- convergence
def rms_error(n: int, sampling: str, seeds: int) -> float:
    """RMS over seeds, the 4 statistics and the 6 times t > 0 of the relative errors."""
    e = np.stack([relative_errors(n, sampling, seed)[1:] for seed in range(seeds)])
    return float(np.sqrt(np.mean(e**2)))


# RMS error at N = 1024, 4096, 16384 (16 seeds; lattice: one deterministic sample), measured
# with three independent sets of 16 seeds (0-15 are tested, 100-115 and 200-215 as checks):
#   random      7.8e-2, 5.4e-2, 2.4e-2: order over 16x 0.42 (0.47, 0.47); per 4x 0.27-0.58
#   stratified  1.1e-2, 2.6e-3, 5.4e-4: order 1.08 (1.04, 1.09); per 4x 0.87-1.20
#   sobol       1.1e-2, 2.7e-3, 6.7e-4: order 1.02 (1.04, 1.21); per 4x 0.93-1.33
#   lattice     2.0e-2, 4.4e-3, 2.9e-4: order 1.52; per 4x 1.09, 1.95
# Expected: N^-1/2 for random sampling; ~N^-1 for stratified / Sobol (the survivor
# indicator d0 > sqrt(K t) is a discontinuity of the integrand: one stratum straddles it;
# the smooth part converges as N^-3/2); lattice (centred Kronecker) ~ N^-1 up to logs.
# (min order over 16x, max order over 16x, min error ratio per factor 4 in N)
CONVERGENCE = {
    "random": (0.3, 0.7, 1.25),
    "stratified": (0.85, 1.6, 2.5),
    "sobol": (0.85, 1.6, 2.5),
    "lattice": (1.0, 2.5, 3.0),
}


@pytest.mark.parametrize("sampling", sorted(CONVERGENCE))
def test_error_converges_with_parcels(sampling):
    seeds = 1 if sampling == "lattice" else 16
    errs = np.array([rms_error(n, sampling, seeds) for n in (1024, 4096, 16384)])
    order = math.log(errs[0] / errs[2]) / math.log(16.0)
    lo, hi, ratio = CONVERGENCE[sampling]
    assert lo <= order <= hi, (errs, order)
    assert np.all(errs[:-1] / errs[1:] >= ratio), errs
    if sampling != "random":  # beat random by > 10x at 16384 (measured 36-80x)
        assert errs[-1] < 2e-3, errs


# ---------------------------------------------------------------------- fine time grid
N_FINE = 2**12
STEPS_LIFE = 1000  # fine steps over T_LIFE: T_FIRST = 15.6 fine steps
DT_FINE = T_LIFE / STEPS_LIFE
STEPS = 1050  # to 1.05 T_LIFE: every droplet has gone
COARSE = 50  # a coarse step = 50 fine steps = 0.05 T_LIFE = 3.2 T_FIRST
RATE = RHO_L * math.pi * K_D2 / 4.0  # a droplet loses RATE * d kg s-1


def run_fine(n: int = N_FINE, remove_below: float = 0.0) -> dict:
    """A Sobol cloud of ``n`` parcels advanced ``STEPS`` fine steps, recording per step the
    liquid mass, the evaporated mass ``sum(exchange[0])`` and the live parcels, and checking
    each parcel's mass change against the d2-law bracket: ``-dm/dt = RATE d`` decreases in
    time, so over one step a parcel loses between ``count RATE d dt`` at the end and at the
    start of the step (a droplet that vanishes within the step included: it loses its last
    ``m = c (K tau)^(3/2)`` with ``tau <= dt``, at most 2/3 of the start-of-step bound).

    ``remove_below`` > 0 imitates a faulty model that drops droplets below that diameter
    (a jump): it shows that the bracket detects one.
    """
    p = cloud(n, "sobol")
    stepper = Stepper(p)
    rec = {
        "m0": p.mass(RHO_L),
        "mass": np.empty(STEPS + 1),
        "evap": np.zeros(STEPS + 1),  # sum of exchange[0] over step k (ending at k DT_FINE)
        "alive": np.empty(STEPS + 1, dtype=np.int64),
        "above": -np.inf,  # max over parcels and steps of loss / upper bound - 1
        "below": -np.inf,  # max over parcels and steps of (lower bound - loss) / upper bound
        "exchange_error": 0.0,  # max |exchange[0] - loss| / parcel mass
        "d": {},
    }
    m_parcel = rec["m0"] / n
    for k in range(STEPS + 1):
        if k > 0:
            m_old = p.masses(RHO_L)
            upper = RATE * p.count * p.d * DT_FINE
            ex = stepper.step(DT_FINE)[0]
            if remove_below > 0.0:
                p.d[p.d < remove_below] = 0.0
            loss = m_old - p.masses(RHO_L)
            lower = RATE * p.count * p.d * DT_FINE
            rec["evap"][k] = np.sum(ex)
            rec["exchange_error"] = max(rec["exchange_error"], np.max(np.abs(ex - loss)) / m_parcel)
            live = upper > 0.0
            assert np.all(loss[~live] == 0.0)
            if np.any(live):
                rec["above"] = max(rec["above"], np.max(loss[live] / upper[live]) - 1.0)
                rec["below"] = max(rec["below"], np.max((lower - loss)[live] / upper[live]))
        rec["mass"][k] = p.mass(RHO_L)
        rec["alive"][k] = np.count_nonzero(p.d > 0.0)
        if k % COARSE == 0:
            rec["d"][k] = p.d.copy()
    return rec


@pytest.fixture(scope="module")
def fine_run() -> dict:
    return run_fine()


def test_result_does_not_depend_on_dt(fine_run):
    """Steps of 0.05 T_LIFE (3.2 lifetimes of the smallest droplets: the first one empties
    every droplet below 18 um) and a single step of 0.6 T_LIFE give the fine-step state to
    round-off: the same live parcels, d^2 within 1e-13 D_MAX^2 (measured 8e-15: one rounding
    per step, accumulated), statistics within 1e-12 (measured 8e-15) and the same evaporated
    mass within 1e-13 of the total (measured 3e-16)."""

    def compare(p: Parcels, k: int) -> None:
        d_fine = fine_run["d"][k]
        assert np.array_equal(p.d > 0.0, d_fine > 0.0), k
        assert np.max(np.abs(p.d**2 - d_fine**2)) <= 1e-13 * D_MAX**2, k
        if np.any(d_fine > 0.0):
            ref = sampled_stats_of(d_fine, p.count)
            got = sampled_stats(p)
            for name in STATS:
                assert got[name] == pytest.approx(ref[name], rel=1e-12, abs=0.0), (k, name)

    coarse = cloud(N_FINE, "sobol")
    stepper = Stepper(coarse)
    m0 = coarse.mass(RHO_L)
    evap = 0.0
    for j in range(1, STEPS // COARSE + 1):
        evap += np.sum(stepper.step(COARSE * DT_FINE)[0])
        compare(coarse, j * COARSE)
        fine_evap = np.sum(fine_run["evap"][: j * COARSE + 1])
        assert abs(evap - fine_evap) <= 1e-13 * m0
    one = cloud(N_FINE, "sobol")
    Stepper(one).step(0.6 * T_LIFE)
    compare(one, int(0.6 * STEPS_LIFE))


def test_no_jump_when_droplets_vanish(fine_run):
    """The liquid mass is as continuous in time as the exact one: no step loses more than
    (max exact mass rate) dt, every parcel stays within its d2-law bracket, and the step
    losses follow the analytic mass curve; hundreds of steps see droplets vanish."""
    dt = DT_FINE
    rate_max = max(exact_mass_rate(t) for t in np.linspace(0.0, T_LIFE, 17))
    assert rate_max == exact_mass_rate(0.0)  # the exact rate decreases: max at t = 0
    # measured 0.9966: the first step is the largest and sits below the bound by its d2-law
    # slack (0.3 %), far more than the sampling error of the initial rate (1e-4 at 4096)
    assert np.max(-np.diff(fine_run["mass"])) <= rate_max * dt
    assert np.max(fine_run["evap"]) <= rate_max * dt
    # per parcel: measured above = -2.5e-4 (the slack K dt / (4 d^2) of the largest drops),
    # below = -2.2e-4; the tolerance is round-off of m_old - m_new (~1e-13 of the bound)
    assert fine_run["above"] <= 1e-9
    assert fine_run["below"] <= 1e-9
    # against the analytic curve: measured 8.6e-5 of rate_max dt per step and 6.4e-7 of the
    # mass overall (seed 0; seeds 1-6: up to 2.1e-4 and 5.2e-6), the Sobol sampling error at
    # N = 4096; the step tolerance 5e-4 rate_max dt is 1.7 % of one parcel's mass, so a
    # parcel vanishing with a few per cent of its mass left would break it
    times = np.arange(STEPS + 1) * dt
    m_exact = np.array([exact_mass(t) for t in times])
    step_error = np.abs(fine_run["evap"][1:] + np.diff(m_exact)) / (rate_max * dt)
    assert np.max(step_error) <= 5e-4
    assert np.max(np.abs(fine_run["mass"] - m_exact)) <= 1.5e-5 * MASS
    # the check is meaningful: droplets vanish in most steps, the first ones at T_FIRST
    alive = fine_run["alive"]
    vanished = -np.diff(alive)
    assert np.count_nonzero(vanished) > 800  # measured 922 of the 1000 steps to T_LIFE
    assert np.argmax(vanished > 0) + 1 == math.ceil(T_FIRST / dt)
    assert alive[0] == N_FINE and alive[-1] == 0


def test_a_vanishing_jump_would_be_detected():
    """Dropping droplets below 5 um (what a 'remove tiny droplets' threshold would do)
    breaks the bracket by far (measured: a step loses 3.3 times its d2-law bound)."""
    rec = run_fine(n=256, remove_below=5e-6)
    assert rec["above"] > 1.0


def test_exchange_accounts_for_every_kilogram(fine_run):
    """sum of exchange[0] = initial - current liquid mass at every step, and = the initial
    mass once every droplet has gone (measured 1.1e-15 and 7e-16 relative; per parcel the
    exchange equals the parcel's mass change to 1e-15 of a parcel mass)."""
    m0 = fine_run["m0"]
    assert m0 == pytest.approx(MASS, rel=1e-13)  # equal-mass parcels carry the cloud mass
    lost = np.cumsum(fine_run["evap"])
    assert np.max(np.abs(lost - (m0 - fine_run["mass"]))) <= 1e-12 * m0
    assert fine_run["exchange_error"] <= 1e-12
    assert fine_run["alive"][-1] == 0 and fine_run["mass"][-1] == 0.0
    assert lost[-1] == pytest.approx(m0, rel=1e-12, abs=0.0)
