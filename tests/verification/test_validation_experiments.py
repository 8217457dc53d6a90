"""Single droplets against published experiments (the data in ``tests/data``, sources there).

Each droplet is advanced by the product's droplet model (``advance_droplets``: Schiller-Naumann
drag, Ranz-Marshall heating, Spalding evaporation, film properties of ``materials.film``) in a
fixed, quiescent gas: the experiments are single droplets in a large still chamber, so the
gas far from the droplet does not change. The evaporation constant ``K = -d(d^2)/dt`` is the
slope of a least-squares line through the quasi-steady part of the history, the same window
(``WINDOW`` of ``(d/d0)^2``) for the model and for the data.

Measured (``docs/validation.md``), model K against the data's K:

    Nomura et al. 1996, n-heptane, N2, 741 K, 0.1 MPa   0.230 vs 0.397 mm2/s   -42 %
    FDS set ("Kolaitis"), n-heptane, air, 367 K          0.0426 vs 0.0496 mm2/s -14 %
    FDS set ("Kolaitis"), n-decane, air, 367 K           0.0165 vs 0.0129 mm2/s +28 %

Only the n-heptane droplet at 367 K is inside the 20 % band the issue calls reasonable for a
quasi-steady model. The bands below are therefore not claims of validity: they bracket the
measured ratios (about +-0.1 around each) so that any change of the film properties or of
the models that moves the agreement fails here and must be reported again.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import DATA

from spraysolver.materials.air import AIR, R_UNIVERSAL, Carrier
from spraysolver.materials.fuels import FUELS
from spraysolver.spray.droplet import advance_droplets, resolve_models
from spraysolver.spray.models import droplet_parameters

WINDOW = (0.25, 0.75)
"""Range of (d/d0)^2 over which K is fitted: past the initial heating, before the data end
(Nomura); the FDS sets, sampled every 5 s, use ``WIDE`` (4 of the 6 n-heptane points)."""
WIDE = (0.04, 0.85)

NITROGEN = Carrier(
    molar_mass=28.0134e-3,
    cp=1040.0,
    mu_ref=1.663e-5,
    T_mu_ref=273.15,
    sutherland=107.0,
    diffusion_volume=18.5,
    k_ref=0.0242,
    T_k_ref=273.15,
    sutherland_k=150.0,
)
"""N2: Sutherland constants of White, Viscous Fluid Flow, Tables 1-2 and 1-3; Fuller diffusion
volume of Poling et al., Table 11-1; cp at 500 K."""

MODELS = resolve_models("schiller-naumann", "ranz-marshall", "spalding")


def load(name: str) -> np.ndarray:
    """The two numeric columns of a ``tests/data`` file (``#`` comments and a header line)."""
    lines = [line for line in (DATA / name).read_text().splitlines() if not line.startswith("#")]
    return np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


def evolve(fuel, carrier, d0, T0, T_g, p, dt):
    """``(t s, (d/d0)^2)`` of one droplet in still gas at ``T_g`` (K), ``p`` (Pa), to the end."""
    rho = p / (R_UNIVERSAL / carrier.molar_mass * T_g)
    gas = tuple(np.array([x]) for x in (rho, 0.0, 0.0, T_g, p, 0.0))
    u, v, d, T = (np.array([x]) for x in (0.0, 0.0, d0, T0))
    exchange = np.zeros((5, 1))
    times, sizes = [0.0], [1.0]
    while d[0] > 0.0:
        advance_droplets(
            (u, v, d, T), np.ones(1), gas, dt, fuel.params, carrier.params, MODELS,
            droplet_parameters({}), exchange,
        )
        times.append(times[-1] + dt)
        sizes.append((d[0] / d0) ** 2)
    return np.array(times), np.array(sizes)


def slope(t: np.ndarray, y: np.ndarray, window=WINDOW) -> float:
    """-d(y)/dt of the least-squares line through the points with ``y`` in ``window``."""
    sel = (y > window[0]) & (y < window[1])
    assert sel.sum() >= 4  # enough points for a line
    return -np.polyfit(t[sel], y[sel], 1)[0]


def test_nomura_n_heptane_741K_0p1MPa():
    """Nomura et al. (1996), microgravity, d0 = 0.70 mm, T0 = 298 K. The data are given as
    (d/d0)^2 against t/d0^2 (s mm-2): the slope is K in mm2 s-1. The model is 42 % slow:
    with film properties from mixture rules the heat-limited rate is about half the old
    ``mu_air cp_film / 0.71`` conductivity's (which happened to land within 9 % of these
    data). What the quasi-steady model leaves out here (heat conducted along the suspending
    fibre, transient heating of the gas around the droplet) would make the droplet evaporate
    faster, in the direction of the data; it is not modelled, nor tuned for."""
    data = load("nomura1996_n-heptane_741K_0.1MPa.csv")
    d0 = 0.70e-3
    t, y = evolve(FUELS["n-heptane"], NITROGEN, d0, 298.0, 741.0, 1.0e5, dt=1e-3)
    K_model = slope(t / (d0 * 1e3) ** 2, y)
    K_data = slope(data[:, 0], data[:, 1])
    assert K_data == pytest.approx(0.397, abs=2e-3)  # the data as read
    ratio = K_model / K_data
    assert 0.48 < ratio < 0.68, (K_model, K_data)  # measured 0.58


@pytest.mark.parametrize(
    ("fuel", "name", "d0", "T0", "band"),
    [
        ("n-heptane", "fds_kolaitis_n-heptane_367K.csv", 1.159e-3, 322.15, (0.76, 0.96)),
        ("n-decane", "fds_kolaitis_n-decane_367K.csv", 1.137e-3, 346.95, (1.18, 1.38)),
    ],
)
def test_fds_set_droplets_in_still_air_at_367K(fuel, name, d0, T0, band):
    """The FDS validation set's suspended droplets in still air at 94 C, 0.1 MPa: d^2 (mm2)
    against t (s). Measured ratios 0.86 (n-heptane, inside 20 %) and 1.28 (n-decane, 28 %
    fast: outside 20 %). Natural convection around a suspended droplet in normal gravity
    (not modelled) would add to the rate, so the n-decane excess is not explained by it."""
    data = load(name)
    t, y = evolve(FUELS[fuel], AIR, d0, T0, 367.15, 101325.0, dt=0.02)
    K_model = slope(t, y, WIDE) * (d0 * 1e3) ** 2  # mm2 s-1
    K_data = slope(data[:, 0], data[:, 1] / data[0, 1], WIDE) * data[0, 1]
    ratio = K_model / K_data
    assert band[0] < ratio < band[1], (K_model, K_data)


def test_the_time_step_is_converged():
    """The figures above do not depend on the step: halving it moves K by < 0.1 %."""
    d0 = 0.70e-3
    K = [
        slope(*evolve(FUELS["n-heptane"], NITROGEN, d0, 298.0, 741.0, 1.0e5, dt=dt))
        for dt in (1e-3, 5e-4)
    ]
    assert K[0] == pytest.approx(K[1], rel=1e-3)
