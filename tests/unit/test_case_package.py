"""The case package: checking a case loads no kernel, the schema's names and parameters come
from the registries, and the checks made on the tables agree with the physics constructors."""

from __future__ import annotations

import subprocess
import sys
from typing import get_args

import pytest
from helpers import CASES
from hypothesis import given, settings
from hypothesis import strategies as st

from spraysolver.campaign.schema import ParcelRule, Reference
from spraysolver.case import schema
from spraysolver.case.errors import ConfigError, allowed
from spraysolver.case.load import validate_case
from spraysolver.case.rules import _check_profile
from spraysolver.spray import models as spray_models

NO_NUMBA = """
import sys
from spraysolver.cli import main
code = main(["validate", sys.argv[1]])
loaded = sorted(m for m in sys.modules if m == "numba" or m.startswith(("numba.", "llvmlite")))
physics = ("materials", "gas", "spray", "coupling")  # __init__, registries, data: no kernel
kernels = sorted(m for m in sys.modules if m.count(".") == 2 and m.split(".")[1] in physics
                 and not m.endswith((".models", ".scaling", ".air", ".fuel_library")))
print(code, loaded, kernels)
"""


@pytest.mark.parametrize("case", ["spray-jet-2d", "evaporating-cloud-2d", "sod-shock-tube"])
def test_validate_loads_no_numba_and_no_kernel(case):
    out = subprocess.run(
        [sys.executable, "-c", NO_NUMBA, str(CASES / case)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()[-1]
    assert out == "0 [] []"


def test_tagged_unions_are_the_registries():
    tags = [m.model_fields["type"].annotation for m in get_args(get_args(schema.Size)[0])]
    assert tuple(get_args(t)[0] for t in tags) == spray_models.SIZE.names
    tags = [m.model_fields["type"].annotation for m in get_args(get_args(schema.Loading)[0])]
    assert tuple(get_args(t)[0] for t in tags) == spray_models.PROFILE.names


def test_model_parameters_are_fields_generated_from_the_registries():
    for table, _, registry in schema.MODEL_KEYS:
        model = {"spray": schema.SprayTable, "coupling": schema.Coupling}[table]
        for param in registry.params():
            field = model.model_fields[param.key]
            assert field.default == param.default
            assert allowed(field) == "a finite number > 0"  # both parameters are gt=0
            assert param.description in field.description


BASE = {
    "mesh": {"dim": 1, "nx": 16},
    "time": {"end": 1e-4},
    "initial": {"type": "uniform", "rho": 1.2, "p": 101325.0},
    "spray": {"cloud": [{"loading": 0.1, "size": {"type": "monodisperse", "d": 2e-5}}]},
}


def _refusal(**tables) -> str:
    raw = {**BASE, **{k: {**BASE.get(k, {}), **v} for k, v in tables.items()}}
    with pytest.raises(ConfigError) as err:
        validate_case(raw, "case.toml")
    return str(err.value)


def test_a_parameter_is_given_exactly_when_its_model_is_chosen():
    assert _refusal(spray={"evaporation": "d2-law"}) == (
        'case.toml: spray.d2_rate: required when spray.evaporation = "d2-law" '
        "(a finite number > 0, m2 s-1)"
    )
    assert _refusal(spray={"d2_rate": 1e-8}) == (
        'case.toml: spray.d2_rate: only allowed when spray.evaporation = "d2-law"'
    )
    assert _refusal(coupling={"bandwidth": 3.0}) == (
        'case.toml: coupling.bandwidth: only allowed when coupling.deposition = "epanechnikov"'
    )
    assert _refusal(coupling={"bandwidth_unit": "m"}) == (
        'case.toml: coupling.bandwidth_unit: only allowed when coupling.deposition = "epanechnikov"'
    )
    case = validate_case(
        {**BASE, "spray": {**BASE["spray"], "evaporation": "d2-law", "d2_rate": 1e-8}}, "case.toml"
    )
    assert case.spray.model_params() == {"d2_rate": 1e-8}
    assert "d2_rate = 1e-08" in case.to_toml()
    assert "bandwidth" not in case.to_toml()


def test_one_parcel_rule_for_cases_and_campaigns():
    for model in (ParcelRule, Reference):
        for key in ("rule", "exponent", "order", "n_ref", "nx_ref", "sampling"):
            assert issubclass(model, schema.ParcelsTable)
            expected = allowed(schema.ParcelsTable.model_fields[key])
            if model is ParcelRule and key == "rule":  # a campaign's rule may also adapt
                expected = expected.replace(' or "target-order"', ', "target-order" or "adaptive"')
            assert allowed(model.model_fields[key]) == expected
    assert allowed(schema.ParcelsTable.model_fields["nx_ref"]) == "an integer >= 1 and <= 2^63 - 1"
    assert _refusal(parcels={"rule": "power"}) == (
        'case.toml: parcels.exponent: required when parcels.rule = "power"'
    )


def test_size_ranges_are_refused_on_the_table():
    size = {"type": "rosin-rammler", "x_char": 2e-5, "q": 3.0, "d_min": 4e-5, "d_max": 4e-5}
    spray = {"cloud": [{"loading": 0.1, "size": size}]}
    assert _refusal(spray=spray) == (
        "case.toml: spray.cloud[0].size: need 0 < d_min < d_max < inf, got [4e-05, 4e-05]"
    )


amplitudes = st.lists(st.floats(-1.5, 1.5, allow_nan=False), max_size=3)


@settings(max_examples=200, deadline=None)
@given(cos=amplitudes, sin=amplitudes)
def test_the_fourier_rule_agrees_with_the_profile_it_guards(cos, sin):
    from spraysolver.spray.profiles import FourierProfile

    try:
        FourierProfile(1.0, tuple(cos), tuple(sin))
        built = True
    except ValueError:
        built = False
    profile = schema.FourierLoading(type="fourier", cos=cos, sin=sin)
    try:
        _check_profile(profile, "spray.cloud[0].profile_x")
        accepted = True
    except ConfigError:
        accepted = False
    assert accepted == built
