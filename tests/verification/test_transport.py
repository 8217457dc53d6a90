"""Laminar gas transport (``gas.transport = "laminar"``) against exact solutions.

Each exact-solution test runs a small-amplitude sinusoid of wavenumber ``k`` in a periodic
1D box of 0.1 mm (so that diffusion acts within a few hundred acoustic steps) on three
meshes and measures the Fourier amplitude of the mode ``k`` (a projection, which removes the
quadratic terms of the finite amplitude: they feed the modes 0 and 2k). The exact
amplitudes come from the linearised equations with the product's mixture properties at the
base state (the properties themselves are tested in ``tests/unit/test_fuels.py``):

* shear wave ``v = A sin(kx)``: ``A exp(-nu k^2 t)``, ``nu = mu/rho`` (decoupled exactly);
* vapour diffusion ``Y = Y0 + eps sin(kx)`` at uniform T, p: ``eps exp(-D k^2 t)``,
  ``D = rho D / rho`` (decoupled at first order: ``u = O(eps)`` advects ``O(eps)``);
* heat conduction ``T = T0 (1 + eps sin(kx))``: conduction expands the gas, so the
  temperature couples to the velocity and pressure; the exact solution is the decaying
  eigenmode of the linearised Navier-Stokes-Fourier system for ``(rho, u, T)``
  (``entropy_mode``), ``exp(lambda t)``.

The step is the laminar ``cfl / (acoustic + diffusive rate)`` at CFL 0.5, so dt ~ dx: the
scheme's second order in space and time both show.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import case_from_dict

from spraysolver.gas.boundaries import BoundaryCondition
from spraysolver.gas.solver import Gas
from spraysolver.gas.thermo import Mixture, primitive_to_conservative
from spraysolver.grid import Grid
from spraysolver.materials.air import Carrier
from spraysolver.materials.film import film_properties
from spraysolver.materials.fuels import FUELS

FUEL = FUELS["n-heptane"]
MIX = Mixture.from_species(0.0289647, 1004.5, FUEL.molar_mass, FUEL.cp_vapour)
CARRIER = Carrier.from_gas_constant(MIX.R_c, MIX.cv_c)
L = 1e-4  # m
K = 2.0 * math.pi / L
T0, P0 = 300.0, 1e5
SIDES = ("x_low", "x_high", "y_low", "y_high")
MESHES = (16, 32, 64)


def laminar_gas(nx: int, ny: int = 1, y_boundary: str = "periodic", length: float = L) -> Gas:
    dim = 1 if ny == 1 else 2
    grid = Grid(dim, nx, ny, 0.0, length, 0.0, length * ny / nx if dim == 2 else 1.0)
    bcs = {s: BoundaryCondition(y_boundary if s[0] == "y" else "periodic") for s in SIDES}
    return Gas(grid, MIX, bcs, transport="laminar", fuel=FUEL.params, carrier=CARRIER.params)


def set_state(gas: Gas, W: np.ndarray) -> None:
    """Interior primitives ``W`` (5, ny, nx) into ``gas.U``."""
    U = np.empty_like(W)
    primitive_to_conservative(W, U, gas.thermo)
    gas.interior(gas.U)[...] = U


def advance(gas: Gas, end: float, cfl: float = 0.5) -> int:
    """Advance to ``end`` with the constant step ``end / n`` just below the laminar limit."""
    rate = gas.max_signal_rate() + gas.max_diffusive_rate()
    n = math.ceil(end * rate / cfl)
    for _ in range(n):
        gas.advance(end / n)
    return n


def projection(values: np.ndarray, x: np.ndarray) -> complex:
    """Amplitudes of ``sin(kx)`` (real part) and ``cos(kx)`` (imaginary part)."""
    return complex(2.0 * np.mean(values * np.sin(K * x)), 2.0 * np.mean(values * np.cos(K * x)))


def observed_orders(errors: list[float]) -> np.ndarray:
    return np.log2(np.array(errors[:-1]) / np.array(errors[1:]))


def uniform(nx: int, rho, u=0.0, v=0.0, p=P0, Y=0.0) -> np.ndarray:
    return np.array([np.broadcast_to(q, (nx,)) for q in (rho, u, v, p, Y)], float)[:, None, :]


def shear_error(nx: int) -> float:
    gas = laminar_gas(nx)
    x = gas.grid.x_centres
    rho0 = P0 / (MIX.R_c * T0)
    set_state(gas, uniform(nx, rho0, v=np.sin(K * x)))
    nu = film_properties(T0, 0.0, FUEL.params, CARRIER.params)[0] / rho0
    end = 0.2 / (nu * K * K)
    advance(gas, end)
    v = gas.interior(gas.update_primitives())[2, 0]
    return abs(projection(v, x) - math.exp(-nu * K * K * end))


def test_shear_wave_decays_at_nu_k2_at_second_order():
    errors = [shear_error(nx) for nx in MESHES]
    orders = observed_orders(errors)
    # 16 cells: 2e-3 of the amplitude (the central second difference's (k dx)^2/12)
    assert errors[0] < 5e-3 and np.all(orders >= 1.9), (errors, orders)


def diffusion_error(nx: int) -> float:
    gas = laminar_gas(nx)
    x = gas.grid.x_centres
    Y0, eps = 0.2, 1e-3
    Y = Y0 + eps * np.sin(K * x)
    set_state(gas, uniform(nx, P0 / (MIX.gas_constant(Y) * T0), Y=Y))
    rho0 = P0 / (MIX.gas_constant(Y0) * T0)
    D = film_properties(T0, Y0, FUEL.params, CARRIER.params)[4] / rho0
    end = 0.2 / (D * K * K)
    advance(gas, end)
    Y_end = gas.interior(gas.update_primitives())[4, 0]
    return abs(projection(Y_end - Y0, x) / eps - math.exp(-D * K * K * end))


def test_vapour_diffusion_decays_at_D_k2_at_second_order():
    errors = [diffusion_error(nx) for nx in MESHES]
    orders = observed_orders(errors)
    assert errors[0] < 5e-3 and np.all(orders >= 1.9), (errors, orders)


def entropy_mode(k: float) -> tuple[complex, np.ndarray]:
    """``(lambda, (rho, u, T))``: the decaying (non-oscillating) eigenmode of the linearised
    Navier-Stokes-Fourier system for the Fourier mode exp(ikx),

        rho_t = -i k rho0 u
        u_t   = -i k R (T0 rho + rho0 T) / rho0 - (4/3) nu k^2 u
        T_t   = -i k p0 / (rho0 cv) u - kappa / (rho0 cv) k^2 T

    (from rho (cv T_t + u T_x) = -p u_x + (kappa T_x)_x and p = rho R T), scaled to
    T-hat = T0. Conduction expands the gas, so the mode carries a small velocity and
    pressure; starting on it excites no sound, whose numerical damping over hundreds of
    acoustic periods would otherwise dominate the error. ``lambda`` tends to the isobaric
    rate ``-kappa k^2 / (rho0 cp)`` for ``kappa k / (rho0 cp c) -> 0``."""
    rho0 = P0 / (MIX.R_c * T0)
    mu, kappa = film_properties(T0, 0.0, FUEL.params, CARRIER.params)[:2]
    cv, R = MIX.cv_c, MIX.R_c
    M = np.array(
        [
            [0.0, -1j * k * rho0, 0.0],
            [-1j * k * R * T0 / rho0, -(4.0 / 3.0) * mu / rho0 * k * k, -1j * k * R],
            [0.0, -1j * k * P0 / (rho0 * cv), -kappa / (rho0 * cv) * k * k],
        ]
    )
    values, vectors = np.linalg.eig(M)
    m = int(np.argmin(np.abs(values.imag)))
    return values[m], vectors[:, m] * (T0 / vectors[2, m])


def conduction_error(nx: int) -> float:
    gas = laminar_gas(nx)
    x = gas.grid.x_centres
    eps = 1e-3
    rate, (rho_hat, u_hat, T_hat) = entropy_mode(K)
    rho0 = P0 / (MIX.R_c * T0)
    wave = np.exp(1j * K * x)
    rho = rho0 + eps * (rho_hat * wave).imag
    T = T0 + eps * (T_hat * wave).imag
    set_state(gas, uniform(nx, rho, u=eps * (u_hat * wave).imag, p=rho * MIX.R_c * T))
    end = 0.2 / abs(rate.real)  # 0.2 decay times
    advance(gas, end)
    W = gas.interior(gas.update_primitives())
    T_end = W[3, 0] / (W[0, 0] * MIX.R_c)
    exact = T_hat * np.exp(rate * end) / T0
    # the field is Im(T-hat e^{ikx}) = Re(T-hat) sin + Im(T-hat) cos
    return abs(projection(T_end - T0, x) / (eps * T0) - complex(exact.real, exact.imag))


def test_heat_conduction_matches_the_linearised_solution_at_second_order():
    errors = [conduction_error(nx) for nx in MESHES]
    orders = observed_orders(errors)
    assert errors[0] < 5e-3 and np.all(orders >= 1.9), (errors, orders)


# ------------------------------------------------------------------ conservation, 1D = 2D


def wavy_state(gas: Gas) -> np.ndarray:
    """Every primitive varies smoothly in x and y (amplitudes of tens of per cent)."""
    g = gas.grid
    X, Y = np.meshgrid(K * g.x_centres, K * g.y_centres * (g.nx / g.ny if g.dim == 2 else 0))
    T = 320.0 * (1.0 + 0.2 * np.sin(X) * np.cos(Y))
    Yv = 0.3 + 0.2 * np.sin(X + 0.5) * np.cos(Y)
    p = P0 * (1.0 + 0.05 * np.cos(X + Y))
    rho = p / (MIX.gas_constant(Yv) * T)
    return np.array([rho, 30.0 * np.sin(Y) + 10.0, -20.0 * np.cos(X), p, Yv])


@pytest.mark.parametrize("boundary", ["periodic", "wall"])
def test_laminar_box_conserves_to_round_off(boundary):
    """2D box of 0.1 mm (diffusion acts as strongly as convection), 100 steps: mass, energy,
    vapour (and momentum when periodic) change by round-off only. Each face flux, diffusive
    part included, is added to one cell and subtracted from the other; at a slip wall the
    mirrored ghosts make the diffusive mass, vapour and energy fluxes vanish."""
    gas = laminar_gas(24, 16, boundary)
    set_state(gas, wavy_state(gas))
    before = gas.totals()
    scale = gas.interior(np.abs(gas.U)).sum(axis=(1, 2)) * gas.grid.cell_volume
    end = 100 * 0.5 / (gas.max_signal_rate() + gas.max_diffusive_rate())
    advance(gas, end)
    change = np.abs(gas.totals() - before) / scale
    W = gas.interior(gas.update_primitives())
    assert np.ptp(W[3]) > 1e3  # the state did move
    kept = [0, 1, 2, 3, 4] if boundary == "periodic" else [0, 3, 4]
    assert change[kept].max() < 1e-12, change  # ~1e-15 per step, random-walk summed


@pytest.mark.parametrize("y_boundary", ["periodic", "wall", "outflow"])
def test_1d_laminar_run_as_a_2d_strip_is_bit_identical(y_boundary):
    """The tangential derivatives of a state uniform across are exact zeros, and the y-face
    fluxes (now with their viscous normal stress) cancel exactly in each cell."""
    one = laminar_gas(32)
    two = laminar_gas(32, 4, y_boundary)
    W = wavy_state(one)
    if y_boundary == "wall":
        W[2] = 0.0  # a slip wall across needs v = 0 for the strip to be a 1D problem
    set_state(one, W)
    set_state(two, np.repeat(W, 4, axis=1))
    dt = 0.5 / (two.max_signal_rate() + two.max_diffusive_rate())
    for _ in range(60):
        one.advance(dt)
        two.advance(dt)
    U1, U2 = one.interior(one.U), two.interior(two.U)
    assert np.ptp(U1[4]) > 0.01  # it moved
    for row in range(4):
        np.testing.assert_array_equal(U2[:, row], U1[:, 0])


# ------------------------------------------------------------------ the time-step limit


def test_diffusive_limit_is_needed_and_suffices():
    """A 1D box of 1 um (16 cells; a numerical test, not a continuum gas): the diffusive
    rate exceeds the acoustic one. At the
    laminar step (CFL 0.9 of acoustic + diffusive) the shear wave decays smoothly; at twice
    the diffusive limit alone the explicit scheme is unstable and the amplitude grows."""
    nx = 16

    def amplitude_after(dt_factor: float, steps: int = 200) -> float:
        gas = laminar_gas(nx, length=1e-6)
        x = gas.grid.x_centres
        k = 2.0 * math.pi / 1e-6
        # an odd-even mode as well: the one explicit diffusion makes unstable first
        v = np.sin(k * x) + 1e-3 * (-1.0) ** np.arange(nx)
        set_state(gas, uniform(nx, P0 / (MIX.R_c * T0), v=v))
        acoustic, diffusive = gas.max_signal_rate(), gas.max_diffusive_rate()
        assert diffusive > 2.0 * acoustic
        dt = dt_factor / (acoustic + diffusive) if dt_factor < 1 else dt_factor / diffusive
        for _ in range(steps):
            gas.advance(dt)
        W = gas.interior(gas.update_primitives())
        return float(np.max(np.abs(W[2]))) if np.all(np.isfinite(W)) else math.inf

    assert amplitude_after(0.9) < 1.0
    assert amplitude_after(2.0) > 10.0


def test_run_json_records_the_diffusive_limit(tmp_path):
    """Through the CLI: a laminar run whose step is set by diffusion says so in run.json,
    and an inviscid run of the same case never reports it."""
    case = {
        "mesh": {"dim": 1, "nx": 32, "x": [0.0, 1e-6]},  # diffusion-limited: dx = 31 nm
        "time": {"end": 4e-9, "cfl": 0.5},
        "gas": {"transport": "laminar"},
        "initial": {"type": "density-wave", "rho": 1.16, "u": 1.0, "p": 1e5,
                    "amplitude": 0.1, "wavenumber": [1]},
        "boundary": {"x_low": "periodic", "x_high": "periodic"},
        "output": {"interval": 2e-9},
    }  # fmt: skip
    case_from_dict(case)  # valid
    import tomli_w

    limits = {}
    for transport in ("laminar", "inviscid"):
        d = tmp_path / transport
        d.mkdir()
        (d / "case.toml").write_text(tomli_w.dumps({**case, "gas": {"transport": transport}}))
        subprocess.run(
            [sys.executable, "-m", "spraysolver", "run", str(d), "--quiet"], check=True
        )
        limits[transport] = json.loads((d / "output" / "run.json").read_text())["dt_limits"]
    assert limits["laminar"].get("diffusive", 0) > 0, limits
    assert "diffusive" not in limits["inviscid"], limits
