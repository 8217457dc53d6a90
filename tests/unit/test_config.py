"""The case schema: shipped cases, round trips, ``--set`` parsing, fuzzed input, the docs."""

from __future__ import annotations

import copy
import datetime
import math
import os
import tomllib
from pathlib import Path

import pytest
from helpers import REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spraysolver.case import docs
from spraysolver.case.errors import ConfigError, allowed
from spraysolver.case.load import apply_overrides, load_case, parse_override, validate_case
from spraysolver.case.schema import CASE_FILE, Case, Mesh
from spraysolver.simulation import Simulation

ROOT = REPO
SHIPPED = sorted((ROOT / "cases").glob(f"*/{CASE_FILE}"))

UNIFORM_1D = {
    "mesh": {"dim": 1, "nx": 8},
    "time": {"end": 0.01},
    "initial": {"type": "uniform", "rho": 1.2, "p": 101325.0},
}
INFLOW_2D = {
    "seed": 7,
    "description": "wind tunnel: inflow on the left, walls top and bottom",
    "mesh": {"dim": 2, "nx": 16, "ny": 8, "x": [0.0, 2.0], "y": [-0.5, 0.5]},
    "time": {"end": 0.1, "dt": 1e-4, "integrator": "ssp-rk3"},
    "gas": {"flux": "rusanov", "reconstruction": "van-leer"},
    "initial": {"type": "uniform", "rho": 1.2, "u": 5.0, "v": 0.5, "T": 300.0},
    "boundary": {
        "x_low": {"type": "inflow", "rho": 1.2, "u": 5.0, "T": 300.0, "Y_vapor": 0.1},
        "x_high": "outflow",
        "y_low": "wall",
        "y_high": {"type": "wall"},
    },
    "output": {"interval": 0.05},
}
WAVE_2D = {
    "mesh": {"dim": 2, "nx": 8, "ny": 8, "y": [0.0, 1.0]},
    "time": {"end": 1.0, "cfl": 0.9},
    "initial": {
        "type": "density-wave",
        "rho": 1.0,
        "u": 1.0,
        "v": 1.0,
        "p": 1.0,
        "amplitude": 0.2,
        "wavenumber": [1, -2],
    },
}
RIEMANN_2D_Y = {
    "mesh": {"dim": 2, "nx": 4, "ny": 64, "y": [0.0, 1.0]},
    "time": {"end": 0.2},
    "gas": {"vapor": {"molar_mass": 0.1, "cp": 2000.0}},
    "initial": {
        "type": "riemann",
        "axis": "y",
        "position": 0.3,
        "left": {"rho": 1.0, "p": 1.0, "v": 0.1, "Y_vapor": 0.5},
        "right": {"rho": 0.125, "T": 0.01},
    },
    "boundary": {"x_low": "wall", "x_high": "wall", "y_low": "outflow", "y_high": "outflow"},
}
BUILT = {"uniform-1d": UNIFORM_1D, "inflow-2d": INFLOW_2D, "wave-2d": WAVE_2D}
BUILT["riemann-2d-y"] = RIEMANN_2D_Y


# --------------------------------------------------------------------------- valid cases


def test_there_are_shipped_cases():
    assert SHIPPED, "no cases/*/case.toml found"


