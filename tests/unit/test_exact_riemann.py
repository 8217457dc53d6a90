"""Checks of the independent exact Riemann solver ``tests/exact_riemann.py``.

The reference solver is validated against the published star-region values of
Toro, "Riemann Solvers and Numerical Methods for Fluid Dynamics", 3rd ed.,
chapter 4 (exact solutions of Tests 1-5, gamma = 1.4), and against properties
every exact solution must have: Rankine-Hugoniot conditions across shocks,
isentropy and Riemann-invariant constancy in rarefaction fans, the sonic
condition in transonic fans, mirror symmetry, and conservation of the cell
averages.

``tests/`` has no ``__init__.py``, so pytest's default "prepend" import mode
puts this directory on ``sys.path`` and ``exact_riemann`` imports directly.
"""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
from exact_riemann import cell_averages, sample, star_densities, star_state, wave_speeds

GAMMA = 1.4

SOD_L = (1.0, 0.0, 1.0)
SOD_R = (0.125, 0.0, 0.1)

# Toro ch. 4, Tests 1-5: initial data (rho, u, p) and the published exact
# star-region values (p*, u*, rho*_L, rho*_R), kept as the printed strings.
TORO_TESTS = {
    "test1_sod": ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), ("0.30313", "0.92745", "0.42632", "0.26557")),
    "test2_123": ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), ("0.00189", "0.00000", "0.02185", "0.02185")),
    "test3_blast_left": (
        (1.0, 0.0, 1000.0),
        (1.0, 0.0, 0.01),
        ("460.894", "19.5975", "0.57506", "5.99924"),
    ),
    "test4_blast_right": (
        (1.0, 0.0, 0.01),
        (1.0, 0.0, 100.0),
        ("46.0950", "-6.19633", "5.99242", "0.57511"),
    ),
    "test5_collision": (
        (5.99924, 19.5975, 460.894),
        (5.99242, -6.19633, 46.0950),
        ("1691.64", "8.68975", "14.2823", "31.0426"),
    ),
}

# Tolerance policy for the published numbers.  The book prints 6 significant
# figures for values >= 1 and 5 decimals for values < 1 (so 0.30313 has 5 and
# 0.00189 only 3 significant figures, and u* = 0.00000 has none).  A blanket
# relative tolerance of 1e-5 is therefore the wrong yardstick: it is looser
# than the printing for the 6-figure values (half a unit in the 6th figure is
# <= 5e-6 relative) and too tight for 0.26557 (1.9e-5) or 0.00189 (2.6e-3).
# The exact check is that our value ROUNDS to the printed one:
# |computed - printed| <= half a unit in the last printed digit.
#
# Test 5 is special: its initial data are the Test 3/4 star states ROUNDED to
# 6 figures, whereas the published Test 5 star values belong to the unrounded
# data (the two shocks of Tests 3 and 4 colliding).  The 1e-6 input rounding
# is amplified to ~3e-6 in p* and u* (1691.6470 instead of 1691.6417), so with
# the rounded table inputs only relative 1e-5 (6 significant figures) is
# meaningful; test_toro_test5_unrounded_inputs checks the printed digits.
_REL_TOL_ROUNDED_INPUTS = 1.0e-5


def _half_unit_last_digit(printed: str) -> float:
    exponent = Decimal(printed).as_tuple().exponent
    assert isinstance(exponent, int)
    return 0.5 * 10.0**exponent


def _assert_rounds_to(value: float, printed: str, name: str) -> None:
    tol = _half_unit_last_digit(printed) * (1.0 + 1.0e-9)  # 1e-9: float slack only
    assert abs(value - float(printed)) <= tol, f"{name}: {value!r} does not round to {printed}"


@pytest.mark.parametrize("name", sorted(TORO_TESTS))
def test_toro_star_values(name: str) -> None:
    left, right, published = TORO_TESTS[name]
    p_star, u_star = star_state(left, right, GAMMA)
    rho_sl, rho_sr = star_densities(left, right, GAMMA)
    computed = (p_star, u_star, rho_sl, rho_sr)
    labels = ("p*", "u*", "rho*_L", "rho*_R")
    for value, printed, label in zip(computed, published, labels, strict=True):
        if name == "test5_collision":
            assert value == pytest.approx(float(printed), rel=_REL_TOL_ROUNDED_INPUTS), label
        else:
            _assert_rounds_to(value, printed, f"{name} {label}")


