"""Two-way relaxation of a uniform cloud in a periodic box against the exact solutions.

Momentum (``cases/relaxation-box``, Stokes drag only): the slip ``w = u_g - u_l`` of the
two-ODE system ``m_l du_l/dt = m_l (u_g - u_l)/tau_p = -m_g du_g/dt`` decays as
``exp(-lambda t)``, ``lambda = (1/tau_p)(1 + m_l/m_g)``, ``tau_p = rho_l d^2 / (18 mu)``.

Heat (heat transfer only, droplets at the gas velocity so Nu = 2): with constant properties
``m_l cp_l dT_l/dt = m_l (T_g - T_l)/tau_T = -m_g cv dT_g/dt``, ``tau_T = rho_l cp_l d^2 /
(6 k Nu)``, the difference decays at ``(1/tau_T)(1 + m_l cp_l / (m_g cv))``. The liquid is a
custom fuel whose properties make this exact: constant density and ``cp_l``, and a latent
heat linear in T with Kirchhoff's ``dL/dT = cp_v - cp_l`` (Watson exponent 1), so the liquid
enthalpy ``h_l = cp_v T - L(T)`` of the energy bookkeeping has ``dh_l/dT = cp_l``.

The lattice sampling puts the same number of parcels in every cell, so the gas stays
uniform and the box is exactly the two-ODE system. The observed order under dt halving
checks that the Strang-split coupled step is second order; ``lie`` is first order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import case_from_dict, shipped_case

from spraysolver.materials.fuels import FUELS, liquid_density
from spraysolver.simulation import Simulation

D = 30e-6  # droplet diameter of both boxes (m)


def sutherland(T: float) -> float:
    """Air viscosity (Pa s), Sutherland's law (White, Viscous Fluid Flow, Table 1-2)."""
    return 1.716e-5 * (T / 273.15) ** 1.5 * (273.15 + 110.4) / (T + 110.4)


def max_error(sim: Simulation, rate: float, slip, w0: float, outputs: int = 10) -> float:
    """Largest |w(t)/w0 - exp(-rate t)| over ``outputs`` equal intervals of the run."""
    end = sim.case.time.end
    errors = []
    for k in range(1, outputs + 1):
        sim.advance_to(end * k / outputs)
        errors.append(abs(slip(sim) / w0 - math.exp(-rate * sim.time)))
    return max(errors)


def momentum_error(dt: float, splitting: str) -> float:
    case = shipped_case("relaxation-box", f"time.dt={dt}", f'coupling.splitting="{splitting}"')
    sim = Simulation(case)
    s = sim.series()
    rho_l = liquid_density.py_func(300.0, FUELS["n-decane"].params)
    tau = rho_l * D * D / (18.0 * sutherland(300.0))
    rate = (1.0 + s["liquid_mass"] / s["gas_mass"]) / tau

    def slip(sim):
        u_g = sim.gas.interior(sim.gas.update_primitives())[1]
        assert np.ptp(u_g) == 0.0  # the gas stays uniform
        return u_g.mean() - sim.spray.parcels.u.mean()

    return max_error(sim, rate, slip, 10.0)


def test_momentum_relaxation_matches_the_exact_rate_at_second_order():
    errors = [momentum_error(dt, "strang") for dt in (1e-4, 5e-5)]
    # dt = tau_eff / 10: the exponential integrator's O((lambda dt)^2) error is ~1e-3 of w0;
    # the gas heating by drag work (< 0.1 K) changes mu by < 1e-4 relative
    assert errors[0] < 2e-3
    assert math.log2(errors[0] / errors[1]) > 1.8


def test_lie_splitting_is_first_order_on_the_same_box():
    errors = [momentum_error(dt, "lie") for dt in (1e-4, 5e-5)]
    order = math.log2(errors[0] / errors[1])
    assert 0.8 < order < 1.2
    assert errors[0] > 5 * momentum_error(1e-4, "strang")


