"""Parcel storage: growth, compaction without silent mass loss, boundaries, sorting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spraysolver.grid import Grid
from spraysolver.spray.parcels import (
    ALIVE,
    DEAD,
    FLOAT_FIELDS,
    OUTFLOW,
    STUCK,
    Parcels,
    boundary_codes,
    droplet_mass,
    sides_from_gas,
)

RHO_L = 684.0


def random_parcels(rng: np.random.Generator, n: int, lo=-0.5, hi=1.5, capacity=8) -> Parcels:
    p = Parcels(capacity)
    p.add(
        rng.uniform(lo, hi, n),
        rng.uniform(lo, hi, n),
        rng.normal(0, 3, n),
        rng.normal(0, 3, n),
        rng.uniform(5e-6, 80e-6, n),
        rng.uniform(280, 350, n),
        rng.uniform(1, 1e4, n),
    )
    return p


def snapshot(p: Parcels) -> np.ndarray:
    return np.stack([getattr(p, name).copy() for name in FLOAT_FIELDS])


def test_bytes_per_parcel():
    p = Parcels(4)
    per = sum(getattr(p, name).itemsize for name in FLOAT_FIELDS) + p.cell.itemsize
    per += p.status.itemsize
    assert per == Parcels.BYTES_PER_PARCEL == 61 <= 120


def test_growth_keeps_data_and_doubles():
    rng = np.random.default_rng(0)
    p = Parcels(capacity=3)
    chunks, capacities = [], set()
    for _ in range(40):
        n = int(rng.integers(0, 50))
        data = rng.random((7, n))
        sl = p.add(*data)
        assert (sl.start, sl.stop) == (p.n - n, p.n)
        chunks.append(data)
        capacities.add(p.capacity)
        assert p.capacity >= p.n
    assert np.array_equal(snapshot(p), np.concatenate(chunks, axis=1))
    assert len(capacities) < 12  # amortised doubling, not one growth per add
    assert np.all(p.status == ALIVE)
    p.add(1.0, 2.0, 3.0, 4.0, 5e-6, 300.0, 7.0)  # scalars broadcast to one parcel
    assert p.x[-1] == 1.0 and p.count[-1] == 7.0


def test_compaction_keeps_mass_exactly_and_order():
    rng = np.random.default_rng(1)
    p = random_parcels(rng, 5000)
    m0 = math.fsum(p.masses(RHO_L))
    mom0 = p.momentum(RHO_L)
    status = rng.choice([ALIVE, STUCK, DEAD, OUTFLOW], size=p.n, p=[0.5, 0.1, 0.2, 0.2])
    p.status[:] = status
    before = snapshot(p)
    removed, outflow = p.compact(RHO_L)
    keep = status < DEAD
    assert np.array_equal(snapshot(p), before[:, keep])  # survivors, in order
    assert np.array_equal(p.status, status[keep])
    assert removed.parcels == np.sum(status == DEAD)
    assert outflow.parcels == np.sum(status == OUTFLOW)
    dead = status == DEAD
    assert removed.droplets == pytest.approx(before[6, dead].sum(), rel=1e-14)
    total = math.fsum(p.masses(RHO_L)) + removed.mass + outflow.mass
    assert total == pytest.approx(m0, rel=1e-14)
    mom = p.momentum(RHO_L)
    assert mom[0] + removed.momentum_x + outflow.momentum_x == pytest.approx(mom0[0], rel=1e-12)
    assert mom[1] + removed.momentum_y + outflow.momentum_y == pytest.approx(mom0[1], rel=1e-12)
    assert p.removed.mass == removed.mass and p.outflow.mass == outflow.mass
    # compact after a sub-model kills more parcels: accumulates, never silent
    p.status[::3] = DEAD
    m1 = p.mass(RHO_L)
    gone, _ = p.compact(RHO_L)
    assert p.mass(RHO_L) + gone.mass == pytest.approx(m1, rel=1e-14)
    assert p.removed.mass == pytest.approx(removed.mass + gone.mass, rel=1e-15)


def test_per_parcel_density():
    rng = np.random.default_rng(2)
    p = random_parcels(rng, 100)
    rho = rng.uniform(600, 800, p.n)
    want = math.fsum(p.count * droplet_mass(p.d, rho))
    p.status[:] = DEAD
    assert p.compact(rho)[0].mass == pytest.approx(want, rel=1e-14)
    assert p.n == 0


def test_reflecting_walls():
    rng = np.random.default_rng(3)
    grid = Grid(2, 8, 4, 0.0, 1.0, -0.5, 0.5)
    p = random_parcels(rng, 4000, lo=-0.9, hi=1.9)
    x0, y0, u0, v0 = p.x.copy(), p.y.copy(), p.u.copy(), p.v.copy()
    m0 = p.mass(RHO_L)
    sides = dict.fromkeys(("x_low", "x_high", "y_low", "y_high"), "reflect")
    out = p.apply_boundaries(grid, sides, RHO_L)
    assert out.parcels == 0 and p.n == 4000 and p.mass(RHO_L) == m0
    assert np.all((p.x >= 0) & (p.x <= 1) & (p.y >= -0.5) & (p.y <= 0.5))
    low = (x0 < 0) & (x0 > -1)
    assert np.array_equal(p.x[low], -x0[low]) and np.all(p.u[low] == np.abs(u0[low]))
    high = (x0 > 1) & (x0 < 2)
    assert np.allclose(p.x[high], 2 - x0[high], rtol=0, atol=1e-15)
    assert np.all(p.u[high] == -np.abs(u0[high]))
    inside = (x0 >= 0) & (x0 <= 1) & (y0 >= -0.5) & (y0 <= 0.5)
    assert np.array_equal(p.u[inside], u0[inside]) and np.array_equal(p.v[inside], v0[inside])
    assert np.all(np.abs(p.u) == np.abs(u0)) and np.all(np.abs(p.v) == np.abs(v0))


def test_periodic_wrap_keeps_positions_inside():
    rng = np.random.default_rng(4)
    grid = Grid(1, 16, 1, 0.2, 0.7)
    p = random_parcels(rng, 3000, lo=-3.0, hi=4.0)
    x0, u0 = p.x.copy(), p.u.copy()
    p.x[:3] = (0.7, 0.2, 0.7 - 1e-17)
    x0[:3] = p.x[:3]
    sides = {"x_low": "periodic", "x_high": "periodic"}
    p.apply_boundaries(grid, sides, RHO_L)
    assert np.all((p.x >= 0.2) & (p.x < 0.7))
    shift = (p.x - x0) / 0.5
    assert np.allclose(shift, np.round(shift), atol=1e-12)
    assert np.array_equal(p.u, u0)
    assert p.x[0] == 0.2  # a parcel exactly on x1 wraps to x0


def test_stick_keeps_mass_on_the_wall():
    grid = Grid(1, 10, 1, 0.0, 1.0)
    p = Parcels()
    p.add([-0.1, 0.5, 1.2], 0.5, [-2.0, 1.0, 3.0], [0.5, 0.5, 0.5], 1e-5, 300.0, 10.0)
    m0 = p.mass(RHO_L)
    p.apply_boundaries(grid, {"x_low": "stick", "x_high": "stick"}, RHO_L)
    assert np.array_equal(p.x, [0.0, 0.5, 1.0])
    assert np.array_equal(p.u, [0.0, 1.0, 0.0]) and np.array_equal(p.v, [0.0, 0.5, 0.0])
    assert np.array_equal(p.status, [STUCK, ALIVE, STUCK])
    assert p.mass(RHO_L) == m0
    assert np.array_equal(p.locate(grid), [0, 5, 9])


def test_outflow_tally():
    rng = np.random.default_rng(5)
    grid = Grid(2, 8, 8, 0.0, 1.0, 0.0, 2.0)
    p = random_parcels(rng, 5000, lo=-0.5, hi=2.5)
    x, y, u, v = p.x.copy(), p.y.copy(), p.u.copy(), p.v.copy()
    m, count = p.masses(RHO_L).copy(), p.count.copy()
    m0 = p.mass(RHO_L)
    sides = {"x_low": "outflow", "x_high": "outflow", "y_low": "reflect", "y_high": "outflow"}
    out = p.apply_boundaries(grid, sides, RHO_L)
    # leaving: outside in x, or above y1 (possibly after reflecting at y0: y < -2 cannot occur)
    gone = (x < 0) | (x > 1) | (y > 2) | (-y > 2)
    assert out.parcels == gone.sum() and p.n == 5000 - gone.sum()
    assert out.mass == pytest.approx(m[gone].sum(), rel=1e-13)
    assert out.momentum_x == pytest.approx(np.sum(m[gone] * u[gone]), rel=1e-12)
    assert out.momentum_y == pytest.approx(np.sum(m[gone] * v[gone]), rel=1e-12)
    assert out.droplets == pytest.approx(count[gone].sum(), rel=1e-13)
    assert out.mass_temperature > 0
    assert p.mass(RHO_L) + p.outflow.mass == pytest.approx(m0, rel=1e-14)
    assert np.all((p.x >= 0) & (p.x <= 1) & (p.y >= 0) & (p.y <= 2))


@settings(max_examples=40, deadline=None)
@given(
    kx=st.sampled_from(["periodic", "mixed", "reflect", "stick", "outflow"]),
    ky=st.sampled_from(["periodic", "mixed", "reflect", "stick", "outflow"]),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.0, 3.0),
)
def test_boundaries_keep_parcels_inside_and_mass(kx, ky, seed, spread):
    rng = np.random.default_rng(seed)
    grid = Grid(2, 4, 4, -1.0, 1.0, 0.0, 0.5)
    p = Parcels()
    n = 300
    p.add(
        rng.uniform(-1 - spread, 1 + spread, n),
        rng.uniform(-spread, 0.5 + spread, n),
        rng.normal(size=n),
        rng.normal(size=n),
        rng.uniform(1e-6, 1e-4, n),
        300.0,
        rng.uniform(0.1, 10, n),
    )
    m0 = math.fsum(p.masses(RHO_L))

    def pair(kind):
        return ("reflect", "outflow") if kind == "mixed" else (kind, kind)

    (xl, xh), (yl, yh) = pair(kx), pair(ky)
    p.apply_boundaries(grid, {"x_low": xl, "x_high": xh, "y_low": yl, "y_high": yh}, RHO_L)
    assert np.all((p.x >= -1) & (p.x <= 1) & (p.y >= 0) & (p.y <= 0.5))
    if "periodic" == kx:
        assert np.all(p.x < 1)
    assert math.fsum(p.masses(RHO_L)) + p.outflow.mass == pytest.approx(m0, rel=1e-13)


def test_sort_by_cell_preserves_the_multiset():
    rng = np.random.default_rng(6)
    grid = Grid(2, 7, 5, 0.0, 1.0, 0.0, 1.0)
    p = random_parcels(rng, 2000, lo=0.0, hi=1.0)
    p.status[::7] = STUCK
    rows = np.vstack([snapshot(p), p.status[None, :].astype(float)])
    offsets = p.sort_by_cell(grid)
    after = np.vstack([snapshot(p), p.status[None, :].astype(float)])
    key = np.lexsort(rows[::-1])
    key_after = np.lexsort(after[::-1])
    assert np.array_equal(rows[:, key], after[:, key_after])
    assert np.all(np.diff(p.cell) >= 0)
    assert np.array_equal(np.diff(offsets), np.bincount(p.cell, minlength=35))
    ix = np.clip(np.floor(p.x / grid.dx).astype(int), 0, 6)
    iy = np.clip(np.floor(p.y / grid.dy).astype(int), 0, 4)
    assert np.array_equal(p.cell, iy * 7 + ix)


def test_side_validation_and_gas_mapping():
    with pytest.raises(ValueError):
        boundary_codes({"x_low": "periodic", "x_high": "reflect"}, 1)
    with pytest.raises(ValueError):
        boundary_codes({"x_low": "wall", "x_high": "wall"}, 1)
    with pytest.raises(ValueError):
        boundary_codes({"x_low": "reflect", "x_high": "reflect"}, 2)  # y sides missing
    gas = {"x_low": "inflow", "x_high": "outflow", "y_low": "wall", "y_high": "periodic"}
    assert sides_from_gas(gas, wall="stick") == {
        "x_low": "outflow",
        "x_high": "outflow",
        "y_low": "stick",
        "y_high": "periodic",
    }