def test_toro_test5_unrounded_inputs() -> None:
    """Test 5 = collision of the Test 3 right shock and the Test 4 left shock."""
    p3, u3 = star_state(*TORO_TESTS["test3_blast_left"][:2], GAMMA)
    _, rho3_r = star_densities(*TORO_TESTS["test3_blast_left"][:2], GAMMA)
    p4, u4 = star_state(*TORO_TESTS["test4_blast_right"][:2], GAMMA)
    rho4_l, _ = star_densities(*TORO_TESTS["test4_blast_right"][:2], GAMMA)
    left, right = (rho3_r, u3, p3), (rho4_l, u4, p4)
    # the table's Test 5 input data are these states rounded to 6 significant figures
    table_inputs = (*TORO_TESTS["test5_collision"][0], *TORO_TESTS["test5_collision"][1])
    for value, printed in zip((*left, *right), table_inputs, strict=True):
        assert float(f"{value:.6g}") == printed
    p_star, u_star = star_state(left, right, GAMMA)
    rho_sl, rho_sr = star_densities(left, right, GAMMA)
    published = TORO_TESTS["test5_collision"][2]
    for value, printed, label in zip(
        (p_star, u_star, rho_sl, rho_sr), published, ("p*", "u*", "rho*_L", "rho*_R"), strict=True
    ):
        _assert_rounds_to(value, printed, f"test5 (unrounded inputs) {label}")


def test_symmetric_123_problem_has_zero_star_velocity() -> None:
    _, u_star = star_state((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), GAMMA)
    assert abs(u_star) <= 1.0e-14


def test_identical_states_give_no_waves() -> None:
    w = (1.3, 0.7, 2.5)
    p_star, u_star = star_state(w, w, GAMMA)
    assert p_star == pytest.approx(w[2], rel=1.0e-14)
    assert u_star == pytest.approx(w[1], rel=1.0e-14)
    rho, u, p = sample(w, w, GAMMA, np.linspace(-5.0, 5.0, 101))
    np.testing.assert_allclose(rho, w[0], rtol=1.0e-13)
    np.testing.assert_allclose(u, w[1], rtol=1.0e-13)
    np.testing.assert_allclose(p, w[2], rtol=1.0e-13)


def test_vacuum_generation_raises() -> None:
    # (Delta u)_crit = 2 (a_L + a_R)/(gamma - 1) = 7.48 < u_R - u_L = 10
    with pytest.raises(ValueError, match="vacuum"):
        star_state((1.0, -5.0, 0.4), (1.0, 5.0, 0.4), GAMMA)


@pytest.mark.parametrize(
    "left, right, gamma",
    [((-1.0, 0.0, 1.0), SOD_R, GAMMA), (SOD_L, (0.125, 0.0, 0.0), GAMMA), (SOD_L, SOD_R, 1.0)],
)
def test_unphysical_input_raises(left, right, gamma) -> None:
    with pytest.raises(ValueError):
        star_state(left, right, gamma)


# ---------------------------------------------------------------------------
# Rankine-Hugoniot conditions
# ---------------------------------------------------------------------------
def _locate_jump(left, right, lo: float, hi: float) -> tuple[float, float]:
    """Bisect in xi for the density jump between lo (upstream-left) and hi."""
    rho_lo = sample(left, right, GAMMA, np.array([lo]))[0][0]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if sample(left, right, GAMMA, np.array([mid]))[0][0] == rho_lo:
            lo = mid
        else:
            hi = mid
    return lo, hi


def _flux(rho: float, u: float, p: float) -> np.ndarray:
    ene = p / (GAMMA - 1.0) + 0.5 * rho * u * u
    return np.array([rho * u, rho * u * u + p, u * (ene + p)])


def _conserved(rho: float, u: float, p: float) -> np.ndarray:
    return np.array([rho, rho * u, p / (GAMMA - 1.0) + 0.5 * rho * u * u])