# a liquid with constant properties and dh_l/dT = cp_l (module docstring)
CP_V, CP_L, L_REF, T_REF, T_CRIT = 2000.0, 2800.0, 2.4e5, 300.0, 600.0
CONSISTENT_FUEL = {
    "name": "consistent", "molar_mass": 0.142, "T_boil": 450.0, "T_crit": T_CRIT,
    "latent_heat": L_REF, "T_latent_ref": T_REF, "density": [700.0], "cp_liquid": [CP_L],
    "cp_vapour": CP_V, "diffusion_volume": 208.0, "watson_exponent": 1.0,
    "vapour_viscosity": [1e-5], "vapour_conductivity": [0.02],  # unused: no vapour in the film
}  # fmt: skip
assert math.isclose(-L_REF / (T_CRIT - T_REF), CP_V - CP_L)  # dL/dT = cp_v - cp_l


def thermal_box(dt: float) -> dict:
    return {
        "mesh": {"dim": 1, "nx": 8, "x": [0.0, 8.0]},  # dx = 1 m: acoustic CFL < 0.05
        "time": {"end": 5e-3, "dt": dt},
        "initial": {"type": "uniform", "rho": 1.0, "u": 5.0, "T": 310.0},
        "spray": {
            "fuel": "custom", "custom_fuel": CONSISTENT_FUEL,
            "drag": "none", "heat": "ranz-marshall", "evaporation": "none",
            "cloud": [{"loading": 0.5, "size": {"type": "monodisperse", "d": D}, "u": 5.0,
                       "T": 300.0}],
        },
        "parcels": {"rule": "fixed-total", "n_ref": 64, "sampling": "lattice"},
    }  # fmt: skip


def thermal_error(dt: float) -> float:
    sim = Simulation(case_from_dict(thermal_box(dt)))
    s = sim.series()
    mix = sim.mixture
    # film at T_l + (T_g - T_l)/3 ~ 303 K throughout (T_g - T_l <= 10 K), pure air (no
    # evaporation): k by Sutherland's law for air's conductivity (White, Table 1-3) changes
    # by < 0.5 % over the run, which bounds the departure from a constant rate
    T_f = 303.3
    k = 0.0241 * (T_f / 273.15) ** 1.5 * (273.15 + 194.0) / (T_f + 194.0)
    tau = 700.0 * CP_L * D * D / (6.0 * k * 2.0)
    rate = (1.0 + s["liquid_mass"] * CP_L / (s["gas_mass"] * mix.cv_c)) / tau

    def slip(sim):
        W = sim.gas.interior(sim.gas.update_primitives())
        T_g = W[3] / (W[0] * mix.R_c)
        return T_g.mean() - sim.spray.parcels.T.mean()

    return max_error(sim, rate, slip, 10.0)


def test_thermal_relaxation_matches_the_exact_rate():
    errors = [thermal_error(dt) for dt in (1e-4, 5e-5)]
    # dt = tau_eff / 13: ~6e-4 of the 10 K difference (measured); the film's property drift
    # (< 0.5 %, above) is a smooth change of the rate that the errors of both steps share
    # to first order, so the difference still shows the integrator's second order
    assert errors[0] < 2e-3
    assert math.log2(errors[0] / errors[1]) > 1.7


@pytest.mark.parametrize("splitting", ["strang", "lie"])
def test_relaxation_ends_at_the_common_velocity(splitting):
    case = shipped_case("relaxation-box", "time.end=0.03", f'coupling.splitting="{splitting}"')
    sim = Simulation(case)
    s = sim.series()
    common = s["momentum_x"] / s["total_mass"]  # (m_g u_g + m_l u_l) / (m_g + m_l)
    sim.advance_to(case.time.end)
    u_g = sim.gas.interior(sim.gas.update_primitives())[1].mean()
    # 28 e-folds: the slip is gone, and momentum is conserved to round-off
    assert u_g == pytest.approx(common, rel=1e-12)
    assert sim.spray.parcels.u.mean() == pytest.approx(common, rel=1e-12)