@pytest.mark.parametrize("path", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_shipped_case_validates(path):
    case = load_case(path.parent)
    assert isinstance(case, Case)


@pytest.mark.parametrize("raw", BUILT.values(), ids=list(BUILT))
def test_built_cases_validate(raw):
    validate_case(copy.deepcopy(raw), "built")


def _round_trip(case: Case) -> None:
    text = case.to_toml()
    again = validate_case(tomllib.loads(text), "resolved")
    assert again == case
    assert again.to_toml() == text


@pytest.mark.parametrize("path", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_shipped_case_round_trips(path):
    _round_trip(load_case(path.parent))


@pytest.mark.parametrize("raw", BUILT.values(), ids=list(BUILT))
def test_built_case_round_trips(raw):
    _round_trip(validate_case(copy.deepcopy(raw), "built"))


def test_resolved_case_has_every_default():
    resolved = tomllib.loads(validate_case(copy.deepcopy(UNIFORM_1D), "c").to_toml())
    assert resolved["seed"] == 1
    assert resolved["mesh"]["x"] == [0.0, 1.0]
    assert resolved["time"]["integrator"] == "ssp-rk2"
    assert resolved["gas"]["carrier"] == {"molar_mass": 0.0289647, "cp": 1004.5}
    assert resolved["boundary"] == {"x_low": "periodic", "x_high": "periodic"}
    assert "v" not in resolved["initial"]  # 1D: no y velocity written


def test_derived_properties():
    case = validate_case(copy.deepcopy(UNIFORM_1D), "c")
    assert case.cfl == 0.5
    assert case.output_interval == pytest.approx(0.001)
    fixed = validate_case(copy.deepcopy(INFLOW_2D), "c")
    assert fixed.cfl is None
    assert fixed.output_interval == 0.05


def test_integers_are_accepted_for_numbers_but_stored_as_floats():
    raw = copy.deepcopy(UNIFORM_1D)
    raw["time"]["end"] = 1
    raw["mesh"]["x"] = [0, 2]
    case = validate_case(raw, "c")
    assert type(case.time.end) is float
    assert [type(v) for v in case.mesh.x] == [float, float]


# --------------------------------------------------------------------------- --set


@pytest.mark.parametrize(
    "text, key, value",
    [
        ("mesh.nx=256", "mesh.nx", 256),
        (" mesh.nx = 64 ", "mesh.nx", 64),
        ("time.end=1.5", "time.end", 1.5),
        ("time.end=1e-3", "time.end", 1e-3),
        ("seed=0x10", "seed", 16),
        ("mesh.x=[0, 2.5]", "mesh.x", [0, 2.5]),
        ("initial.wavenumber=[1,2]", "initial.wavenumber", [1, 2]),
        ("gas.flux=rusanov", "gas.flux", "rusanov"),
        ('gas.flux="hllc"', "gas.flux", "hllc"),
        ("description='a = b'", "description", "a = b"),
        ("mesh.dim=true", "mesh.dim", True),
        ("boundary.x_low={type = 'inflow', rho = 1.0}", "boundary.x_low", None),
        ("mesh.nx=", "mesh.nx", ""),
        ("mesh.x=[0, 1", "mesh.x", "[0, 1"),
        ("a.b-c.d_e=1", "a.b-c.d_e", 1),
    ],
)
def test_parse_override_types_values_as_toml(text, key, value):
    got_key, got = parse_override(text)
    assert got_key == key
    if value is None:
        assert got == {"type": "inflow", "rho": 1.0}
    else:
        assert got == value
        assert type(got) is type(value)


def test_parse_override_non_finite_and_injection():
    assert math.isnan(parse_override("time.cfl=nan")[1])
    assert parse_override("time.cfl=-inf")[1] == -math.inf
    # a value that would smuggle in more TOML stays one (invalid) string
    assert parse_override("mesh.nx=1\n[mesh]")[1] == "1\n[mesh]"


@pytest.mark.parametrize("text", ["mesh.nx", "=3", "", "mesh..nx=3", "mesh nx=3", ".nx=1"])
def test_parse_override_refuses_malformed(text):
    with pytest.raises(ConfigError) as info:
        parse_override(text)
    assert str(info.value).startswith("--set")
    assert "--set expects" in str(info.value)


def test_apply_overrides_copies_and_nests():
    raw = copy.deepcopy(UNIFORM_1D)
    out = apply_overrides(raw, [("mesh.nx", 32), ("output.interval", 0.005)])
    assert out["mesh"]["nx"] == 32
    assert out["output"] == {"interval": 0.005}
    assert raw == UNIFORM_1D


def test_apply_overrides_refuses_to_descend_into_a_value():
    with pytest.raises(ConfigError, match="mesh.nx is a value, not a table"):
        apply_overrides(UNIFORM_1D, [("mesh.nx.deep", 1)], "case.toml")


def _case_dir(tmp_path: Path, raw: dict) -> Path:
    import tomli_w

    (tmp_path / CASE_FILE).write_text(tomli_w.dumps(raw), encoding="utf-8")
    return tmp_path


def test_load_case_applies_overrides(tmp_path):
    case = load_case(_case_dir(tmp_path, UNIFORM_1D), ["mesh.nx=64", "gas.flux=rusanov"])
    assert case.mesh.nx == 64
    assert case.gas.flux == "rusanov"


def test_load_case_says_which_value_came_from_set(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_case(_case_dir(tmp_path, UNIFORM_1D), ["time.cfl=2"])
    text = str(info.value)
    assert text.startswith(str(tmp_path / CASE_FILE) + ": time.cfl: ")
    assert "(value given with --set)" in text


def test_load_case_names_the_file_for_a_malformed_set(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_case(_case_dir(tmp_path, UNIFORM_1D), ["mesh.nx"])
    assert str(info.value).startswith(str(tmp_path / CASE_FILE) + ": mesh.nx: --set expects")


# --------------------------------------------------------------------------- messages


@pytest.mark.parametrize(
    "path, value, key, fragment",
    [
        ("mesh.dim", True, "mesh.dim", "must be 1 or 2 (got true)"),
        ("mesh.nx", 10**30, "mesh.nx", "<= 2^63 - 1"),
        ("seed", 2**63, "seed", "<= 2^63 - 1"),
        ("mesh.x", [0.0, math.nan], "mesh.x", "item 2 is nan"),
        ("mesh.x", [0.0, 1.0, 2.0], "mesh.x", "an array of 2 finite numbers"),
        ("mesh.x", [-1e308, 1e308], "mesh.x", "finite length"),
        ("initial.wavenumber", [1], "initial.wavenumber", "unknown key"),
        ("gas.carrier", {"molar_mass": 0.029}, "gas.carrier.cp", "required key is missing"),
        ("gas.carrier", {"molar_mass": 0.029, "cp": 100.0}, "gas.carrier.cp", "exceed"),
        ("description", "\u2028line\nbreaks\x00", None, None),
        ("boundary.x_low", {"type": "periodic", "rho": 1.0}, "boundary.x_low.rho", "inflow"),
        ("initial.u", math.inf, "initial.u", "finite"),
    ],
)
def test_messages_name_key_and_what_is_allowed(path, value, key, fragment):
    raw = copy.deepcopy(UNIFORM_1D)
    node = raw
    *parents, last = path.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value
    if key is None:  # valid: junk text in a free-text key is fine
        validate_case(raw, "c.toml")
        return
    with pytest.raises(ConfigError) as info:
        validate_case(raw, "c.toml")
    text = str(info.value)
    assert text.startswith(f"c.toml: {key}: "), text
    if fragment:
        assert fragment in text
    assert len(text.splitlines()) == 1


def test_allowed_text_comes_from_the_schema():
    assert allowed(Mesh.model_fields["dim"]) == "1 or 2"
    assert allowed(Mesh.model_fields["x"]) == "an array of 2 finite numbers"


# --------------------------------------------------------------------------- fuzzing

NAMES = [
    "seed", "description", "mesh", "time", "gas", "initial", "boundary", "output", "dim",
    "nx", "ny", "x", "y", "end", "cfl", "dt", "integrator", "max_steps", "interval", "flux",
    "reconstruction", "carrier", "vapor", "molar_mass", "cp", "type", "axis", "position",
    "left", "right", "rho", "u", "v", "p", "T", "Y_vapor", "amplitude", "wavenumber",
    "x_low", "x_high", "y_low", "y_high", "parcels",
    "spray", "cloud", "injector", "fuel", "custom_fuel", "drag", "heat", "evaporation",
    "d2_rate", "walls", "loading", "profile_x", "profile_y", "size", "d", "x_char", "q",
    "d_min", "d_max", "d_mmd", "sigma", "cos", "sin", "values", "rule", "exponent", "order",
    "n_ref", "nx_ref", "sampling", "coupling", "deposition", "interpolation", "bandwidth",
    "bandwidth_unit", "splitting", "two_way", "direction", "half_angle", "speed",
    "mass_flow_rate", "start", "duration", "checkpoint_every", "parcel_cfl",
    "lifetime_fraction", "latent_heat", "density", "cp_liquid", "antoine",
]  # fmt: skip
WORDS = [
    "uniform", "riemann", "density-wave", "periodic", "wall", "outflow", "inflow", "hllc",
    "rusanov", "mc", "minmod", "first-order", "ssp-rk3", "x", "y", "", " ", "\u2028", "\udcff",
    "custom", "water", "n-decane", "spalding", "d2-law", "stokes", "none", "power",
    "target-order", "fixed-total", "lattice", "sobol", "cone", "point", "monodisperse",
    "rosin-rammler", "log-normal", "fourier", "tabulated", "epanechnikov", "lie", "m",
]  # fmt: skip

scalars = st.one_of(
    st.integers(),
    st.integers(min_value=-3, max_value=300),
    st.sampled_from([0, 1, 2, 3, 2**63 - 1, 2**63, -(2**63) - 1, 10**30, 10**400]),
    st.floats(),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, 1e308, 0.5, 1.0]),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(WORDS),
    st.datetimes(max_value=datetime.datetime(9999, 1, 1)),
    st.none(),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3),
        st.dictionaries(st.one_of(st.sampled_from(NAMES), st.text(max_size=6)), inner, max_size=3),
    ),
    max_leaves=6,
)


