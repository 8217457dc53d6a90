"""The model registries: numba-free to read, one set of codes, flags that match the kernels."""

from __future__ import annotations

import subprocess
import sys

import pytest

from spraysolver.coupling.models import DEPOSITION, INTERPOLATION, SPLITTING
from spraysolver.gas.models import (
    BOUNDARY,
    FLUX,
    GAS_SIDES,
    INTEGRATOR,
    PARCEL_SIDES,
    RECONSTRUCTION,
    TRANSPORT,
)
from spraysolver.registry import Registry
from spraysolver.spray.models import (
    DRAG,
    EVAPORATION,
    FUEL,
    HEAT,
    INJECTOR,
    PROFILE,
    SAMPLING,
    SIZE,
    WALL,
)

REGISTRIES = (
    DRAG, HEAT, EVAPORATION, WALL, INJECTOR, SIZE, PROFILE, SAMPLING, FUEL,
    FLUX, RECONSTRUCTION, INTEGRATOR, TRANSPORT, BOUNDARY, INTERPOLATION, DEPOSITION, SPLITTING,
)  # fmt: skip


def test_reading_the_registries_loads_no_numba():
    modules = ["spraysolver.spray.models", "spraysolver.gas.models", "spraysolver.coupling.models"]
    code = f"import sys; import {', '.join(modules)}; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("registry", REGISTRIES, ids=lambda r: r.family)
def test_every_implementation_loads(registry: Registry):
    for model in registry:
        if model.impl is not None:
            assert callable(model.load())


def test_unknown_name_names_the_allowed_values():
    with pytest.raises(ValueError, match="drag 'putnam': allowed are none, stokes"):
        DRAG.code("putnam")


def test_film_flag_is_what_the_kernels_treat_as_a_film_model():
    from spraysolver.spray.droplet import is_film

    for model in EVAPORATION:
        assert is_film.py_func(model.code) == ("film" in model.flags), model.name


def test_side_kinds_share_one_set_of_codes():
    assert GAS_SIDES == ("periodic", "wall", "outflow", "inflow")
    assert PARCEL_SIDES == ("periodic", "outflow", "reflect", "stick")
    assert {m.code for m in WALL} <= {BOUNDARY.code(k) for k in PARCEL_SIDES}
    assert [m.name for m in WALL] == ["reflect", "stick"]


def test_fuel_names_match_the_library():
    from spraysolver.materials.fuels import FUELS

    assert FUEL.names == tuple(FUELS)


def test_integrator_stages_are_consistent():
    for model in INTEGRATOR:
        a, b = zip(*model.data, strict=True)
        assert a[0] == 0.0 and b[0] == 1.0  # U^(1) = U^n + dt L(U^n)
        assert all(abs(x + y - 1.0) < 1e-15 for x, y in model.data[1:])  # convex combinations
