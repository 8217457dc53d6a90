"""The ``sinusoid`` initial state of the case schema sets up the laminar checks of
``docs/validation.md`` from a case file alone: the shipped cases ``cases/shear-wave-2d``,
``cases/vapour-diffusion-1d`` and ``cases/heat-conduction-1d`` are run through the CLI and
their ``fields.nc`` read, as a user would, and the Fourier amplitude of the mode ``k`` at
the end is compared with the exact decay of the linearised equations at the base state:

* shear wave ``v = v0 + A sin(kx)`` (2D strip): ``exp(-nu k^2 t)``, ``nu = mu / rho``;
* vapour diffusion ``Y = Y0 + A sin(kx)`` at uniform T and p: ``exp(-D k^2 t)``;
* heat conduction ``T = T0 + A sin(kx)`` at uniform p: the entropy mode,
  ``exp(-kappa k^2 t / (rho cp))`` to within the sound it excites (below).

The mixture properties at the base state come from the product's film model, like
``tests/verification/test_transport.py`` (which tests the same physics through the Python
API on three meshes; the properties themselves are tested in ``tests/unit/test_fuels.py``).
"""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from spraysolver.gas.thermo import Mixture
from spraysolver.materials.air import Carrier
from spraysolver.materials.film import film_properties
from spraysolver.materials.fuels import FUELS

FUEL = FUELS["n-heptane"]  # the vapour of a case without a spray
MIX = Mixture.from_species(0.0289647, 1004.5, FUEL.molar_mass, FUEL.cp_vapour)
CARRIER = Carrier.from_gas_constant(MIX.R_c, MIX.cv_c)
L = 1e-4  # m: a 0.1 mm box, so that diffusion acts within about a thousand acoustic steps
K = 2.0 * math.pi / L
T0, P0, NX = 300.0, 1e5, 32


