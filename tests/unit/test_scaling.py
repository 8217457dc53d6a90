"""Parcel-scaling rule (DESIGN.md section 1): counts per named rule, validation, and the
mass of clouds and injectors exact at every level, also for non-integer parcel numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spraysolver.case.errors import ConfigError
from spraysolver.case.load import validate_case
from spraysolver.spray.injectors import ConeInjector, InitialCloud
from spraysolver.spray.sampling import spray_stream
from spraysolver.spray.scaling import RULES, ScalingRule, round_parcels
from spraysolver.spray.sizes import RosinRammler

LEVELS = (8, 16, 48, 64, 100, 128, 256)
SIZE = RosinRammler(x_char=40e-6, q=2.5, d_min=4e-6, d_max=160e-6)
RHO_L = 684.0


def expected(n_ref: float, nx_ref: int, nx: int, dim: int, b: float | None) -> float:
    """The DESIGN formula written out: N_ref (nx / nx_ref)^(d + b); b None = fixed total."""
    if b is None:
        return n_ref
    return n_ref * (nx / nx_ref) ** (dim + b)


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize(
    ("kwargs", "b"),
    [
        ({"rule": "fixed-total"}, None),
        ({"rule": "fixed-per-cell"}, 0.0),
        ({"rule": "power", "exponent": 1.0}, 1.0),
        ({"rule": "power", "exponent": 0.37}, 0.37),
        ({"rule": "target-order", "order": 0.5}, 0.0),
        ({"rule": "target-order", "order": 1.0}, 1.0),
        ({"rule": "target-order", "order": 2.0}, 3.0),
    ],
)
def test_counts_follow_the_design_formula(kwargs, b, dim):
    rule = ScalingRule(**kwargs, n_ref=1000.0, nx_ref=64)
    assert rule.exponent_b(dim) == (-dim if b is None else b)
    for nx in LEVELS:
        want = expected(1000.0, 64, nx, dim, b)
        assert rule.n_parcels(nx, dim) == pytest.approx(want, rel=1e-15)
        assert rule.n_int(nx, dim) == max(1, math.floor(want + 0.5))


def test_hand_values():
    """A few counts worked out by hand (n_ref = 1000 at nx_ref = 64, mesh refined 2x)."""
    assert ScalingRule("fixed-total", n_ref=1000, nx_ref=64).n_parcels(128, 2) == 1000
    assert ScalingRule("fixed-per-cell", n_ref=1000, nx_ref=64).n_parcels(128, 1) == 2000
    assert ScalingRule("fixed-per-cell", n_ref=1000, nx_ref=64).n_parcels(128, 2) == 4000
    assert ScalingRule("target-order", order=1, n_ref=1000, nx_ref=64).n_parcels(128, 1) == 4000
    assert ScalingRule("target-order", order=2, n_ref=1000, nx_ref=64).n_parcels(128, 1) == 16000
    assert ScalingRule("target-order", order=2, n_ref=1000, nx_ref=64).n_parcels(32, 2) == 31.25
    assert ScalingRule("power", exponent=0.5, n_ref=1000, nx_ref=64).n_int(128, 1) == 2828


def test_round_parcels():
    assert [round_parcels(n) for n in (0.2, 1.0, 2.4, 2.5, 31.25, 1e6 + 0.5)] == [
        1,
        1,
        2,
        3,
        31,
        1000001,
    ]
    with pytest.raises(ValueError):
        round_parcels(0.0)
    with pytest.raises(ValueError):
        round_parcels(math.nan)


@pytest.mark.parametrize(
    "keys",
    [
        {"rule": "nonsense"},
        {"rule": "power"},
        {"rule": "power", "exponent": math.inf},
        {"rule": "fixed-total", "exponent": 1.0},
        {"rule": "target-order"},
        {"rule": "target-order", "order": -1.0},
        {"rule": "power", "exponent": 1.0, "order": 1.0},
        {"rule": "fixed-per-cell", "n_ref": 0.0},
        {"rule": "fixed-per-cell", "nx_ref": 0},
        {"rule": "fixed-per-cell", "nx_ref": 2.5},
    ],
)
def test_invalid_rules_are_refused_by_the_schema(keys):
    """The one check of a rule's keys is the case schema's (``ScalingRule`` does arithmetic)."""
    raw = {
        "mesh": {"dim": 1, "nx": 16},
        "time": {"end": 1e-4},
        "initial": {"type": "uniform", "rho": 1.2, "p": 101325.0},
        "spray": {"cloud": [{"loading": 0.1, "size": {"type": "monodisperse", "d": 2e-5}}]},
        "parcels": keys,
    }
    with pytest.raises(ConfigError, match=r"case.toml: parcels\."):
        validate_case(raw, "case.toml")


def test_bad_dim_and_nx():
    rule = ScalingRule("fixed-total")
    with pytest.raises(ValueError):
        rule.n_parcels(64, 3)
    with pytest.raises(ValueError):
        rule.n_parcels(0, 1)
    assert set(RULES) == {"fixed-total", "fixed-per-cell", "power", "target-order"}


@pytest.mark.parametrize("sampling", ["random", "stratified", "sobol", "lattice"])
@pytest.mark.parametrize("dim", [1, 2])
def test_mass_exact_at_every_level(sampling, dim):
    """Cloud and injector masses are exact (1e-13) at every level, N integer or not."""
    rule = ScalingRule("power", exponent=0.3, n_ref=37.3, nx_ref=16)
    cloud_mass, mdot, duration = 2.7e-3, 1.3e-2, 1.7e-3
    for nx in (4, 8, 16, 27, 32):
        n = rule.n_parcels(nx, dim)
        assert n != round(n)  # non-integer at every level
        cloud = InitialCloud(mass=cloud_mass, size=SIZE, rho_l=RHO_L, x_range=(0.1, 0.4), dim=dim)
        batch = cloud.sample(n, spray_stream(5, 0, 0), sampling)
        assert len(batch) == rule.n_int(nx, dim)
        assert batch.mass(RHO_L) == pytest.approx(cloud_mass, rel=1e-13)
        inj = ConeInjector(
            position=(0.0, 0.5),
            direction=(1.0, 0.0),
            half_angle=0.2,
            speed=50.0,
            mass_flow_rate=mdot,
            start=1e-4,
            duration=duration,
            size=SIZE,
            rho_l=RHO_L,
            T=300.0,
            n_parcels=n,
            rng=spray_stream(5, 1, 0),
            sampling=sampling,
            dim=dim,
        )
        dt = 2.1e-4 * 16 / nx
        masses = [inj.parcels_for_step(k * dt, dt).mass(RHO_L) for k in range(int(3e-3 / dt) + 2)]
        assert math.fsum(masses) == pytest.approx(mdot * duration, rel=1e-13)
        assert inj.released == rule.n_int(nx, dim)
        assert np.isfinite(masses).all()