@pytest.mark.parametrize(
    "name, side",
    [("test1_sod", "right"), ("test3_blast_left", "right"), ("test4_blast_right", "left")],
)
def test_rankine_hugoniot_across_shock(name: str, side: str) -> None:
    left, right, _ = TORO_TESTS[name]
    ws = wave_speeds(left, right, GAMMA)
    assert ws[f"{side}_is_shock"] == 1.0
    u_star = ws["contact"]
    # bracket the shock by wave-ordering only, then locate it from the sampled
    # solution itself (independent of the shock-speed formula)
    if side == "right":
        lo, hi = u_star + 1.0e-9 * (1.0 + abs(u_star)), ws["right_head"] + 10.0
    else:
        lo, hi = ws["left_head"] - 10.0, u_star - 1.0e-9 * (1.0 + abs(u_star))
    lo, hi = _locate_jump(left, right, lo, hi)
    s = 0.5 * (lo + hi)
    assert s == pytest.approx(ws[f"{side}_head"], rel=1.0e-14)
    wa = [float(v[0]) for v in sample(left, right, GAMMA, np.array([lo]))]
    wb = [float(v[0]) for v in sample(left, right, GAMMA, np.array([hi]))]
    assert wa[0] != wb[0]

    # shock frame: v = u - S; mass flux rho v and momentum flux rho v^2 + p continuous
    va, vb = wa[1] - s, wb[1] - s
    mass_a, mass_b = wa[0] * va, wb[0] * vb
    assert mass_a == pytest.approx(mass_b, rel=1.0e-10)
    assert abs(mass_a) > 0.0  # a genuine shock, not a contact
    mom_a, mom_b = wa[0] * va**2 + wa[2], wb[0] * vb**2 + wb[2]
    assert mom_a == pytest.approx(mom_b, rel=1.0e-10)
    # energy: total enthalpy h + v^2/2 continuous in the shock frame
    h_a = GAMMA / (GAMMA - 1.0) * wa[2] / wa[0] + 0.5 * va**2
    h_b = GAMMA / (GAMMA - 1.0) * wb[2] / wb[0] + 0.5 * vb**2
    assert h_a == pytest.approx(h_b, rel=1.0e-10)
    # lab frame, all components: F(U_a) - S U_a = F(U_b) - S U_b
    jump_f = _flux(*wa) - _flux(*wb)
    jump_u = _conserved(*wa) - _conserved(*wb)
    scale = np.abs(_flux(*wa)) + np.abs(_flux(*wb)) + abs(s) * (np.abs(_conserved(*wa)))
    np.testing.assert_array_less(np.abs(jump_f - s * jump_u), 1.0e-10 * scale)
    # entropy condition: the gas is compressed on crossing the shock
    upstream, downstream = (wb, wa) if side == "right" else (wa, wb)
    assert downstream[0] > upstream[0] and downstream[2] > upstream[2]


# ---------------------------------------------------------------------------
# rarefaction fans
# ---------------------------------------------------------------------------
FANS = [
    ("test1_sod", "left"),
    ("test2_123", "left"),
    ("test2_123", "right"),
    ("test3_blast_left", "left"),
    ("test4_blast_right", "right"),
    ("sonic_sod", "left"),
]
SONIC_SOD = ((1.0, 0.75, 1.0), (0.125, 0.0, 0.1))  # Toro's modified Sod, transonic fan


def _case(name: str):
    if name == "sonic_sod":
        return SONIC_SOD
    return TORO_TESTS[name][:2]


@pytest.mark.parametrize("name, side", FANS)
def test_rarefaction_fan_is_isentropic(name: str, side: str) -> None:
    left, right = _case(name)
    ws = wave_speeds(left, right, GAMMA)
    assert ws[f"{side}_is_shock"] == 0.0
    if side == "left":
        a, b, ref = ws["left_head"], ws["left_tail"], left
    else:
        a, b, ref = ws["right_tail"], ws["right_head"], right
    # interior of the fan plus the adjacent constant states on both sides
    xi = np.concatenate([np.linspace(a, b, 401)[1:-1], [a - 0.1 * (b - a), b + 0.1 * (b - a)]])
    rho, u, p = sample(left, right, GAMMA, xi)
    entropy = p / rho**GAMMA
    np.testing.assert_allclose(entropy, ref[2] / ref[0] ** GAMMA, rtol=1.0e-12, atol=0.0)
    # Riemann invariant carried through the fan, and the fan characteristic
    c = np.sqrt(GAMMA * p / rho)
    a_ref = np.sqrt(GAMMA * ref[2] / ref[0])
    sign = 1.0 if side == "left" else -1.0
    inv = u + sign * 2.0 * c / (GAMMA - 1.0)
    inv_ref = ref[1] + sign * 2.0 * a_ref / (GAMMA - 1.0)
    scale = abs(ref[1]) + 2.0 * a_ref / (GAMMA - 1.0)
    np.testing.assert_allclose(inv, inv_ref, rtol=0.0, atol=1.0e-12 * scale)
    inside = slice(0, 399)
    np.testing.assert_allclose(
        u[inside] - sign * c[inside], xi[inside], rtol=0.0, atol=1.0e-12 * scale
    )


@pytest.mark.parametrize("name, side", FANS)
def test_rarefaction_fan_is_continuous_at_edges(name: str, side: str) -> None:
    left, right = _case(name)
    ws = wave_speeds(left, right, GAMMA)
    for edge in (f"{side}_head", f"{side}_tail"):
        s = ws[edge]
        d = 1.0e-9 * (1.0 + abs(s))
        below = np.array(sample(left, right, GAMMA, np.array([s - d])))[:, 0]
        above = np.array(sample(left, right, GAMMA, np.array([s + d])))[:, 0]
        np.testing.assert_allclose(below, above, rtol=1.0e-7, atol=1.0e-7)