def run_case(tmp_path: Path, name: str) -> tuple[dict, xr.Dataset]:
    """Run the shipped case ``name``; its table and its fields."""
    from helpers import CASES

    case = tomllib.loads((CASES / name / "case.toml").read_text(encoding="utf-8"))
    assert case["mesh"]["nx"] == NX and case["mesh"]["x"] == [0.0, L]
    out = tmp_path / "out"
    command = [sys.executable, "-m", "spraysolver", "run", str(CASES / name)]
    done = subprocess.run([*command, "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with xr.open_dataset(out / "fields.nc") as ds:
        return case, ds.load()


def check_base(case: dict, rho0: float, end: float) -> None:
    """The shipped case is the base state and the 0.2 decay times the test's physics says:
    its literals were written from these formulas (to the 17 digits of a double)."""
    assert case["initial"]["rho"] == pytest.approx(rho0, rel=1e-15)
    assert case["time"]["end"] == pytest.approx(end, rel=1e-15)


def amplitude(values: np.ndarray, x: np.ndarray) -> float:
    """The amplitude of ``sin(kx)`` in cell averages, divided by the cell average of
    ``sin`` itself (``sinc(k dx / 2)``), so that the initial state measures exactly 1 x its
    amplitude (the discrete sines and cosines of a uniform mesh are orthogonal)."""
    damping = np.sinc(K * (L / NX) / (2 * np.pi))
    return 2.0 * float(np.mean(values * np.sin(K * x))) / damping


# relative error of the amplitude at 32 cells after 0.2 decay times: the scheme's, about
# 5e-4 (the table of docs/validation.md), and the quadratic terms of the finite amplitude,
# which feed the modes 0 and 2k and reach the mode k only at third order. 2e-3 is four
# times the scheme's error; a rate 1 % off moves the amplitude by 2e-3 (1 % of 0.2).
TOLERANCE = 2e-3


def test_a_shear_wave_case_decays_like_exp_minus_nu_k2_t(tmp_path):
    rho0 = P0 / (MIX.R_c * T0)
    nu = film_properties(T0, 0.0, FUEL.params, CARRIER.params)[0] / rho0
    end = 0.2 / (nu * K * K)
    case, ds = run_case(tmp_path, "shear-wave-2d")
    check_base(case, rho0, end)
    x = ds.x.values
    v = ds.v.values[:, 0, :] - 3.0
    assert amplitude(v[0], x) == pytest.approx(1.0, rel=1e-12)  # exact cell averages
    assert float(ds.time[-1]) == end
    assert amplitude(v[-1], x) == pytest.approx(math.exp(-nu * K * K * end), rel=TOLERANCE)
    assert np.ptp(ds.v.values[-1], axis=0).max() < 1e-12  # nothing varies along y


def test_a_vapour_diffusion_case_decays_like_exp_minus_d_k2_t(tmp_path):
    Y0, eps = 0.2, 1e-3
    rho0 = P0 / (MIX.gas_constant(Y0) * T0)
    D = film_properties(T0, Y0, FUEL.params, CARRIER.params)[4] / rho0
    end = 0.2 / (D * K * K)
    case, ds = run_case(tmp_path, "vapour-diffusion-1d")
    check_base(case, rho0, end)
    assert case["initial"]["amplitude"] == eps and case["initial"]["Y_vapor"] == Y0
    x = ds.x.values
    Y = ds.Y_vapor.values - Y0
    assert amplitude(Y[0], x) / eps == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(ds.p.values[0], P0, rtol=1e-12)  # at uniform pressure
    assert amplitude(Y[-1], x) / eps == pytest.approx(math.exp(-D * K * K * end), rel=TOLERANCE)


def test_a_conduction_case_decays_at_the_isobaric_rate(tmp_path):
    """A temperature sine at uniform pressure is the entropy mode up to the sound it
    excites: relative amplitude ``kappa k / (rho cp c)``, 4e-3 here, which the projection
    of T sees (a pressure wave carries T'/T = (gamma-1)/gamma p'/p); the entropy mode
    decays at ``kappa k^2 / (rho cp)`` to within the square of that. Tolerance 1e-2: above
    both, and 20 times below a decay at the isochoric rate (cv for cp: 40 % faster)."""
    eps = 0.3  # K, 1e-3 of T0
    rho0 = P0 / (MIX.R_c * T0)
    kappa = film_properties(T0, 0.0, FUEL.params, CARRIER.params)[1]
    cp = MIX.cv_c + MIX.R_c
    rate = kappa * K * K / (rho0 * cp)
    end = 0.2 / rate
    case, ds = run_case(tmp_path, "heat-conduction-1d")
    check_base(case, rho0, end)
    assert case["initial"]["amplitude"] == eps
    x = ds.x.values
    T = ds.T.values - T0
    assert amplitude(T[0], x) / eps == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(ds.p.values[0], P0, rtol=1e-12)
    assert amplitude(T[-1], x) / eps == pytest.approx(math.exp(-rate * end), rel=1e-2)


@pytest.mark.parametrize(
    "initial, key",
    [
        ({"variable": "v", "wavenumber": [1]}, "initial.variable"),
        ({"variable": "u", "wavenumber": [0]}, "initial.wavenumber"),
        ({"variable": "T", "amplitude": 300.0}, "initial.amplitude"),
        ({"variable": "Y_vapor", "amplitude": 0.5}, "initial.amplitude"),
    ],
)
def test_an_impossible_sinusoid_is_refused_naming_the_key(tmp_path, initial, key):
    from helpers import case_from_dict

    from spraysolver.case.errors import ConfigError

    table = {"type": "sinusoid", "rho": 1.2, "T": T0, "amplitude": 1.0, "wavenumber": [1]}
    raw = {
        "mesh": {"dim": 1, "nx": 8, "x": [0.0, 1.0]},
        "time": {"end": 1e-3},
        "initial": {**table, **initial},
        "boundary": {"x_low": "periodic", "x_high": "periodic"},
    }
    with pytest.raises(ConfigError) as err:
        case_from_dict(raw)
    assert key in str(err.value)