def _locations(node, prefix=()):
    """Every (container, key) pair in a nested dict/list."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in list(items):
        yield node, key
        if isinstance(value, dict | list):
            yield from _locations(value, (*prefix, key))


def _tables(node):
    yield node
    for value in node.values():
        if isinstance(value, dict):
            yield from _tables(value)


def mutated(base: dict, mutations: list[tuple]) -> dict:
    """A copy of ``base`` with each ``mutation`` applied: set or delete the value at some
    place, or add a key to some table."""
    raw = copy.deepcopy(base)
    for op, pick, name, value in mutations:
        if op == "add":
            tables = list(_tables(raw))
            tables[pick % len(tables)][name] = value
            continue
        spots = list(_locations(raw))
        if not spots:
            continue
        container, key = spots[pick % len(spots)]
        if op == "set":
            container[key] = value
        else:
            del container[key]
    return raw


mutation = st.tuples(
    st.sampled_from(["set", "delete", "add"]),
    st.integers(min_value=0),
    st.one_of(st.sampled_from(NAMES), st.text(min_size=1, max_size=8)),
    values,
)


@settings(
    max_examples=int(os.environ.get("SPRAYSOLVER_FUZZ_EXAMPLES", "200")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(
    base=st.sampled_from([*BUILT.values(), *(tomllib.loads(p.read_text()) for p in SHIPPED)]),
    mutations=st.lists(mutation, min_size=1, max_size=4),
)
def test_mutated_cases_validate_or_raise_config_error(base, mutations):
    raw = mutated(base, mutations)
    try:
        case = validate_case(raw, "fuzz/case.toml")
    except ConfigError as err:
        text = str(err)
        assert text.startswith("fuzz/case.toml: ")
        assert len(text.splitlines()) == 1, text
        assert text.isprintable(), text
    else:
        _round_trip(case)
        if case.mesh.nx * (case.mesh.ny or 1) <= 10**6 and case.spray is not None:
            # an accepted spray case also builds: fuel, sizes, profiles, clouds, injectors
            Simulation(case)


# --------------------------------------------------------------------------- docs


def test_committed_case_reference_is_up_to_date():
    committed = (REPO / "docs" / docs.DOC_NAME).read_text(encoding="utf-8")
    stale = "stale: run python -m spraysolver.case.docs --path docs/case-reference.md"
    assert committed == docs.generate(), stale


def test_case_reference_mentions_every_key():
    text = docs.generate()
    for model in (Case, Mesh):
        for name in model.model_fields:
            assert f"| `{name}` |" in text


def test_docs_check_mode(tmp_path, capsys):
    stale = tmp_path / "ref.md"
    stale.write_text("old\n", encoding="utf-8")
    assert docs.main(["--check", "--path", str(stale)]) == 1
    assert docs.main(["--path", str(stale)]) == 0
    assert docs.main(["--check", "--path", str(stale)]) == 0