def test_sonic_point_inside_transonic_fan() -> None:
    left, right = SONIC_SOD
    ws = wave_speeds(left, right, GAMMA)
    assert ws["left_head"] < 0.0 < ws["left_tail"]
    rho, u, p = sample(left, right, GAMMA, np.array([0.0]))
    a = np.sqrt(GAMMA * p / rho)
    assert u[0] == pytest.approx(a[0], rel=1.0e-13)
    # closed form at xi = 0 (Toro sect. 4.5): u = 2/(gamma+1) (a_L + (gamma-1)/2 u_L)
    a_l = np.sqrt(GAMMA * left[2] / left[0])
    assert u[0] == pytest.approx(
        2.0 / (GAMMA + 1.0) * (a_l + 0.5 * (GAMMA - 1.0) * left[1]), rel=1.0e-14
    )


@pytest.mark.parametrize("name", [*sorted(TORO_TESTS), "sonic_sod"])
def test_mirror_symmetry(name: str) -> None:
    left, right = _case(name)
    mirrored_l = (right[0], -right[1], right[2])
    mirrored_r = (left[0], -left[1], left[2])
    rng = np.random.default_rng(12345)
    ws = wave_speeds(left, right, GAMMA)
    span = max(abs(ws["left_head"]), abs(ws["right_head"]))
    xi = rng.uniform(-1.2 * span, 1.2 * span, 2000)
    rho, u, p = sample(left, right, GAMMA, xi)
    rho_m, u_m, p_m = sample(mirrored_l, mirrored_r, GAMMA, -xi)
    np.testing.assert_allclose(rho_m, rho, rtol=1.0e-12)
    np.testing.assert_allclose(p_m, p, rtol=1.0e-12)
    np.testing.assert_allclose(-u_m, u, rtol=1.0e-12, atol=1.0e-12 * span)


def test_sample_keeps_shape() -> None:
    xi = np.linspace(-2.0, 2.0, 12).reshape(3, 4)
    rho, u, p = sample(SOD_L, SOD_R, GAMMA, xi)
    assert rho.shape == u.shape == p.shape == (3, 4)
    rho0 = sample(SOD_L, SOD_R, GAMMA, 0.0)[0]
    assert rho0.shape == ()


# ---------------------------------------------------------------------------
# cell averages
# ---------------------------------------------------------------------------
def _random_edges(a: float, b: float, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dx = rng.uniform(0.5, 1.5, n)
    return a + (b - a) * np.concatenate([[0.0], np.cumsum(dx) / np.sum(dx)])


# Tolerance for conservation of the cell averages.  cell_averages splits every
# cell at the wave positions, so each Gauss-Legendre sub-interval carries a
# smooth integrand: constant states are integrated exactly and the fan
# integrands (powers of a linear function of x) to round-off with 64 points.
# The remaining error sources are (i) p* to 1e-14 relative, (ii) round-off
# of the wave positions x0 + S t, ~1e-16 of the domain times the jumps, and
# (iii) summing ~400 cell contributions, ~400 * 1.1e-16 < 1e-13 relative to
# the scale below.  Hence 1e-12 is a safe bound; 1e-6, which a plain
# (unsplit) 64-point sub-sampling would need because a jump inside a cell
# costs O(jump * dx / n_sub), is far looser than necessary here.
_CONSERVATION_RTOL = 1.0e-12


@pytest.mark.parametrize("name", [*sorted(TORO_TESTS), "sonic_sod"])
def test_cell_averages_conserve_mass_momentum_energy(name: str) -> None:
    left, right = _case(name)
    x_a, x_b, x0 = -0.3, 1.1, 0.4137
    edges = _random_edges(x_a, x_b, 397, seed=7)
    ws = wave_speeds(left, right, GAMMA)
    # all waves stay inside: the fastest reaches 80 % of the way to the boundary
    t = 0.8 * min(x0 - x_a, x_b - x0) / max(abs(ws["left_head"]), abs(ws["right_head"]))
    rho, u, p = cell_averages(left, right, GAMMA, edges, x0, t)
    dx = np.diff(edges)
    q_num = np.array(
        [
            np.sum(rho * dx),
            np.sum(rho * u * dx),
            np.sum((p / (GAMMA - 1.0) + 0.5 * rho * u * u) * dx),
        ]
    )
    # integral form on the fixed domain: d/dt int U dx = F(U_L) - F(U_R), the
    # boundary states being undisturbed while no wave has reached the boundary
    u_l, u_r = _conserved(*left), _conserved(*right)
    f_l, f_r = _flux(*left), _flux(*right)
    q_exact = u_l * (x0 - x_a) + u_r * (x_b - x0) + t * (f_l - f_r)
    scale = np.abs(u_l) * (x0 - x_a) + np.abs(u_r) * (x_b - x0) + t * (np.abs(f_l) + np.abs(f_r))
    np.testing.assert_array_less(np.abs(q_num - q_exact), _CONSERVATION_RTOL * scale)


def test_cell_averages_sod_structure() -> None:
    """Cells in constant regions reproduce the states; a shock cell is a length-weighted mix."""
    left, right = SOD_L, SOD_R
    x0, t = 0.5, 0.2
    ws = wave_speeds(left, right, GAMMA)
    x_shock = x0 + ws["right_head"] * t
    h = 0.01
    edges = np.array([0.0, 0.05, 0.8, x_shock - 0.3 * h, x_shock + 0.7 * h, 0.95, 1.0])
    rho, u, p = cell_averages(left, right, GAMMA, edges, x0, t)
    p_star, u_star = star_state(left, right, GAMMA)
    _, rho_sr = star_densities(left, right, GAMMA)
    # undisturbed left (cell 0) and right (cells 4, 5) states, star-right state (cell 2)
    np.testing.assert_allclose([rho[0], u[0], p[0]], left, rtol=1.0e-14, atol=1.0e-15)
    np.testing.assert_allclose([rho[5], u[5], p[5]], right, rtol=1.0e-14, atol=1.0e-15)
    np.testing.assert_allclose([rho[4], u[4], p[4]], right, rtol=1.0e-14, atol=1.0e-15)
    np.testing.assert_allclose([rho[2], u[2], p[2]], [rho_sr, u_star, p_star], rtol=1.0e-14)
    # shock cell: 30 % star-right state, 70 % right state, in conserved variables
    w1, w2 = 0.3, 0.7
    q = w1 * _conserved(rho_sr, u_star, p_star) + w2 * _conserved(*right)
    rho_e = q[0]
    u_e = q[1] / q[0]
    p_e = (GAMMA - 1.0) * (q[2] - 0.5 * q[1] * u_e)
    np.testing.assert_allclose([rho[3], u[3], p[3]], [rho_e, u_e, p_e], rtol=1.0e-12)


@pytest.mark.parametrize("name", ["test1_sod", "test2_123", "sonic_sod"])
def test_cell_averages_quadrature_converged(name: str) -> None:
    """8- and 64-point Gauss-Legendre agree: the fan integrals are resolved to round-off."""
    left, right = _case(name)
    edges = _random_edges(0.0, 1.0, 50, seed=3)
    ws = wave_speeds(left, right, GAMMA)
    t = 0.4 / max(abs(ws["left_head"]), abs(ws["right_head"]))
    coarse = cell_averages(left, right, GAMMA, edges, 0.5, t, n_sub=8)
    fine = cell_averages(left, right, GAMMA, edges, 0.5, t, n_sub=64)
    for qc, qf in zip(coarse, fine, strict=True):
        np.testing.assert_allclose(qc, qf, rtol=1.0e-12, atol=1.0e-13)


def test_cell_averages_tend_to_point_values() -> None:
    left, right = SOD_L, SOD_R
    x0, t = 0.5, 0.2
    edges = np.linspace(0.0, 1.0, 20001)
    centres = 0.5 * (edges[:-1] + edges[1:])
    avg = cell_averages(left, right, GAMMA, edges, x0, t, n_sub=4)
    point = sample(left, right, GAMMA, (centres - x0) / t)
    ws = wave_speeds(left, right, GAMMA)
    x_waves = x0 + t * np.array([ws["left_head"], ws["left_tail"], ws["contact"], ws["right_head"]])
    away = np.min(np.abs(centres[:, None] - x_waves[None, :]), axis=1) > 1.0e-4
    # average vs centre value in the smooth fan differ by O(dx^2 q'') ~ 1e-9
    for qa, qp in zip(avg, point, strict=True):
        np.testing.assert_allclose(qa[away], qp[away], rtol=0.0, atol=1.0e-8 * np.max(np.abs(qp)))


def test_cell_averages_rejects_bad_input() -> None:
    edges = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError):
        cell_averages(SOD_L, SOD_R, GAMMA, edges, 0.5, 0.0)
    with pytest.raises(ValueError):
        cell_averages(SOD_L, SOD_R, GAMMA, edges[::-1], 0.5, 0.1)
